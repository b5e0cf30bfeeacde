"""The wrench kernels for any cable count m (6 <= m <= MAX_CABLES): agreement with the references.

Capacity margin (eq. 19): the compiled kernel (m <= 8 per-subset null-space form, m > 8 facet
tree) against the numpy per-subset SVD reference and, for its sign, one scipy LP per required
wrench vertex; minimum-norm tensions (§2.2): the compiled closed forms / Goldfarb–Idnani dual
method against OSQP and the KKT conditions. Scenes: random suspended robots at m = 6, 7, 8, 10,
12, 16 and degenerate wrench matrices (rank 5, repeated columns, a cable through the platform
centre). Plus the cable-count refusal and the map of the 12-cable example cell against the
plain per-pose evaluation. Sizes are kept small: the references cost up to ~10 ms per pose.
"""

from __future__ import annotations

import copy
import math
import pathlib
import types
import warnings

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from rcdpr.admission import MAX_CABLES, MIN_CABLES
from rcdpr.constraints import _wrench_kernels as K
from rcdpr.constraints import wrench
from rcdpr.constraints.evaluate import evaluate_poses
from rcdpr.constraints.statics import cable_geometry, wrench_matrix
from rcdpr.errors import ProblemError
from rcdpr.mapping.engine import compute_map
from rcdpr.mapping.key import MapSettings
from rcdpr.model import load_problem, parse_problem
from test_wrench import _check_kkt, lp_feasible, lp_slack

CELL12 = pathlib.Path(__file__).resolve().parents[1] / "examples" / "cells" / "cell12" / "cell12.yaml"
MS = (6, 7, 8, 10, 12, 16)
W_E = np.array([5.0, -3.0, -300.0, 1.0, 0.5, 0.0])  # external wrench of the tension tests


def scene(m, n, rng, *, through_centre=False):
    """A suspended robot with m cables: exit points near a circle at 4 m, crossed anchors.

    Returns W (n, 6, m), tension bounds, required-wrench vertices and r_g. With
    ``through_centre`` the first anchor is the platform centre (its moment column is zero).
    """
    ang_a = np.deg2rad(np.arange(m) * 360 / m)
    ang_b = ang_a + np.deg2rad(25) * (-1.0) ** np.arange(m)
    A0 = np.column_stack([2.0 * np.cos(ang_a), 2.0 * np.sin(ang_a), np.full(m, 4.0)])
    A0[1::3, 2] = 0.3  # some cables pull down
    b = np.column_stack([0.2 * np.cos(ang_b), 0.2 * np.sin(ang_b), np.where(A0[:, 2] > 1, 0.1, -0.1)])
    if through_centre:
        b[0] = 0.0
    A = A0 + rng.normal(0, 0.2, (n, m, 3))
    r = 1.6 if m > 8 else 0.6  # workspace half-width: both outcomes at every m
    t = np.column_stack([rng.uniform(-r, r, n), rng.uniform(-r, r, n), rng.uniform(2 - r, 2 + r, n)])
    g = cable_geometry(A, t, np.eye(3), b)
    lo = rng.uniform(0.0, 20.0, m)
    hi = lo + rng.uniform(300.0, 1500.0, m) * (8.0 / m) ** 1.5
    verts = np.array([[fx, fy, -300.0, mx, 0, 0] for fx in (-20, 20) for fy in (-20, 20) for mx in (-2, 2)])
    return wrench_matrix(g.unit, g.r), lo, hi, verts, float(np.sqrt(np.mean(np.sum(b ** 2, axis=1))))


def n_poses(m):
    """Poses per test at m: the numpy reference costs ~C(m, 5) SVDs per pose."""
    return {6: 200, 7: 200, 8: 120, 10: 60, 12: 25, 16: 6}[m]


def check_margin(W, lo, hi, verts, rg, *, lp_every=1):
    """Fast == reference (values, -inf pattern); sign == one LP per vertex; sign_only bound."""
    S = wrench.capacity_margin(W, lo, hi, verts, rg)
    Sr = wrench.capacity_margin_reference(W, lo, hi, verts, rg)
    assert not np.any(np.isnan(S))
    assert_array_equal(np.isneginf(S), np.isneginf(Sr))
    fin = np.isfinite(Sr)
    assert_allclose(S[fin], Sr[fin], rtol=1e-9, atol=1e-9 * hi.max())
    for p in range(0, len(W), lp_every):
        if abs(S[p]) > 1e-6 * hi.max():
            assert (S[p] > 0) == all(lp_feasible(W[p], lo, hi, w) for w in verts), p
    Ss = wrench.capacity_margin(W, lo, hi, verts, rg, sign_only=True)
    assert_array_equal(Ss > 0, S > 0)
    assert_array_equal(Ss[S > 0], S[S > 0])
    assert np.all(Ss[S <= 0] >= S[S <= 0] - 1e-12 * hi.max())
    return S


