"""Out-of-core maps and the chunked Step VII: the on-disk assembly equals the
in-memory map bit for bit, resumes from its journal, detects corruption; the chunked selection
equals the in-memory one on the outer case and on random maps (brute force)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_array_equal

from rcdpr import admission
from casestudy import tubular as T
from rcdpr.errors import Cancelled, ProblemError
from rcdpr.mapping.engine import compute_map
from rcdpr.mapping.store import MapStore
from rcdpr.model import load_problem, parse_problem

from maputil import FIELDS, outer_case_data, sub_path


@pytest.fixture(scope="module")
def small():
    d, src = outer_case_data({"v1": [-2.1, -1.6, 1.35], "v2": [0.6, 2.4], "v3": [1.6, 2.1],
                              "v4": [0.6, 2.9, 3.4]})
    p = parse_problem(d, base_dir=src.parent, source=src)
    return p, sub_path(p, 9)


@pytest.fixture(scope="module")
def reference(small):
    p, path = small
    return compute_map(p, path, chunk_size=5, workers=1)


def assert_maps_equal(a, b):
    for f in FIELDS:
        assert getattr(a, f).dtype == getattr(b, f).dtype, f
        assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def test_disk_assembly_equals_the_in_memory_map(small, reference, tmp_path):
    p, path = small
    store = MapStore(tmp_path)
    fm = compute_map(p, path, chunk_size=7, workers=2, store=store, out_of_core=True)
    assert isinstance(fm.feasible, np.memmap) and fm.meta["out_of_core"] is True
    assert_maps_equal(fm, reference)
    assert store.dir_for(fm.key).is_dir() and not store.file_for(fm.key).exists()
    assert not store.work_dir(fm.key).exists()
    again = compute_map(p, path, store=store)          # served from the directory
    assert again.meta["cache_hit"] and isinstance(again.capacity_margin, np.memmap)
    assert_maps_equal(again, reference)
    assert store.keys() == [fm.key]


def test_disk_assembly_resumes_from_its_journal(small, reference, tmp_path):
    p, path = small
    store = MapStore(tmp_path)
    calls = {"n": 0}

    def cancel_after_two():
        calls["n"] += 1
        return calls["n"] > 2

    with pytest.raises(Cancelled):
        compute_map(p, path, chunk_size=4, workers=1, store=store, out_of_core=True,
                    should_cancel=cancel_after_two, estimate=False)
    from rcdpr.mapping.key import map_key

    key = map_key(p, path)
    asm = store.open_assembly(key, reference.n_configs, reference.n_points)
    done = asm.done_ranges()
    asm.close()
    assert done and sum(b - a for a, b in done) < reference.n_configs
    with open(asm.path / "done", "a") as fh:           # a torn line of a killed run
        fh.write("12 1")
    fm = compute_map(p, path, chunk_size=4, workers=1, store=store, out_of_core=True)
    assert fm.meta["chunks_resumed"] == len(done)
    assert_maps_equal(fm, reference)


@pytest.mark.parametrize("damage", ["flip", "manifest", "key"])
def test_corrupted_directory_is_discarded_and_recomputed(small, reference, tmp_path, damage):
    p, path = small
    store = MapStore(tmp_path)
    fm = compute_map(p, path, chunk_size=8, store=store, out_of_core=True)
    d = store.dir_for(fm.key)
    del fm
    if damage == "flip":
        f = d / "capacity_margin.npy"
        b = bytearray(f.read_bytes())
        b[-3] ^= 0x10
        f.write_bytes(bytes(b))
    elif damage == "manifest":
        (d / "map.json").write_text("{")
    else:
        man = json.loads((d / "map.json").read_text())
        man["key"] = "0" * 64
        (d / "map.json").write_text(json.dumps(man))
    from rcdpr.mapping.key import map_key

    k = map_key(p, path)
    assert k == reference.key
    assert store.load(k, quiet=True) is None and not d.exists()
    fm = compute_map(p, path, chunk_size=8, store=store, out_of_core=True)
    assert not fm.meta["cache_hit"]
    assert_maps_equal(fm, reference)


def test_out_of_core_is_chosen_by_the_budget_and_admitted(small, tmp_path, monkeypatch):
    p, path = small
    n = p.configurations().n_configs * len(path.positions)
    # in memory the map would need 2 x 26 B per pose; a budget of 3 x that is over half
    monkeypatch.setenv(admission.MEMORY_ENV, str(int(3.0 * 26 * n)))
    assert not admission.map_fits_in_memory(p.configurations().n_configs, len(path.positions), 26)
    monkeypatch.setenv(admission.MEMORY_ENV, "4G")
    fm = compute_map(p, path, store=MapStore(tmp_path / "a"))
    assert "out_of_core" not in fm.meta                # fits: in memory, an HDF5 file
    monkeypatch.setattr(admission, "map_fits_in_memory", lambda *a: False)
    fm = compute_map(p, path, store=MapStore(tmp_path / "b"))
    assert fm.meta["out_of_core"] and isinstance(fm.failed, np.memmap)
    assert "out_of_core" not in compute_map(p, path).meta   # no store: in memory, as before
    with pytest.raises(ProblemError, match="give store="):
        compute_map(p, path, out_of_core=True)


def test_admission_estimate_of_the_10cm_case():
    p = load_problem("tubular-outer-10cm")
    n_c, n_p = p.configurations().n_configs, T.N_OUTER
    assert n_c == 22 * 27 * 22 * 27
    full = admission.estimate_map_bytes(n_c, n_p, 26)
    assert full == pytest.approx(2 * 26 * n_c * n_p) and full > 8e9
    assert admission.estimate_map_bytes(n_c, n_p, 26, out_of_core=True, chunk_bytes=1e9) == 1e9


def test_bar_values_refine_the_paper_grid():
    assert T.bar_values("x", 0.25) == [-2.1, -1.85, -1.6, -1.35, -1.1, 1.1, 1.35, 1.6, 1.85, 2.1]
    assert len(T.bar_values("z", 0.25)) == 12
    assert len(T.bar_values("x", 0.10)) == 22 and len(T.bar_values("z", 0.10)) == 27
    assert np.allclose(np.diff(T.bar_values("z", 0.10)[:11]), 0.1)
    with pytest.raises(ValueError, match="does not divide"):
        T.bar_values("x", 0.3)


# ------------------------------------------------------------------ Step VII by blocks
def _brute_clean(f, h1):
    out = np.zeros_like(f)
    for j in range(f.shape[0]):
        i = 0
        while i < f.shape[1]:
            if f[j, i]:
                k = i
                while k < f.shape[1] and f[j, k]:
                    k += 1
                if k - i >= max(h1, 2):
                    out[j, i:k] = True
                i = k
            else:
                i += 1
    return out


def _selection_equal(a, b):
    assert_array_equal(a.feasible, b.feasible)
    assert_array_equal(a.fraction, b.fraction)
    for name in ("filtered", "dominant", "cover_configs", "graph_configs"):
        assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert (a.dominated, a.classes, a.n_m, a.covers, a.complete, a.uncovered) == \
        (b.dominated, b.classes, b.n_m, b.covers, b.complete, b.uncovered)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 25), st.integers(1, 30), st.floats(0.2, 0.95), st.integers(1, 5),
       st.sampled_from([0.0, 0.1, 0.3]), st.integers(1, 4), st.integers(0, 2 ** 32 - 1))
def test_blocked_selection_equals_in_memory_and_brute_force(n_c, n_p, density, h1, h2, rows,
                                                            seed):
    from rcdpr.planning.selection import clean_rows, select_configurations

    f = np.random.default_rng(seed).random((n_c, n_p)) < density
    cleaned, counts = clean_rows(f, h1, block_cells=rows * n_p)
    ref = _brute_clean(f, h1)
    assert_array_equal(cleaned, ref)
    assert_array_equal(counts, ref.sum(axis=1))
    whole = select_configurations(f, h1, h2, block_cells=10 ** 9)
    blocked = select_configurations(f, h1, h2, block_cells=rows * n_p)
    _selection_equal(whole, blocked)
    # the reduced set by brute force: p_j >= h2, not a strict subset of another filtered row
    keep = [j for j in range(n_c) if ref[j].sum() >= h2 * n_p - 1e-9 * n_p]
    assert blocked.filtered.tolist() == keep
    dom = [j for j in keep if not any(ref[j].sum() < ref[k].sum() and not (ref[j] & ~ref[k]).any()
                                      for k in keep)]
    assert blocked.dominant.tolist() == dom


def test_selection_of_an_out_of_core_map_equals_the_in_memory_one(small, reference, tmp_path):
    from rcdpr.planning.selection import select_configurations

    p, path = small
    fm = compute_map(p, path, chunk_size=6, store=MapStore(tmp_path), out_of_core=True)
    stages = []
    a = select_configurations(fm, 2, 0.1, block_cells=3 * fm.n_points,
                              progress=lambda u: stages.append(u.stage))
    b = select_configurations(reference.feasible, 2, 0.1, block_cells=10 ** 9)
    _selection_equal(a, b)
    assert {"Step VII selection: clusters", "Step VII selection: covers"} <= set(stages)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 60), st.integers(1, 4), st.integers(0, 2 ** 32 - 1))
def test_exit_point_groups_equal_the_row_unique(n, m, seed):
    from rcdpr.planning.costs import exit_point_groups

    rng = np.random.default_rng(seed)
    a = rng.integers(-3, 4, (n, m, 3)) * 0.1 + rng.integers(0, 2, (n, m, 3)) * 3e-10
    q = np.round(a / 1e-9).astype(np.int64)
    ref = np.stack([np.unique(q[:, c], axis=0, return_inverse=True)[1].reshape(-1)
                    for c in range(m)], axis=1)
    assert_array_equal(exit_point_groups(a), ref)


def test_dask_worker_processes_assemble_the_same_map_on_disk(small, reference, tmp_path):
    p, path = small
    fm = compute_map(p, path, scheduler="local", workers=2, chunk_size=9,
                     store=MapStore(tmp_path), out_of_core=True)
    assert fm.meta["backend"] == "dask-local" and fm.meta["out_of_core"]
    assert_maps_equal(fm, reference)


def test_the_10cm_map_is_admitted_out_of_core_and_refused_in_memory(monkeypatch):
    from rcdpr.mapping import engine

    monkeypatch.setenv(admission.MEMORY_ENV, "6G")
    n_c, n_p, m, u = 22 * 27 * 22 * 27, 450, 8, 22 * 27

    def admit(out_of_core=False):
        admission.RequestEstimate({}, engine.map_memory(n_c, n_p, m, u, out_of_core), n_c,
                                  n_p, out_of_core).check()

    admit(out_of_core=True)          # chunks (1.5 GiB) + tables (0.2 GB); Step VII 0.5 GB
    with pytest.raises(admission.AdmissionError, match="give a map store"):
        admit()                      # 2 x 26 B x 159 M poses = 8.3 GB
    assert not admission.map_fits_in_memory(n_c, n_p, engine.CELL_BYTES)


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 40), st.integers(1, 9), st.integers(0, 2 ** 32 - 1), st.integers(0, 5))
def test_take_rows_reads_the_rows_of_a_memmap(n, k, seed, skip):
    import tempfile

    from rcdpr.mapping.fmap import take_rows

    rng = np.random.default_rng(seed)
    ref = rng.standard_normal((n, k))
    with tempfile.TemporaryDirectory() as d:
        np.save(f"{d}/a.npy", ref)
        mm = np.load(f"{d}/a.npy", mmap_mode="r")
        rows = rng.integers(-n, n, rng.integers(0, 3 * n))
        rows.sort()
        assert_array_equal(take_rows(mm, rows), ref[rows])
        sub = mm[min(skip, n - 1):]                       # a row slice of the mapping
        r2 = rng.integers(0, sub.shape[0], 5)
        assert_array_equal(take_rows(sub, r2), ref[min(skip, n - 1):][r2])
        assert_array_equal(take_rows(mm[:, ::2], r2 % n), ref[:, ::2][r2 % n])  # fallback
        del mm, sub
    assert_array_equal(take_rows(ref, [0, 0]), ref[[0, 0]])
