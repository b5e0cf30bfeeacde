"""Tests of the feasibility-map engine (rcdpr.mapping.engine, paper §3.6, Definition 1, eq. 10).

The map is checked against the plain per-pose evaluation (rcdpr.constraints.evaluate.evaluate_poses, one
call per (configuration, point), no deduplication, no gather kernels) on a small full problem
and on a random sample of the bundled outer case with a subsampled path; the gather kernels are
checked against numpy; chunking, worker counts and the dask backend must give identical maps.
"""

from __future__ import annotations

import copy
import types

import numpy as np
import pytest
from hypothesis import given, strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from rcdpr.constraints import collision, statics
from rcdpr.mapping import engine
from rcdpr.errors import Cancelled, ProblemError
from rcdpr.constraints.evaluate import evaluate_poses
from rcdpr.constraints.evaluate import CONSTRAINT_BITS
from rcdpr.mapping.engine import compute_map, plan_chunks
from rcdpr.mapping.key import MapSettings
from rcdpr.model import load_problem, parse_problem
from rcdpr.mapping.store import MapStore

from maputil import FIELDS, outer_case_data, sub_path

def small_problem(values=None, **task):
    """The outer case with few design-parameter values (a small full problem)."""
    data, src = outer_case_data(values or {"v1": [-2.1, -1.1, 1.35], "v2": [0.6, 2.4],
                                           "v3": [1.1, 2.1], "v4": [0.6, 3.4]})
    data["task"].update(task)
    return parse_problem(data, base_dir=src.parent, source=src)


@pytest.fixture(scope="module")
def small():
    p = small_problem()
    return p, sub_path(p, 30)


def assert_maps_equal(a, b):
    for f in FIELDS:
        assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def plain(problem, path, j, i):
    return evaluate_poses(problem, j, path.positions[i], path.rotations[i])


def compare_with_plain(fm, ev, j, i, *, all_metrics=True):
    assert_array_equal(fm.feasible[j, i], ev.feasible)
    if all_metrics:
        assert_array_equal(fm.failed[j, i], ev.failed)
        assert_allclose(fm.capacity_margin[j, i], ev.capacity_margin, rtol=1e-12, atol=1e-9)
        assert_allclose(fm.tension_norm[j, i], ev.tension_norm, rtol=1e-12, atol=1e-9, equal_nan=True)
        assert_allclose(fm.position_error[j, i], ev.position_error, rtol=1e-9, atol=1e-15, equal_nan=True)
    else:
        f = ev.feasible
        assert_allclose(fm.capacity_margin[j, i][f], ev.capacity_margin[f], rtol=1e-12)
        assert_allclose(fm.tension_norm[j, i][f], ev.tension_norm[f], rtol=1e-12)
        assert_allclose(fm.position_error[j, i][f], ev.position_error[f], rtol=1e-9)


# ------------------------------------------------------------------------ equals plain evaluation
def test_small_full_map_equals_plain_evaluation(small):
    p, path = small
    fm = compute_map(p, path, settings=MapSettings(metrics="all"), workers=1)
    n_c, n_p = fm.feasible.shape
    assert (n_c, n_p) == (p.configurations().n_configs, path.positions.shape[0])
    j, i = (a.reshape(-1) for a in np.meshgrid(np.arange(n_c), np.arange(n_p), indexing="ij"))
    ev = plain(p, path, j, i)
    compare_with_plain(fm, ev, j, i)
    # the problem is not trivial: every constraint fails somewhere and some poses are feasible
    assert 0 < fm.feasible.mean() < 1
    for bit in CONSTRAINT_BITS.values():
        assert np.any(fm.failed & bit)


def test_bundled_subsampled_map_matches_plain_sample():
    p = load_problem("tubular-outer")
    path = sub_path(p, 45)  # 10 path points x 14,400 configurations
    fm = compute_map(p, path, settings=MapSettings(metrics="all"))
    rng = np.random.default_rng(0)
    j = rng.integers(0, fm.n_configs, 400)
    i = rng.integers(0, fm.n_points, 400)
    # include feasible entries for sure
    fj, fi = np.nonzero(fm.feasible)
    k = rng.choice(fj.size, 100, replace=False)
    j, i = np.concatenate([j, fj[k]]), np.concatenate([i, fi[k]])
    compare_with_plain(fm, plain(p, path, j, i), j, i)


def test_culled_metrics_same_feasibility_and_cheap_bits(small):
    p, path = small
    full = compute_map(p, path, settings=MapSettings(metrics="all"))
    cull = compute_map(p, path, settings=MapSettings(metrics="culled"))
    assert_array_equal(cull.feasible, full.feasible)
    f = full.feasible
    for name in ("capacity_margin", "tension_norm", "position_error"):
        assert_array_equal(getattr(cull, name)[f], getattr(full, name)[f])
    cheap = CONSTRAINT_BITS["cable_interference"] | CONSTRAINT_BITS["environment_collision"]
    assert_array_equal(cull.failed & cheap, full.failed & cheap)
    # the expensive bits of the culled map are a subset of the exact ones
    assert not np.any(cull.failed & ~full.failed)
    # the margin is evaluated exactly where the cheap constraints pass
    assert_array_equal(np.isnan(cull.capacity_margin), (full.failed & cheap) != 0)