def check_tensions(W, w, lo, hi):
    """Fast == OSQP where both exist; existence == the LP; KKT; never the QP fallback."""
    status = np.empty(len(W), np.int8)
    K.tensions_serial(np.ascontiguousarray(W), -w[None], lo, hi, wrench.RANK_TOL,
                      np.empty(W.shape[::2]), status)
    assert not np.any(status == K.FALLBACK)
    tau, ok = wrench.min_norm_tensions(W, w, lo, hi)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tq, okq = wrench.min_norm_tensions_qp(W, w, lo, hi)
    slack = np.array([lp_slack(W[p], lo, hi, w) for p in range(len(W))])
    dec = np.abs(slack) > 1e-6 * hi.max()
    assert_array_equal(ok[dec], slack[dec] > 0)
    both = ok & okq
    assert_allclose(tau[both], tq[both], rtol=1e-6, atol=1e-6 * hi.max())
    for p in np.flatnonzero(ok):
        _check_kkt(W[p], w, lo, hi, tau[p], tol=1e-6)
    return ok


# --------------------------------------------------------------------------- capacity margin
@pytest.mark.parametrize("m", MS)
def test_margin_matches_reference_and_lp(m):
    W, lo, hi, verts, rg = scene(m, n_poses(m), np.random.default_rng(m))
    S = check_margin(W, lo, hi, verts, rg, lp_every=1 if m <= 12 else 2)
    assert 0 < np.mean(S > 0) < 1  # both outcomes occur


