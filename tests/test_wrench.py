"""Tests of rcdpr.constraints.wrench: capacity margin (eqs. 19–21) and minimum-norm tensions (§2.2).

Realistic inputs are the paper's outer case (§4.1), rebuilt here from the paper's numbers
(eqs. 25–40, 48–49) so that these tests do not depend on rcdpr.model.
Independent references: scipy linprog (HiGHS) feasibility LPs, pycapacity's
hyper_plane_shift_method, OSQP through qpsolvers, KKT conditions via scipy lsq_linear.
"""


import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy.optimize import linprog, lsq_linear

from rcdpr.constraints import _wrench_kernels as K
from rcdpr.constraints import wrench
from rcdpr.errors import ProblemError
from rcdpr.constraints.statics import cable_geometry, wrench_matrix

# --------------------------------------------------------------------------- paper outer case
WP = LP = 0.20
HP = 0.25
C0 = 0.035
LS = 7.0
ANCHORS = np.array([  # eqs. 25-32, platform frame [m]
    [-WP / 2 - C0, -LP / 2, -HP / 2], [-WP / 2, -LP / 2 - C0, HP / 2],
    [-WP / 2 - C0, LP / 2, -HP / 2], [-WP / 2, LP / 2 + C0, HP / 2],
    [WP / 2 + C0, LP / 2, -HP / 2], [WP / 2, LP / 2 + C0, HP / 2],
    [WP / 2 + C0, -LP / 2, -HP / 2], [WP / 2, -LP / 2 - C0, HP / 2]])
V13 = np.array([-2.10, -1.85, -1.60, -1.35, -1.10, 1.10, 1.35, 1.60, 1.85, 2.10])  # eqs. 37, 39
V24 = np.array([0.10, 0.35, 0.60, 0.85, 1.10, 1.90, 2.15, 2.40, 2.65, 2.90, 3.15, 3.40])  # eqs. 38, 40
TAU_MIN = np.zeros(8)
TAU_MAX = np.full(8, 6000.0)
W_G = np.array([0.0, 0.0, -310.0, 0.0, 0.0, 0.0])
VERTICES = np.array([W_G + [fx, fy, 0, 0, 0, 0] for fx in (-30.0, 30.0) for fy in (-30.0, 30.0)])
R_G = float(np.sqrt(np.mean(np.sum(ANCHORS ** 2, axis=1))))
SCALE = float(TAU_MAX.max())


def exit_points(v1, v2, v3, v4):
    """Eqs. 33-36: exit points (..., 8, 3) of the outer layout."""
    v1, v2, v3, v4 = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (v1, v2, v3, v4)))
    y = np.full(v1.shape, LS / 2)
    pts = [(v1, -y, v4), (v1, -y, v2), (v1, y, v4), (v1, y, v2),
           (v3, y, v4), (v3, y, v2), (v3, -y, v4), (v3, -y, v2)]
    return np.stack([np.stack(p, axis=-1) for p in pts], axis=-2)


def random_positions(rng, n):
    return np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-3, 3, n), rng.uniform(0.3, 3.3, n)])


def outer_sample(n, seed, shared=None):
    """Random (configuration, position) samples: W (n, 6, 8), exit points, positions.

    shared: None, "v2=v4" (cables share exit points) or "rank5" (v1 = v3 and v2 = v4).
    """
    rng = np.random.default_rng(seed)
    v1, v2, v3, v4 = rng.choice(V13, n), rng.choice(V24, n), rng.choice(V13, n), rng.choice(V24, n)
    if shared in ("v2=v4", "rank5"):
        v4 = v2
    if shared == "rank5":
        v3 = v1
    A = exit_points(v1, v2, v3, v4)
    t = random_positions(rng, n)
    g = cable_geometry(A, t, np.eye(3), ANCHORS)
    return wrench_matrix(g.unit, g.r), A, t


def W_of(A, t, anchors=ANCHORS):
    g = cable_geometry(A, t, np.eye(3), anchors)
    return wrench_matrix(g.unit, g.r)


@pytest.fixture(scope="module")
def outer2000():
    return outer_sample(2000, seed=2016)[0]