def test_disabled_constraint_never_sets_its_bit(small):
    p, path = small
    s = MapSettings(constraints=("wrench_feasibility", "pose_error"), metrics="all")
    fm = compute_map(p, path, settings=s)
    full = compute_map(p, path, settings=MapSettings(metrics="all"))
    cheap = CONSTRAINT_BITS["cable_interference"] | CONSTRAINT_BITS["environment_collision"]
    assert not np.any(fm.failed & cheap)
    assert_array_equal(fm.failed, full.failed & ~np.uint8(cheap))
    assert_array_equal(fm.feasible, (full.failed & ~np.uint8(cheap)) == 0)


# ------------------------------------------------------------------------ gather kernels vs numpy
def test_gathered_wrench_and_distances_equal_direct_numpy(small):
    from rcdpr.mapping import _kernels as K

    p, path = small
    ctx = engine.prepare(p, path)
    inv = np.ascontiguousarray(ctx.inverse[3:11])
    nc, n_p = inv.shape[0], ctx.n_points
    W = np.empty((nc * n_p, 6, ctx.n_cables))
    K.gather_wrench(ctx.wtab, inv, W)
    exits = p.configurations().exit_points(np.arange(3, 11))  # (nc, m, 3)
    a = np.broadcast_to(exits[:, None], (nc, n_p) + exits.shape[1:])
    g = statics.cable_geometry(a, path.positions[None], path.rotations[None], p.robot.anchors)
    assert_allclose(W.reshape(nc, n_p, 6, -1), statics.wrench_matrix(g.unit, g.r), rtol=1e-13, atol=1e-15)
    q = np.array([0, 5, n_p + 2, nc * n_p - 1])
    Wq = np.empty((q.size, 6, ctx.n_cables))
    K.gather_wrench_at(ctx.wtab, inv, q, Wq)
    assert_array_equal(Wq, W[q])
    # cable-cable distance: deduplicated pairs vs the numpy reference (a different algorithm)
    B = path.positions[None, :, None, :] + g.r
    ref = collision.cable_cable_min_distance(a, B, backend="numpy")
    assert_allclose(engine._cable_cable(ctx, inv), ref, rtol=1e-10, atol=1e-12)
    # cable-environment distance: min over cables of the per-segment distance
    denv = np.empty((nc, n_p))
    K.gather_min(ctx.dtab, inv, denv)
    ref = collision.environment_min_distance(a, B, p.environment).min(axis=-1)
    assert_allclose(denv, ref, rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------------ chunking and backends
def test_chunking_and_workers_give_identical_maps(small):
    p, path = small
    ref = compute_map(p, path, workers=1, chunk_size=1000, estimate=False)
    assert ref.meta["chunks_computed"] == 1
    for cs, w in ((1, 1), (5, 2), (7, 3)):
        fm = compute_map(p, path, workers=w, chunk_size=cs, estimate=False)
        assert fm.meta["chunks_computed"] == -(-fm.n_configs // cs)
        assert_maps_equal(fm, ref)
        # with the time estimate, its sample's rows are chunks too
        assert_maps_equal(compute_map(p, path, workers=w, chunk_size=cs), ref)


def test_dask_local_cluster_gives_identical_map(small):
    pytest.importorskip("distributed")
    p, path = small
    ref = compute_map(p, path, workers=1)
    fm = compute_map(p, path, scheduler="local", workers=2, chunk_size=6)
    assert fm.meta["backend"] == "dask-local"
    assert_maps_equal(fm, ref)


def test_dask_scheduler_address(small):
    distributed = pytest.importorskip("distributed")
    p, path = small
    ref = compute_map(p, path, workers=1)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, host="127.0.0.1") as cluster:
        fm = compute_map(p, path, scheduler=cluster.scheduler_address, chunk_size=10)
    assert fm.meta["backend"] == "dask"
    assert_maps_equal(fm, ref)


def test_plan_chunks_covers_the_gaps():
    assert plan_chunks(10, 4) == [(0, 4), (4, 8), (8, 10)]
    assert plan_chunks(10, 3, done=[(3, 6)]) == [(0, 3), (6, 9), (9, 10)]
    assert plan_chunks(10, 100, done=[(0, 2), (5, 7)]) == [(2, 5), (7, 10)]
    assert plan_chunks(4, 2, done=[(0, 4)]) == []
    with pytest.raises(ProblemError, match="chunk_size"):
        plan_chunks(4, 0)


@given(n=st.integers(1, 80), size=st.integers(1, 12),
       cuts=st.lists(st.integers(0, 80), min_size=0, max_size=6))
def test_plan_chunks_property_partition(n, size, cuts):
    cuts = sorted(min(c, n) for c in cuts)
    done = [(a, b) for a, b in zip(cuts[::2], cuts[1::2]) if a < b]
    todo = plan_chunks(n, size, done)
    cover = np.zeros(n, int)
    for a, b in todo + done:
        cover[a:b] += 1
    assert np.all(cover == 1)  # every configuration exactly once
    assert all(0 < b - a <= size for a, b in todo)


def test_auto_chunk_size_respects_memory_budget():
    per_config = 450 * 8 * engine.BYTES_PER_POSE_PER_CABLE
    cs = engine.auto_chunk_size(14400, 450, 8, workers=2, memory_budget=100 * per_config)
    assert cs == 50
    assert engine.auto_chunk_size(10, 450, 8, workers=2, memory_budget=1 << 40) <= 2
    assert engine.auto_chunk_size(14400, 450, 8, workers=2) >= 1


# ------------------------------------------------------------------------ progress, cancel, resume
def test_progress_reports_fractions_and_eta(small):
    p, path = small
    calls = []
    compute_map(p, path, workers=1, chunk_size=4, estimate=False,
                progress=lambda u: calls.append((u.fraction, u.eta)) if u.stage == "feasibility map"
                else None)
    fr = [c[0] for c in calls]
    assert len(calls) == 1 + -(-p.configurations().n_configs // 4)     # the start, every chunk
    assert fr[0] == 0.0 and np.all(np.diff(fr) > 0) and fr[-1] == pytest.approx(1.0)
    assert all(eta >= 0 for _, eta in calls[1:]) and calls[-1][1] == pytest.approx(0.0)


def test_cancel_then_resume_computes_only_remaining_chunks(small, tmp_path):
    p, path = small
    store = MapStore(tmp_path)
    n_c = p.configurations().n_configs
    k = 3
    done = []
    with pytest.raises(Cancelled):
        compute_map(p, path, workers=1, chunk_size=5, store=store, estimate=False,
                    progress=lambda u: done.append(u.fraction) if u.stage == "feasibility map" and u.done
                    else None, should_cancel=lambda: len(done) >= k)
    from rcdpr.mapping.key import map_key

    key = map_key(p, path)
    assert store.load(key) is None  # no partial map in the store
    assert store.finished_chunks(key) == [(0, 5), (5, 10), (10, 15)]
    computed = []
    real = engine.compute_chunk

    def spy(ctx, s, e):
        computed.append((s, e))
        return real(ctx, s, e)

    engine.compute_chunk = spy
    try:                                         # (no time estimate: its sample makes chunks)
        fm = compute_map(p, path, workers=1, chunk_size=5, store=store, estimate=False)
    finally:
        engine.compute_chunk = real
    assert fm.meta["chunks_resumed"] == k
    assert sorted(computed) == [(s, min(s + 5, n_c)) for s in range(15, n_c, 5)]
    assert_maps_equal(fm, compute_map(p, path, workers=1))
    assert not store.work_dir(key).exists()
    assert compute_map(p, path, store=store).meta["cache_hit"]


def test_cancel_with_threads_and_before_start(small, tmp_path):
    p, path = small
    with pytest.raises(Cancelled):
        compute_map(p, path, workers=1, should_cancel=lambda: True)
    n = []
    with pytest.raises(Cancelled):
        compute_map(p, path, workers=2, chunk_size=2,
                    progress=lambda u: n.append(u.done) if u.stage == "feasibility map" and u.done
                    else None, should_cancel=lambda: len(n) >= 2)
    assert len(n) < -(-p.configurations().n_configs // 2)


# ------------------------------------------------------------------------ bad input
def test_bad_arguments_raise_problem_error(small):
    p, path = small
    with pytest.raises(ProblemError, match="chunk_size"):
        compute_map(p, path, chunk_size=0)
    with pytest.raises(ProblemError, match="workers"):
        compute_map(p, path, workers=0)
    with pytest.raises(ProblemError, match="scheduler"):
        compute_map(p, path, scheduler=3)
    with pytest.raises(ProblemError, match="settings.constraints"):
        MapSettings(constraints=("wrench",))
    with pytest.raises(ProblemError, match="settings.metrics"):
        MapSettings(metrics="some")
    bad = types.SimpleNamespace(positions=np.zeros((4, 2)), rotations=np.zeros((4, 3, 3)))
    with pytest.raises(ProblemError, match="path.positions"):
        compute_map(p, bad)
    bad = types.SimpleNamespace(positions=np.zeros((4, 3)), rotations=np.zeros((3, 3, 3)))
    with pytest.raises(ProblemError, match="path.rotations"):
        compute_map(p, bad)
    bad = types.SimpleNamespace(positions=np.full((2, 3), np.nan), rotations=np.tile(np.eye(3), (2, 1, 1)))
    with pytest.raises(ProblemError, match="path"):
        compute_map(p, bad)
    nopath = copy.copy(p)
    object.__setattr__(nopath, "path", None)
    with pytest.raises(ProblemError, match="path"):
        compute_map(nopath)
