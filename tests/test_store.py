"""Tests of the feasibility-map store (rcdpr.mapping.store): content keys, atomic HDF5 files, integrity
checks, chunk files for resumes, and the ``rcdpr map`` command that uses it."""

from __future__ import annotations

import os
import pathlib
import types

import numpy as np
import pytest
import yaml
from numpy.testing import assert_array_equal

from rcdpr.cli import main
from rcdpr.mapping import key as map_identity
from rcdpr.mapping.engine import compute_map
from rcdpr.mapping.fmap import FeasibilityMap
from rcdpr.mapping.key import MapSettings, map_key
from rcdpr.mapping.store import MapStore
from rcdpr.model import parse_problem

from maputil import FIELDS, outer_case_data, sub_path

def problem_data():
    return outer_case_data({"v1": [-2.1, 1.35], "v2": [0.6, 2.4], "v3": [2.1], "v4": [0.6, 3.4]})


def make(data=None):
    d, src = problem_data()
    return parse_problem(d if data is None else data, base_dir=src.parent, source=src)


@pytest.fixture(scope="module")
def small():
    p = make()
    return p, sub_path(p, 45)


def assert_maps_equal(a, b):
    for f in FIELDS:
        assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


# ----------------------------------------------------------------------------- keys
def test_key_is_stable_and_hex(small):
    p, path = small
    k = map_key(p, path)
    assert k == map_key(make(), sub_path(make(), 45))
    assert len(k) == 64 and int(k, 16) >= 0


@pytest.mark.parametrize("group, edit", [
    ("robot", lambda d: d["robot"]["anchors"][0].__setitem__(0, -0.136)),
    ("robot", lambda d: d["robot"].__setitem__("cable_diameter", 0.005)),
    ("robot", lambda d: d["robot"]["motor"].__setitem__("torque", 40.0)),
    ("layout", lambda d: d["layout"]["parameters"]["v3"].__setitem__("values", [1.85])),
    ("layout", lambda d: d["layout"]["exit_points"][0].__setitem__(1, "-ls/2 + 0.01")),
    ("task", lambda d: d["task"].__setitem__("mass", 32.0)),
    ("task", lambda d: d["task"].__setitem__("position_error_max", [0.002, 0.001, 0.001])),
    ("environment", lambda d: d["environment"]["objects"][0].__setitem__("radius", 0.06)),
    ("environment", lambda d: d["environment"]["objects"].pop()),
])
def test_key_changes_with_every_problem_field_group(small, group, edit):
    p, path = small
    d, _ = problem_data()
    edit(d)
    q = make(d)
    assert map_key(q, path) != map_key(p, path), group


def test_key_changes_with_path_settings_and_kernel_version(small, monkeypatch):
    p, path = small
    k = map_key(p, path)
    moved = types.SimpleNamespace(positions=path.positions + [0, 0, 1e-9], rotations=path.rotations)
    assert map_key(p, moved) != k
    fewer = types.SimpleNamespace(positions=path.positions[:-1], rotations=path.rotations[:-1])
    assert map_key(p, fewer) != k
    c, s = np.cos(1e-6), np.sin(1e-6)
    turned = types.SimpleNamespace(positions=path.positions,
                                   rotations=path.rotations @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]))
    assert map_key(p, turned) != k
    assert map_key(p, path, MapSettings(constraints=("wrench_feasibility",))) != k
    assert map_key(p, path, MapSettings(metrics="all")) != k
    assert map_key(p, path, MapSettings()) == k
    monkeypatch.setattr(map_identity, "KERNEL_VERSION", "feasibility-test")
    assert map_key(p, path) != k
    monkeypatch.undo()
    assert map_key(p, path) == k
    # an edited kernel source changes the key too
    monkeypatch.setattr(map_identity, "_source_digest", lambda: "0" * 16)
    assert map_key(p, path) != k
    assert map_key(p, path, kernel_version="x") != map_key(p, path, kernel_version="y")


def test_default_root_honours_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("RCDPR_CACHE", str(tmp_path / "c"))
    assert MapStore().root == tmp_path / "c"
    monkeypatch.delenv("RCDPR_CACHE")
    assert MapStore().root == pathlib.Path.home() / ".cache" / "rcdpr" / "maps"


# ----------------------------------------------------------------------------- files
def random_map(shape=(7, 5), seed=0):
    rng = np.random.default_rng(seed)
    f = rng.random(shape) > 0.5
    m = rng.normal(size=shape)
    m[0, 0] = -np.inf
    t = np.where(f, rng.random(shape), np.nan)
    return FeasibilityMap(feasible=f, capacity_margin=m, tension_norm=t, position_error=t * 1e-3,
                          failed=rng.integers(0, 16, shape).astype(np.uint8), meta={"case": "x"})


KEY = "ab" * 32


def test_save_load_roundtrip_and_atomic(tmp_path):
    st = MapStore(tmp_path)
    fm = random_map()
    st.save(fm, KEY)
    got = st.load(KEY)
    assert_maps_equal(got, fm)
    assert got.key == KEY and got.meta["case"] == "x"
    assert [p.name for p in tmp_path.iterdir()] == [f"{KEY}.h5"]  # no temp file left
    assert st.keys() == [KEY] and st.contains(KEY)
    st.delete(KEY)
    assert st.load(KEY) is None and not st.contains(KEY)