# --------------------------------------------------------------------------- LP references
def lp_feasible(W, lo, hi, w):
    """Is there tau with W tau = -w and lo <= tau <= hi? (HiGHS)"""
    res = linprog(np.zeros(W.shape[1]), A_eq=W, b_eq=-w, bounds=np.column_stack([lo, hi]), method="highs")
    assert res.status in (0, 2), res.message
    return res.status == 0


def lp_slack(W, lo, hi, w):
    """max s s.t. W tau = -w, lo + s <= tau <= hi - s (signed interior measure; -inf if W tau = -w has no solution)."""
    m = W.shape[1]
    A_ub = np.block([[-np.eye(m), np.ones((m, 1))], [np.eye(m), np.ones((m, 1))]])
    b_ub = np.concatenate([-lo, hi])
    res = linprog(np.r_[np.zeros(m), -1.0], A_ub=A_ub, b_ub=b_ub, A_eq=np.hstack([W, np.zeros((6, 1))]),
                  b_eq=-w, bounds=[(None, None)] * (m + 1), method="highs")
    assert res.status in (0, 2), res.message
    return -res.fun if res.status == 0 else -np.inf


# --------------------------------------------------------------------------- capacity margin
def test_margin_sign_matches_lp_per_vertex(outer2000):
    """Margin > 0 <=> every required vertex is balanced (LP), on 2000 outer-case samples."""
    W = outer2000
    S = wrench.capacity_margin(W, TAU_MIN, TAU_MAX, VERTICES, R_G)
    feas = np.array([all(lp_feasible(W[p], TAU_MIN, TAU_MAX, w) for w in VERTICES) for p in range(len(W))])
    decided = ~(np.abs(S) < 1e-9 * SCALE)
    assert decided.mean() > 0.99
    assert 0.05 < feas.mean() < 0.95  # both outcomes are well represented
    assert np.array_equal(S[decided] > 0, feas[decided])


def test_fast_margin_matches_reference(outer2000):
    S = wrench.capacity_margin(outer2000, TAU_MIN, TAU_MAX, VERTICES, R_G)
    Sr = wrench.capacity_margin_reference(outer2000, TAU_MIN, TAU_MAX, VERTICES, R_G)
    assert not np.any(np.isnan(S))
    assert np.array_equal(np.isneginf(S), np.isneginf(Sr))
    fin = np.isfinite(Sr)
    assert fin.mean() > 0.95
    assert_allclose(S[fin], Sr[fin], rtol=1e-9, atol=1e-9 * SCALE)


def test_margin_matches_pycapacity():
    algorithms = pytest.importorskip("pycapacity.algorithms")
    W = outer_sample(200, seed=7)[0]
    S = wrench.capacity_margin(W, TAU_MIN, TAU_MAX, VERTICES, R_G)
    Wn = wrench.normalize_wrench_matrix(W, R_G)
    X = -wrench.normalize_wrench(VERTICES, R_G)
    checked = 0
    for p in range(len(W)):
        if not np.isfinite(S[p]):
            assert np.linalg.matrix_rank(Wn[p], tol=1e-9) < 6
            continue
        H, d = algorithms.hyper_plane_shift_method(Wn[p], TAU_MIN, TAU_MAX)
        H, d = np.asarray(H), np.asarray(d).ravel()
        ref = np.min((d[:, None] - H @ X.T) / np.linalg.norm(H, axis=1)[:, None])
        assert_allclose(S[p], ref, rtol=1e-9, atol=1e-9 * SCALE)
        checked += 1
    assert checked > 190


@pytest.mark.parametrize("m", [6, 7, 9, 10])
def test_fast_margin_matches_reference_general_m(m):
    """Null-space dimensions k = 0, 1 (per-subset kernel) and 3, 4 (facet tree), random bounds."""
    rng = np.random.default_rng(100 + m)
    n = 150
    anchors = rng.uniform(-0.3, 0.3, (m, 3))
    A = rng.uniform(-3, 3, (n, m, 3)) + np.array([0, 0, 3.0])
    t = rng.uniform(-1, 1, (n, 3)) + np.array([0, 0, 1.5])
    W = W_of(A, t, anchors)
    lo = rng.uniform(0, 50, m)
    hi = lo + rng.uniform(500, 3000, m)
    verts = np.array([[fx, fy, -100, mx, 0, 0] for fx in (-20, 20) for fy in (-20, 20) for mx in (-2, 2)], float)
    rg = float(np.sqrt(np.mean(np.sum(anchors ** 2, axis=1))))
    S = wrench.capacity_margin(W, lo, hi, verts, rg)
    Sr = wrench.capacity_margin_reference(W, lo, hi, verts, rg)
    assert np.all(np.isfinite(Sr))
    assert_allclose(S, Sr, rtol=1e-9, atol=1e-9 * hi.max())
    # and the sign against the LP on a subset
    for p in range(0, n, 10):
        if abs(S[p]) > 1e-6 * hi.max():
            assert (S[p] > 0) == all(lp_feasible(W[p], lo, hi, w) for w in verts)