@pytest.mark.parametrize("m", MS)
def test_margin_degenerate_wrench_matrices(m):
    rng = np.random.default_rng(1000 + m)
    n = max(4, n_poses(m) // 4)
    W, lo, hi, verts, rg = scene(m, n, rng)
    # rank 5: -inf for both implementations
    U, s, Vt = np.linalg.svd(W)
    s[:, 5] = 0.0
    W5 = np.einsum("nij,nj,njk->nik", U[:, :, :6], s, Vt[:, :6, :])
    assert np.all(np.isneginf(wrench.capacity_margin(W5, lo, hi, verts, rg)))
    assert np.all(np.isneginf(wrench.capacity_margin_reference(W5, lo, hi, verts, rg)))
    # repeated columns (two cables on the same line): many subsets span no facet
    if m > 6:
        Wr = W.copy()
        Wr[:, :, 1] = Wr[:, :, 0]
        Wr[:, :, m - 1] = Wr[:, :, 2]
        check_margin(Wr, lo, hi, verts, rg)
    # a cable through the platform centre (zero moment column)
    Wc, lo, hi, verts, rg = scene(m, n, rng, through_centre=True)
    assert np.all(Wc[:, 3:, 0] == 0.0)
    check_margin(Wc, lo, hi, verts, rg)


@settings(max_examples=20, deadline=None)
@given(m=st.sampled_from((7, 9, 10, 11, 12)), seed=st.integers(0, 2 ** 32 - 1),
       tmin=st.floats(0.0, 200.0), span=st.floats(100.0, 5000.0))
def test_margin_property_any_m(m, seed, tmin, span):
    rng = np.random.default_rng(seed)
    W, _, _, verts, rg = scene(m, 2, rng)
    lo = np.full(m, tmin)
    hi = lo + span
    check_margin(W, lo, hi, verts, rg)


def test_margin_threads_and_batch_paths_agree_at_m12():
    W, lo, hi, verts, rg = scene(12, 400, np.random.default_rng(5))  # above the parallel threshold
    S1 = wrench.capacity_margin(W, lo, hi, verts, rg, threads=1)
    S2 = wrench.capacity_margin(W, lo, hi, verts, rg, threads=2)
    assert_array_equal(S1, S2)
    assert_array_equal(wrench.capacity_margin(W.reshape(20, 20, 6, 12), lo, hi, verts, rg).ravel(), S1)


# --------------------------------------------------------------------------- tensions
@pytest.mark.parametrize("m", MS + (20,))
def test_tensions_match_osqp_lp_and_kkt(m):
    rng = np.random.default_rng(50 + m)
    W, lo, hi, _, _ = scene(m, 60, rng)
    ok = check_tensions(W, W_E, lo, hi)
    assert 0 < ok.mean() < 1


@pytest.mark.parametrize("m", (7, 8, 12, 16))
def test_tensions_degenerate_wrench_matrices(m):
    rng = np.random.default_rng(70 + m)
    W, lo, hi, _, _ = scene(m, 30, rng)
    # repeated columns: the least-distance problem has identical constraint rows
    Wr = W.copy()
    Wr[:, :, 1] = Wr[:, :, 0]
    check_tensions(Wr, W_E, lo, hi)
    # rank 5 with the wrench in the range of W (consistent): solved in the (m - 5)-dim null space
    U, s, Vt = np.linalg.svd(W)
    s[:, 5] = 0.0
    W5 = np.einsum("nij,nj,njk->nik", U[:, :, :6], s, Vt[:, :6, :])
    w5 = -np.einsum("nij,j->ni", W5, np.full(m, 0.5 * (lo.max() + hi.min())))  # a feasible tau exists
    for p in range(len(W5)):
        check_tensions(W5[p:p + 1], w5[p], lo, hi)
    # ... and inconsistent (generic wrench): no solution
    tau, ok = wrench.min_norm_tensions(W5, W_E, lo, hi)
    assert not ok.any() and np.all(np.isnan(tau))
    # a cable through the platform centre
    Wc, lo, hi, _, _ = scene(m, 30, rng, through_centre=True)
    check_tensions(Wc, W_E, lo, hi)


# --------------------------------------------------------------------------- cable-count limit
def _small_robot_data(m):
    ang = np.arange(m) * 2 * np.pi / m
    anchors = np.column_stack([0.2 * np.cos(ang), 0.2 * np.sin(ang), np.where(np.arange(m) % 2, 0.1, -0.1)])
    exits = np.column_stack([2.0 * np.cos(ang), 2.0 * np.sin(ang), np.where(np.arange(m) % 2, 3.0, 0.5)])
    return {
        "name": f"m{m}",
        "robot": {"anchors": anchors.round(6).tolist(), "cable_diameter": 0.002, "stiffness": 1e5,
                  "tension_max": 1000.0},
        "layout": {"parameters": {"h": [0.0]}, "exit_points": [[float(a), float(b), f"{c} + h"] for a, b, c in exits],
                   "base": {"min": [-3, -3, 0], "max": [3, 3, 4]}},
        "task": {"mass": 5.0, "position_error_max": 0.002, "orientation_error_max": 0.02},
        "path": {"via_points": {"A": [0, 0, 1.5], "B": [0.2, 0, 1.5]}, "segments": [["A", "B"]], "n_points": 3},
    }


@pytest.mark.parametrize("m", [MIN_CABLES, MAX_CABLES])
def test_cable_counts_at_the_limits_are_accepted(m):
    assert parse_problem(_small_robot_data(m)).robot.n_cables == m


@pytest.mark.parametrize("m", [1, 5, MAX_CABLES + 1, 100, 5000])
def test_cable_count_outside_the_limits_is_one_line_naming_the_field_and_limit(m):
    with pytest.raises(ProblemError) as err:
        parse_problem(_small_robot_data(m))
    text = str(err.value)
    assert "\n" not in text and text.startswith("robot.anchors: ")
    assert f"{m} cables" in text and f"{MIN_CABLES} to {MAX_CABLES}" in text


def test_kernels_refuse_more_cables_than_the_limit():
    W = np.ones((2, 6, MAX_CABLES + 1))
    for f in (lambda: wrench.capacity_margin(W, np.zeros(25), np.ones(25), np.zeros(6), 1.0),
              lambda: wrench.min_norm_tensions(W, np.zeros(6), np.zeros(25), np.ones(25))):
        with pytest.raises(ProblemError, match=f"supported {MAX_CABLES}"):
            f()
    assert math.comb(MAX_CABLES, 5) == 42_504


# --------------------------------------------------------------------------- the map at m = 12
def test_map_of_the_12_cable_cell_equals_plain_evaluation():
    data = yaml.safe_load(CELL12.read_text())
    data = copy.deepcopy(data)
    data["layout"]["parameters"]["zh"]["values"] = [2.6, 3.4]
    data["layout"]["parameters"]["zl"]["values"] = [0.6, 1.2, 1.4]
    data["layout"]["parameters"]["ys"]["values"] = [0.0, 0.6, 1.0]  # 3 x 2 x 3 x 3 = 54 configs
    p = parse_problem(data, base_dir=CELL12.parent, source=CELL12)
    full = p.discretized_path()
    path = types.SimpleNamespace(positions=full.positions[::16].copy(), rotations=full.rotations[::16].copy())
    fm = compute_map(p, path, settings=MapSettings(metrics="all"))
    n_c, n_p = fm.feasible.shape
    j, i = (a.reshape(-1) for a in np.meshgrid(np.arange(n_c), np.arange(n_p), indexing="ij"))
    ev = evaluate_poses(p, j, path.positions[i], path.rotations[i])
    assert_array_equal(fm.feasible[j, i], ev.feasible)
    assert_array_equal(fm.failed[j, i], ev.failed)
    assert_allclose(fm.capacity_margin[j, i], ev.capacity_margin, rtol=1e-12, atol=1e-9)
    assert_allclose(fm.tension_norm[j, i], ev.tension_norm, rtol=1e-12, atol=1e-9, equal_nan=True)
    assert_allclose(fm.position_error[j, i], ev.position_error, rtol=1e-9, atol=1e-15, equal_nan=True)
    assert 0 < fm.feasible.mean() < 1
    # culled: the same F, the same metrics where F = 1, wrench bits a subset
    cull = compute_map(p, path, settings=MapSettings(metrics="culled"))
    assert_array_equal(cull.feasible, fm.feasible)
    f = fm.feasible
    for name in ("capacity_margin", "tension_norm", "position_error"):
        assert_array_equal(getattr(cull, name)[f], getattr(fm, name)[f])
    assert not np.any(cull.failed & ~fm.failed)
    ok = np.isfinite(cull.capacity_margin)
    assert_array_equal(cull.capacity_margin[ok] > 0, fm.capacity_margin[ok] > 0)
    assert load_problem(CELL12).robot.n_cables == 12