def test_bad_key_is_rejected(tmp_path):
    from rcdpr.errors import MapStoreError

    with pytest.raises(MapStoreError):
        MapStore(tmp_path).file_for("../../etc/passwd")


@pytest.mark.parametrize("damage", ["flip", "truncate", "garbage", "incomplete", "other_key"])
def test_corrupted_or_foreign_file_is_detected(tmp_path, damage):
    import h5py

    st = MapStore(tmp_path)
    st.save(random_map((40, 30)), KEY)
    f = st.file_for(KEY)
    raw = bytearray(f.read_bytes())
    if damage == "flip":
        with h5py.File(f, "r") as h:
            off = h["capacity_margin"].id.get_offset() or h["capacity_margin"].id.get_chunk_info(0).byte_offset
        raw[off + 100] ^= 0xFF
        f.write_bytes(bytes(raw))
    elif damage == "truncate":
        f.write_bytes(bytes(raw[: len(raw) // 2]))
    elif damage == "garbage":
        f.write_bytes(b"not an hdf5 file")
    elif damage == "incomplete":
        with h5py.File(f, "a") as h:
            h.attrs["complete"] = False
    elif damage == "other_key":
        os.replace(f, st.file_for("cd" * 32))
        st.file_for("cd" * 32).rename(f)
        with h5py.File(f, "a") as h:
            h.attrs["key"] = "cd" * 32
    assert st.load(KEY) is None
    assert not f.exists()  # discarded, so the next request recomputes


def test_corrupted_store_is_recomputed_and_then_served(small, tmp_path):
    p, path = small
    st = MapStore(tmp_path)
    a = compute_map(p, path, store=st)
    assert not a.meta["cache_hit"]
    b = compute_map(p, path, store=st)
    assert b.meta["cache_hit"]
    assert_maps_equal(a, b)
    f = st.file_for(a.key)
    f.write_bytes(f.read_bytes()[:-200])  # truncated
    c = compute_map(p, path, store=st)
    assert not c.meta["cache_hit"]
    assert_maps_equal(a, c)
    assert compute_map(p, path, store=st).meta["cache_hit"]


def test_map_of_another_problem_is_never_served(small, tmp_path):
    p, path = small
    st = MapStore(tmp_path)
    a = compute_map(p, path, store=st)
    d, _ = problem_data()
    d["task"]["mass"] = 60.0
    q = make(d)
    b = compute_map(q, path, store=st)
    assert not b.meta["cache_hit"] and b.key != a.key
    assert not np.array_equal(a.capacity_margin, b.capacity_margin)


def test_unreadable_chunk_file_is_recomputed(small, tmp_path):
    p, path = small
    st = MapStore(tmp_path)
    key = map_key(p, path)
    ref = compute_map(p, path)
    st.save_chunk(key, 0, 2, {f: getattr(ref, f)[0:2] for f in FIELDS})
    (st.work_dir(key) / "c2-4.npz").write_bytes(b"junk")
    fm = compute_map(p, path, store=st, chunk_size=2, workers=1)
    assert fm.meta["chunks_resumed"] == 1
    assert_maps_equal(fm, ref)


# ----------------------------------------------------------------------------- rcdpr map
def test_cli_map_writes_npz_png_and_summary(tmp_path, capsys, monkeypatch):
    d, src = problem_data()
    d["path"] = str(src.parent / "tubular-outer.path.yaml")
    y = tmp_path / "small.yaml"
    y.write_text(yaml.safe_dump(d))
    out = tmp_path / "out"
    args = ["map", str(y), "--out", str(out), "--cache-dir", str(tmp_path / "cache"), "--quiet"]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "cache hit: no" in text and "feasible poses" in text and "pose_error" in text
    z = np.load(out / "tubular-outer-map.npz")
    assert sorted(z.files) == sorted([*FIELDS, "key"])
    assert str(z["key"]) == next((tmp_path / "cache").glob("*.h5")).stem
    assert z["feasible"].shape == (8, 450)
    assert (out / "tubular-outer-map.png").stat().st_size > 10_000
    assert main(args) == 0
    assert "cache hit: yes" in capsys.readouterr().out
    assert main(args[:1] + [str(y), "--chunk-size", "0", "--no-cache"]) == 2
    assert "--chunk-size" in capsys.readouterr().err


def test_feasibility_map_shapes_name_the_field():
    from rcdpr.errors import ProblemError
    f = np.ones((2, 3), bool)
    z = np.zeros((2, 3))
    for args, field in [((np.ones(3, bool), z, z, z, z), "fmap.feasible"),
                        ((f, z, np.zeros((2, 2)), z, z), "fmap.tension_norm"),
                        ((f, z, z, z, np.zeros((3, 2))), "fmap.failed")]:
        with pytest.raises(ProblemError) as e:
            FeasibilityMap(*args)
        assert e.value.field == field