def test_shared_exit_points_v2_eq_v4():
    """Cables sharing exit points (v2 = v4): no NaN; -inf exactly where rank < 6; sign matches the LP.

    (Such configurations *can* be wrench feasible: 4 exit points with 2 cables each. The LP
    confirms the positive margins.)
    """
    W = outer_sample(600, seed=11, shared="v2=v4")[0]
    S = wrench.capacity_margin(W, TAU_MIN, TAU_MAX, VERTICES, R_G)
    Sr = wrench.capacity_margin_reference(W, TAU_MIN, TAU_MAX, VERTICES, R_G)
    assert not np.any(np.isnan(S))
    assert np.array_equal(np.isneginf(S), np.isneginf(Sr))
    fin = np.isfinite(Sr)
    assert_allclose(S[fin], Sr[fin], rtol=1e-9, atol=1e-9 * SCALE)
    for p in np.flatnonzero(fin)[::10]:
        if abs(S[p]) > 1e-9 * SCALE:
            assert (S[p] > 0) == all(lp_feasible(W[p], TAU_MIN, TAU_MAX, w) for w in VERTICES)


def test_rank5_configurations_are_minus_inf():
    """v1 = v3 and v2 = v4: all exit points on two points, rank W = 5: -inf, never NaN/positive."""
    W = outer_sample(300, seed=12, shared="rank5")[0]
    assert np.all(np.linalg.matrix_rank(W) == 5)
    for f in (wrench.capacity_margin, wrench.capacity_margin_reference):
        S = f(W, TAU_MIN, TAU_MAX, VERTICES, R_G)
        assert np.all(np.isneginf(S))
    assert not any(lp_feasible(W[p], TAU_MIN, TAU_MAX, VERTICES[0]) for p in range(0, 300, 30))


def test_zero_length_cable_is_minus_inf_not_nan():
    W, A, t = outer_sample(20, seed=13)
    A = A.copy()
    A[:, 2] = t + ANCHORS[2]  # exit point on the platform anchor
    W = W_of(A, t)
    for f in (wrench.capacity_margin, wrench.capacity_margin_reference):
        assert np.all(np.isneginf(f(W, TAU_MIN, TAU_MAX, VERTICES, R_G)))
    tau, ok = wrench.min_norm_tensions(W, W_G, TAU_MIN, TAU_MAX)
    assert not ok.any() and np.all(np.isnan(tau))
    tau, ok = wrench.min_norm_tensions_qp(W[:3], W_G, TAU_MIN, TAU_MAX)
    assert not ok.any() and np.all(np.isnan(tau))


def test_margin_shapes_threads_and_batch_paths():
    W = outer_sample(3000, seed=14)[0]  # above the serial-kernel threshold
    S1 = wrench.capacity_margin(W, TAU_MIN, TAU_MAX, VERTICES, R_G, threads=1)
    S2 = wrench.capacity_margin(W, TAU_MIN, TAU_MAX, VERTICES, R_G, threads=2)
    Sd = wrench.capacity_margin(W, TAU_MIN, TAU_MAX, VERTICES, R_G)
    assert np.array_equal(S1, S2) and np.array_equal(S1, Sd)
    S3 = wrench.capacity_margin(W.reshape(60, 50, 6, 8), TAU_MIN, TAU_MAX, VERTICES, R_G)
    assert S3.shape == (60, 50) and np.array_equal(S3.ravel(), S1)
    s = wrench.capacity_margin(W[5], TAU_MIN, TAU_MAX, VERTICES, R_G)
    assert np.shape(s) == () and s == S1[5]
    assert wrench.capacity_margin(W[:0], TAU_MIN, TAU_MAX, VERTICES, R_G).shape == (0,)
    # a single vertex given as (6,)
    assert_allclose(wrench.capacity_margin(W[:10], TAU_MIN, TAU_MAX, W_G, R_G),
                    wrench.capacity_margin_reference(W[:10], TAU_MIN, TAU_MAX, W_G[None], R_G), rtol=1e-9)


def test_wrench_feasible_lp_helper_agrees_with_margin():
    W = outer_sample(60, seed=15)[0]
    S = wrench.capacity_margin(W, TAU_MIN, TAU_MAX, VERTICES, R_G)
    F = wrench.wrench_feasible_lp(W, TAU_MIN, TAU_MAX, VERTICES)
    keep = np.abs(S) > 1e-9 * SCALE
    assert np.array_equal(F[keep], S[keep] > 0)


# hypothesis properties on the outer case -------------------------------------------------
config_st = st.tuples(*(st.integers(0, len(V)) .map(lambda i, V=V: V[i % len(V)]) for V in (V13, V24, V13, V24)))
position_st = st.tuples(st.floats(-2, 2), st.floats(-3, 3), st.floats(0.3, 3.3)).map(np.array)


@given(config=config_st, t=position_st, shift=st.tuples(*[st.floats(-5, 5)] * 3).map(np.array))
def test_margin_invariant_to_translating_the_scene(config, t, shift):
    A = exit_points(*config)
    S0 = wrench.capacity_margin(W_of(A, t), TAU_MIN, TAU_MAX, VERTICES, R_G)
    S1 = wrench.capacity_margin(W_of(A + shift, t + shift), TAU_MIN, TAU_MAX, VERTICES, R_G)
    if np.isneginf(S0):
        assert np.isneginf(S1)
    else:
        assert_allclose(S1, S0, rtol=1e-8, atol=1e-8 * SCALE)


@given(config=config_st, t=position_st, seed=st.integers(0, 2**31 - 1))
def test_margin_invariant_to_rotating_the_scene(config, t, seed):
    """Rotating exit points, platform pose and required wrenches together (eqs. 20-21 commute
    with rotations) leaves the margin unchanged; exercises non-identity platform orientations."""
    from scipy.spatial.transform import Rotation

    Q = Rotation.random(random_state=seed).as_matrix()
    R0 = Rotation.from_rotvec([0.1, -0.2, 0.05]).as_matrix()
    A = exit_points(*config)

    def margin(A, t, R, verts):
        g = cable_geometry(A, t, R, ANCHORS)
        return wrench.capacity_margin(wrench_matrix(g.unit, g.r), TAU_MIN, TAU_MAX, verts, R_G)

    S0 = margin(A, t, R0, VERTICES)
    rv = np.hstack([VERTICES[:, :3] @ Q.T, VERTICES[:, 3:] @ Q.T])
    S1 = margin(A @ Q.T, Q @ t, Q @ R0, rv)
    if np.isneginf(S0):
        assert np.isneginf(S1)
    else:
        assert_allclose(S1, S0, rtol=1e-8, atol=1e-8 * SCALE)


@given(config=config_st, t=position_st, perm=st.permutations(range(8)),
       hi=st.lists(st.floats(1000, 8000), min_size=8, max_size=8).map(np.array))
def test_margin_invariant_to_permuting_cables(config, t, perm, hi):
    perm = np.array(perm)
    A = exit_points(*config)
    lo = np.linspace(0, 70, 8)
    S0 = wrench.capacity_margin(W_of(A, t), lo, hi, VERTICES, R_G)
    S1 = wrench.capacity_margin(W_of(A[perm], t, ANCHORS[perm]), lo[perm], hi[perm], VERTICES, R_G)
    if np.isneginf(S0):
        assert np.isneginf(S1)
    else:
        assert_allclose(S1, S0, rtol=1e-8, atol=1e-8 * hi.max())


@given(config=config_st, t=position_st, s=st.floats(0.1, 10), rg=st.sampled_from([1.0, R_G]))
def test_margin_scales_with_tau_max(config, t, s, rg):
    """tau_min = 0: scaling tau_max (and the required wrenches) by s scales the margin by s;
    with the zero wrench as the only vertex, scaling tau_max alone does."""
    W = W_of(exit_points(*config), t)
    S0 = wrench.capacity_margin(W, TAU_MIN, TAU_MAX, VERTICES, rg)
    S1 = wrench.capacity_margin(W, TAU_MIN, s * TAU_MAX, s * VERTICES, rg)
    Z0 = wrench.capacity_margin(W, TAU_MIN, TAU_MAX, np.zeros(6), rg)
    Z1 = wrench.capacity_margin(W, TAU_MIN, s * TAU_MAX, np.zeros(6), rg)
    if np.isneginf(S0):
        assert np.isneginf(S1) and np.isneginf(Z1)
    else:
        assert_allclose(S1, s * S0, rtol=1e-8, atol=1e-8 * s * SCALE)
        assert_allclose(Z1, s * Z0, rtol=1e-8, atol=1e-8 * s * SCALE)


# bad input --------------------------------------------------------------------------------
@pytest.mark.parametrize("f", [wrench.capacity_margin, wrench.capacity_margin_reference])
@pytest.mark.parametrize("change, field", [
    (dict(W=np.zeros((5, 8))), "W"),
    (dict(W=np.zeros((6, 5))), "W"),
    (dict(W=np.full((6, 8), np.nan)), "W"),
    (dict(W="abc"), "W"),
    (dict(tau_min=np.zeros(7)), "tau_min"),
    (dict(tau_max=np.zeros((8, 1))), "tau_max"),
    (dict(tau_min=np.full(8, 7000.0)), "tau_max[0]"),
    (dict(tau_max=np.full(8, np.inf)), "tau_max"),
    (dict(wrench_vertices=np.zeros((4, 5))), "wrench_vertices"),
    (dict(wrench_vertices=np.zeros((0, 6))), "wrench_vertices"),
    (dict(r_g=0.0), "r_g"),
    (dict(r_g=np.nan), "r_g"),
    (dict(r_g="x"), "r_g"),
])
def test_margin_bad_input(f, change, field):
    args = dict(W=outer_sample(1, seed=0)[0][0], tau_min=TAU_MIN, tau_max=TAU_MAX,
                wrench_vertices=VERTICES, r_g=R_G)
    args.update(change)
    with pytest.raises(ProblemError) as err:
        f(**args)
    assert err.value.field == field


@pytest.mark.parametrize("threads", [0, -1, 1.5])
def test_bad_threads(threads):
    W = outer_sample(1, seed=0)[0]
    with pytest.raises(ProblemError, match="threads"):
        wrench.capacity_margin(W, TAU_MIN, TAU_MAX, VERTICES, R_G, threads=threads)
    with pytest.raises(ProblemError, match="threads"):
        wrench.min_norm_tensions(W, W_G, TAU_MIN, TAU_MAX, threads=threads)


# --------------------------------------------------------------------------- tensions
@pytest.fixture(scope="module")
def outer_tensions(outer2000):
    tau, ok = wrench.min_norm_tensions(outer2000, W_G, TAU_MIN, TAU_MAX)
    return outer2000, tau, ok


def test_tensions_exist_flag_matches_lp(outer_tensions):
    W, tau, ok = outer_tensions
    assert tau.shape == (2000, 8) and ok.shape == (2000,)
    assert np.array_equal(np.isnan(tau).any(axis=1), ~ok)
    assert np.array_equal(np.isnan(tau).all(axis=1), ~ok)
    idx = np.arange(0, len(W), 2)  # 1000 poses
    slack = np.array([lp_slack(W[p], TAU_MIN, TAU_MAX, W_G) for p in idx])
    decided = np.abs(slack) > 1e-6 * SCALE
    assert decided.mean() > 0.99 and 0.05 < ok[idx].mean() < 0.95
    assert np.array_equal(ok[idx][decided], slack[decided] > 0)


def test_tensions_match_osqp(outer_tensions):
    W, tau, ok = outer_tensions
    idx = np.arange(0, 2000, 5)  # 400 poses
    tq, okq = wrench.min_norm_tensions_qp(W[idx], W_G, TAU_MIN, TAU_MAX)
    assert np.array_equal(okq, ok[idx])
    both = okq & ok[idx]
    assert both.sum() > 40
    err = np.max(np.abs(tq[both] - tau[idx][both]), axis=1)
    assert np.all(err <= 1e-6 * np.maximum(1.0, np.max(np.abs(tq[both]), axis=1)))


def _check_kkt(W, w, lo, hi, tau, tol=1e-7):
    """KKT of min ||tau||^2/2, W tau + w = 0, lo <= tau <= hi:
    tau = W^T nu + mu_lo (on active lower bounds) - mu_hi (active upper), mu >= 0."""
    scale = max(1.0, np.max(np.abs(hi)))
    assert np.max(np.abs(W @ tau + w)) <= 1e-9 * scale * (1 + np.max(np.abs(W)))
    assert np.all(tau >= lo) and np.all(tau <= hi)
    act_lo = np.flatnonzero(tau <= lo + tol * scale)
    act_hi = np.flatnonzero(tau >= hi - tol * scale)
    m = len(tau)
    M = np.hstack([W.T, np.eye(m)[:, act_lo], -np.eye(m)[:, act_hi]])
    lb = np.r_[np.full(6, -np.inf), np.zeros(len(act_lo) + len(act_hi))]
    res = lsq_linear(M, tau, bounds=(lb, np.full(M.shape[1], np.inf)), method="bvls", tol=1e-14)
    assert np.linalg.norm(M @ res.x - tau) <= 1e-7 * max(1.0, np.linalg.norm(tau))
    return len(act_lo) + len(act_hi)


def test_tensions_kkt(outer_tensions):
    W, tau, ok = outer_tensions
    n_active = [_check_kkt(W[p], W_G, TAU_MIN, TAU_MAX, tau[p]) for p in np.flatnonzero(ok)[:300]]
    assert sum(a > 0 for a in n_active) > 10  # the bound-constrained branch is exercised


def suspended_scene(m, n, rng):
    """A generic suspended robot with m cables (exit points on a circle at 4 m, crossed anchors)."""
    ang_a = np.deg2rad(np.arange(m) * 360 / m)
    ang_b = ang_a + np.deg2rad(25) * (-1.0) ** np.arange(m)
    A0 = np.column_stack([2.0 * np.cos(ang_a), 2.0 * np.sin(ang_a), np.full(m, 4.0)])
    b = np.column_stack([0.2 * np.cos(ang_b), 0.2 * np.sin(ang_b), np.full(m, 0.1)])
    A = A0 + rng.normal(0, 0.2, (n, m, 3))
    t = np.column_stack([rng.uniform(-0.7, 0.7, n), rng.uniform(-0.7, 0.7, n), rng.uniform(1, 3, n)])
    return W_of(A, t, b)


@pytest.mark.parametrize("m", [6, 7, 9])
def test_tensions_other_null_space_dims_match_osqp_and_kkt(m):
    """k = m - 6 = 0, 1 (closed forms) and 3 (Goldfarb–Idnani dual method)."""
    rng = np.random.default_rng(m)
    n = 120
    W = suspended_scene(m, n, rng)
    lo = np.full(m, 10.0)
    hi = np.full(m, 2000.0)
    w = np.array([5.0, -3.0, -300.0, 1.0, 0.5, 0.0])
    tau, ok = wrench.min_norm_tensions(W, w, lo, hi)
    tq, okq = wrench.min_norm_tensions_qp(W, w, lo, hi)
    slack = np.array([lp_slack(W[p], lo, hi, w) for p in range(n)])
    dec = np.abs(slack) > 1e-6 * hi.max()
    assert np.array_equal(ok[dec], slack[dec] > 0) and np.array_equal(okq[dec], slack[dec] > 0)
    both = ok & okq
    assert both.sum() > 10
    assert_allclose(tau[both], tq[both], rtol=1e-6, atol=1e-6 * hi.max())
    for p in np.flatnonzero(ok):
        _check_kkt(W[p], w, lo, hi, tau[p], tol=1e-6 if m == 9 else 1e-7)


def test_tensions_rank_deficient():
    """rank W = 5 (v1 = v3, v2 = v4): generically no exact solution of eq. 3 -> NaN; with the
    platform in the plane x = v1 the weight is in the range of W -> solved in the 3-dim null
    space by the dual method (no QP fallback), agreeing with the LP and OSQP."""
    W, A, t = outer_sample(200, seed=21, shared="rank5")
    tau, ok = wrench.min_norm_tensions(W, W_G, TAU_MIN, TAU_MAX)
    assert not ok.any() and np.all(np.isnan(tau))
    t2 = t.copy()
    t2[:, 0] = A[:, 0, 0]  # x = v1: vertical weight coplanar with the line through the two exit points
    W2 = W_of(A, t2)
    status = np.empty(len(W2), np.int8)
    K.tensions_serial(np.ascontiguousarray(W2), -W_G[None], TAU_MIN, TAU_MAX, wrench.RANK_TOL,
                      np.empty((len(W2), 8)), status)
    assert not np.any(status == K.FALLBACK)
    idx = np.arange(0, 200, 10)
    tau2, ok2 = wrench.min_norm_tensions(W2[idx], W_G, TAU_MIN, TAU_MAX)
    slack = np.array([lp_slack(W2[p], TAU_MIN, TAU_MAX, W_G) for p in idx])
    dec = np.abs(slack) > 1e-6 * SCALE
    assert np.array_equal(ok2[dec], slack[dec] > 0)
    assert np.all(np.abs(np.einsum("nij,nj->ni", W2[idx][ok2], tau2[ok2]) + W_G) < 1e-5)
    tq, okq = wrench.min_norm_tensions_qp(W2[idx], W_G, TAU_MIN, TAU_MAX)
    both = ok2 & okq
    assert both.sum() > 3
    assert_allclose(tau2[both], tq[both], rtol=1e-6, atol=1e-6 * SCALE)


def test_tensions_shapes_threads_and_per_pose_wrench():
    W = outer_sample(3000, seed=22)[0]  # above the serial-kernel threshold
    t1, o1 = wrench.min_norm_tensions(W, W_G, TAU_MIN, TAU_MAX, threads=1)
    t2, o2 = wrench.min_norm_tensions(W, W_G, TAU_MIN, TAU_MAX, threads=2)
    assert np.array_equal(o1, o2) and np.array_equal(t1, t2, equal_nan=True)
    t3, o3 = wrench.min_norm_tensions(W.reshape(60, 50, 6, 8), np.broadcast_to(W_G, (60, 50, 6)), TAU_MIN, TAU_MAX)
    assert t3.shape == (60, 50, 8) and np.array_equal(t3.reshape(3000, 8), t1, equal_nan=True)
    ws = VERTICES[np.arange(3000) % 4]
    t4, o4 = wrench.min_norm_tensions(W, ws, TAU_MIN, TAU_MAX)
    for v in range(4):
        tv, ov = wrench.min_norm_tensions(W[v::4], VERTICES[v], TAU_MIN, TAU_MAX)
        assert np.array_equal(t4[v::4], tv, equal_nan=True) and np.array_equal(o4[v::4], ov)
    t5, o5 = wrench.min_norm_tensions(W[0], W_G, TAU_MIN, TAU_MAX)
    assert t5.shape == (8,) and o5.shape == ()


@pytest.mark.parametrize("f", [wrench.min_norm_tensions, wrench.min_norm_tensions_qp])
@pytest.mark.parametrize("change, field", [
    (dict(W=np.zeros((6, 4))), "W"),
    (dict(W=np.full((6, 8), np.inf)), "W"),
    (dict(w_e=np.zeros(5)), "w_e"),
    (dict(w_e=1.0), "w_e"),
    (dict(w_e=np.zeros((3, 6))), "w_e"),
    (dict(w_e=np.full(6, np.nan)), "w_e"),
    (dict(tau_min=np.zeros(9)), "tau_min"),
    (dict(tau_max=-np.ones(8)), "tau_max[0]"),
])
def test_tensions_bad_input(f, change, field):
    args = dict(W=outer_sample(2, seed=0)[0], w_e=W_G, tau_min=TAU_MIN, tau_max=TAU_MAX)
    args.update(change)
    with pytest.raises(ProblemError) as err:
        f(**args)
    assert err.value.field == field
