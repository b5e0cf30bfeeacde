"""Tests of rcdpr.constraints.stiffness (paper §2.3, eq. 4, §3.5.4, eqs. 8-9).

The closed-form K is checked against central finite differences of the straight cable-spring
model it is defined from; pose errors against explicit solves and against the nonlinear
equilibrium of the spring model; the numba kernel against the numpy reference.
"""

import itertools

import numpy as np
import pytest
from hypothesis import given, strategies as st
from scipy.optimize import linprog
from scipy.spatial.transform import Rotation

from rcdpr.errors import ProblemError
from rcdpr.constraints.stiffness import (RCOND_MIN, ea_axial_stiffness, pose_error_ok, pose_errors,
                             stiffness_matrix, stiffness_pose_errors)

# --- paper's outer case (eqs. 25-40) --------------------------------------------------------
WP = LP = 0.20
HP = 0.25
C0 = 0.035
LS = 7.0
K_CABLE = 252e3  # N/m
EA = 100e9 * np.pi * 0.002 ** 2  # E A of a 4 mm cable [N]
WEIGHT = np.array([0.0, 0.0, -310.0, 0.0, 0.0, 0.0])
PROCESS_VERTICES = np.array([[fx, fy, 0, 0, 0, 0] for fx in (-30.0, 30.0) for fy in (-30.0, 30.0)])
ANCHORS = np.array([
    [-WP / 2 - C0, -LP / 2, -HP / 2], [-WP / 2, -LP / 2 - C0, HP / 2],
    [-WP / 2 - C0, LP / 2, -HP / 2], [-WP / 2, LP / 2 + C0, HP / 2],
    [WP / 2 + C0, LP / 2, -HP / 2], [WP / 2, LP / 2 + C0, HP / 2],
    [WP / 2 + C0, -LP / 2, -HP / 2], [WP / 2, -LP / 2 - C0, HP / 2]])
V13 = [-2.10, -1.85, -1.60, -1.35, -1.10, 1.10, 1.35, 1.60, 1.85, 2.10]
V24 = [0.10, 0.35, 0.60, 0.85, 1.10, 1.90, 2.15, 2.40, 2.65, 2.90, 3.15, 3.40]


def exit_points(v1, v2, v3, v4):
    """Eqs. 33-36."""
    h = LS / 2
    return np.array([[v1, -h, v4], [v1, -h, v2], [v1, h, v4], [v1, h, v2],
                     [v3, h, v4], [v3, h, v2], [v3, -h, v4], [v3, -h, v2]])


def geometry(A, t, R, b=ANCHORS):
    """Cable geometry computed here (independent of rcdpr.constraints.statics)."""
    r = np.einsum("...ij,mj->...mi", R, b)
    vec = A - t[..., None, :] - r
    length = np.linalg.norm(vec, axis=-1)
    return r, vec / length[..., None], length


def wrench_matrix(r, u):
    return np.concatenate([u, np.cross(r, u)], axis=-1).swapaxes(-1, -2)


def lp_tensions(W, w_e, tau_min=10.0, tau_max=6000.0):
    """A feasible tension vector (min sum) with W tau + w_e = 0, by LP."""
    m = W.shape[1]
    res = linprog(np.ones(m), A_eq=W, b_eq=-w_e, bounds=[(tau_min, tau_max)] * m, method="highs")
    assert res.status == 0, res.message
    return res.x


def cable_wrench(p, A, t0, R0, b, l0, spring):
    """Wrench of the straight springs on the platform at pose p = [dt; phi]."""
    R = Rotation.from_rotvec(p[3:]).as_matrix() @ R0
    r, u, length = geometry(A, t0 + p[:3], R, b)
    T = spring(length, l0)
    return np.concatenate([(T[:, None] * u).sum(0), (T[:, None] * np.cross(r, u)).sum(0)])


def fd_stiffness(A, t0, R0, b, l0, spring, h=1e-6):
    K = np.empty((6, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        K[:, j] = -(cable_wrench(e, A, t0, R0, b, l0, spring)
                    - cable_wrench(-e, A, t0, R0, b, l0, spring)) / (2 * h)
    return K


def assert_columns_close(K, K_ref, rtol=1e-5):
    err = np.abs(K - K_ref).max(axis=0) / np.abs(K_ref).max(axis=0)
    assert np.all(err < rtol), err


PAPER_POSES = [
    # (v1, v2, v3, v4), position, rotation vector
    ((-2.10, 3.40, 2.10, 0.10), [0.0, 0.0, 1.5], [0.0, 0.0, 0.0]),
    ((-1.60, 2.90, 1.85, 0.35), [0.4, -1.2, 1.0], [0.05, -0.1, 0.2]),
    ((-2.10, 3.40, 2.10, 0.10), [-0.3, 1.5, 1.2], [-0.1, 0.05, 0.1]),
]


@pytest.mark.parametrize("v, t, phi", PAPER_POSES)
def test_stiffness_matches_finite_differences_constant_k(v, t, phi):
    A = exit_points(*v)
    t = np.array(t)
    R = Rotation.from_rotvec(phi).as_matrix()
    r, u, length = geometry(A, t, R)
    tau = lp_tensions(wrench_matrix(r, u), WEIGHT + PROCESS_VERTICES[1])
    k = np.full(8, K_CABLE)
    l0 = length - tau / k
    K_fd = fd_stiffness(A, t, R, ANCHORS, l0, lambda L, l0: k * (L - l0))
    assert_columns_close(stiffness_matrix((r, u, length), tau, k), K_fd)


@pytest.mark.parametrize("v, t, phi", PAPER_POSES)
def test_stiffness_matches_finite_differences_ea_model(v, t, phi):
    A = exit_points(*v)
    t = np.array(t)
    R = Rotation.from_rotvec(phi).as_matrix()
    r, u, length = geometry(A, t, R)
    tau = lp_tensions(wrench_matrix(r, u), WEIGHT)
    l0 = length / (1.0 + tau / EA)  # T = EA (l - l0) / l0 = tau at the nominal pose
    K_fd = fd_stiffness(A, t, R, ANCHORS, l0, lambda L, l0: EA * (L - l0) / l0)
    k = ea_axial_stiffness(length, tau, EA)
    np.testing.assert_allclose(k, EA / l0, rtol=1e-12)
    assert_columns_close(stiffness_matrix((r, u, length), tau, k), K_fd)


@given(seed=st.integers(0, 2 ** 32 - 1), m=st.integers(1, 10), zero=st.booleans())
def test_stiffness_fd_random_geometry(seed, m, zero):
    rng = np.random.default_rng(seed)
    b = rng.normal(size=(m, 3)) * 0.3
    A = rng.normal(size=(m, 3)) * 3.0
    t = rng.normal(size=3) * 0.5
    R = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    r, u, length = geometry(A, t, R, b)
    tau = rng.uniform(0, 5000, m)
    if zero:
        tau[rng.integers(m)] = 0.0
    k = rng.uniform(1e4, 5e5, m)
    l0 = length - tau / k
    K_fd = fd_stiffness(A, t, R, b, l0, lambda L, l0: k * (L - l0), h=1e-5 * np.max(length))
    K = stiffness_matrix((r, u, length), tau, k)
    err = np.abs(K - K_fd).max() / np.abs(K_fd).max()
    assert err < 1e-5


def test_zero_tension_is_axial_term_only():
    rng = np.random.default_rng(3)
    A = exit_points(-1.85, 2.65, 1.6, 0.85)
    r, u, length = geometry(A, np.array([0.2, 0.3, 1.2]), Rotation.from_rotvec([0.1, 0.2, 0.3]).as_matrix())
    k = rng.uniform(1e5, 3e5, 8)
    W = wrench_matrix(r, u)
    K = stiffness_matrix((r, u, length), np.zeros(8), k)
    np.testing.assert_allclose(K, W @ np.diag(k) @ W.T, rtol=1e-12, atol=1e-9)


def test_stiffness_batch_and_class_geometry():
    rng = np.random.default_rng(4)
    A = exit_points(-2.1, 3.4, 2.1, 0.1)
    t = rng.uniform([-1, -2, 0.5], [1, 2, 2.5], size=(2, 3, 3))
    R = Rotation.from_rotvec(rng.normal(size=(6, 3)) * 0.2).as_matrix().reshape(2, 3, 3, 3)
    r, u, length = geometry(A, t, R)
    tau = rng.uniform(0, 1000, (2, 3, 8))

    class Geo:
        pass

    g = Geo()
    g.r, g.unit, g.length = r, u, length
    K = stiffness_matrix(g, tau, K_CABLE)
    assert K.shape == (2, 3, 6, 6)
    for i, j in itertools.product(range(2), range(3)):
        np.testing.assert_allclose(K[i, j], stiffness_matrix((r[i, j], u[i, j], length[i, j]), tau[i, j],
                                                             np.full(8, K_CABLE)), rtol=1e-13)


def test_pose_error_matches_nonlinear_equilibrium():
    """eq. 4 to first order: displacement of the spring model under a small extra wrench."""
    A = exit_points(-1.6, 2.9, 1.85, 0.35)
    t0, R0 = np.array([0.4, -1.2, 1.0]), Rotation.from_rotvec([0.05, -0.1, 0.2]).as_matrix()
    r, u, length = geometry(A, t0, R0)
    tau = lp_tensions(wrench_matrix(r, u), WEIGHT)
    k = np.full(8, K_CABLE)
    l0 = length - tau / k
    K = stiffness_matrix((r, u, length), tau, k)
    for dw in PROCESS_VERTICES:
        def residual(p):
            return cable_wrench(p, A, t0, R0, ANCHORS, l0, lambda L, l0: k * (L - l0)) + WEIGHT + dw
        p = np.zeros(6)  # Newton with a finite-difference Jacobian of the residual
        for _ in range(8):
            J = np.column_stack([(residual(p + e) - residual(p - e)) / 2e-7 for e in np.eye(6) * 1e-7])
            p = p - np.linalg.solve(J, residual(p))
        assert np.abs(residual(p)).max() < 1e-6
        np.testing.assert_allclose(np.linalg.solve(K, dw), p, rtol=2e-3, atol=1e-12 + 2e-3 * np.abs(p).max())


def test_pose_errors_vs_explicit_solves():
    rng = np.random.default_rng(5)
    A = exit_points(-2.1, 3.4, 2.1, 0.1)
    t = rng.uniform([-1, -2, 0.5], [1, 2, 2.5], size=(20, 3))
    R = Rotation.from_rotvec(rng.normal(size=(20, 3)) * 0.2).as_matrix()
    r, u, length = geometry(A, t, R)
    tau = rng.uniform(50, 2000, (20, 8))
    K = stiffness_matrix((r, u, length), tau, K_CABLE)
    verts = np.vstack([PROCESS_VERTICES, rng.normal(size=(3, 6)) * 10])
    e = pose_errors(K, verts)
    for n in range(20):
        dp = np.array([np.linalg.solve(K[n], w) for w in verts])
        assert np.isclose(e.position_error[n], max(np.linalg.norm(d[:3]) for d in dp), rtol=1e-9)
        assert np.isclose(e.orientation_error[n], max(np.linalg.norm(d[3:]) for d in dp), rtol=1e-9)
        np.testing.assert_allclose(e.max_abs_dt[n], np.abs(dp[:, :3]).max(0), rtol=1e-9, atol=1e-18)
        np.testing.assert_allclose(e.max_abs_dphi[n], np.abs(dp[:, 3:]).max(0), rtol=1e-9, atol=1e-18)


def _random_batch(n, seed):
    rng = np.random.default_rng(seed)
    v = np.stack([rng.choice(V13, n), rng.choice(V24, n), rng.choice(V13, n), rng.choice(V24, n)], -1)
    A = np.stack([exit_points(*vi) for vi in v])
    t = rng.uniform([-1, -2, 0.5], [1, 2, 2.5], size=(n, 3))
    R = Rotation.from_rotvec(rng.normal(size=(n, 3)) * 0.3).as_matrix()
    r, u, length = geometry(A, t, R)
    tau = rng.uniform(0, 3000, (n, 8))
    k = np.where(rng.random((n, 1)) < 0.5, K_CABLE, EA / length)
    return (r, u, length), tau, k


@pytest.mark.parametrize("parallel", [True, False])
def test_numba_kernel_matches_numpy(parallel):
    geo, tau, k = _random_batch(600, 6)
    tau[3] = np.nan  # no tension distribution -> NaN
    tau[5, :] = 0.0
    ref = stiffness_pose_errors(geo, tau, k, PROCESS_VERTICES, backend="numpy")
    got = stiffness_pose_errors(geo, tau, k, PROCESS_VERTICES, parallel=parallel)
    for a, b in zip(got, ref):
        np.testing.assert_allclose(a, b, rtol=1e-8, atol=0)
    assert np.isnan(got.position_error[3]) and np.all(np.isnan(got.max_abs_dphi[3]))
    assert np.isfinite(got.position_error[5])


def test_single_pose_shapes():
    geo, tau, k = _random_batch(1, 7)
    geo1 = tuple(a[0] for a in geo)
    for backend in ("numpy", "numba"):
        e = stiffness_pose_errors(geo1, tau[0], k[0], PROCESS_VERTICES, backend=backend)
        assert e.position_error.shape == () and e.max_abs_dt.shape == (3,)
    assert stiffness_matrix(geo1, tau[0], k[0]).shape == (6, 6)


def test_paper_vertex_symmetry():
    """Opposite vertices give opposite delta p, so the 4 vertices reduce to 2 errors."""
    geo, tau, k = _random_batch(50, 8)
    K = stiffness_matrix(geo, tau, k)
    e4 = pose_errors(K, PROCESS_VERTICES)
    e2 = pose_errors(K, PROCESS_VERTICES[[2, 3]])
    for a, b in zip(e4, e2):
        np.testing.assert_allclose(a, b, rtol=1e-12)


def test_singular_and_ill_conditioned_give_inf():
    K = np.stack([np.zeros((6, 6)), np.diag([1, 1, 1, 1, 1, 0.0]), np.diag([1e5] * 5 + [1e-9]), np.eye(6) * 1e5])
    e = pose_errors(K, PROCESS_VERTICES)
    assert np.all(np.isinf(e.position_error[:3])) and np.all(np.isinf(e.max_abs_dphi[:3]))
    assert np.isfinite(e.position_error[3])
    assert not np.any(np.isnan(e.position_error))
    # rank-deficient cable geometry (3 cables, zero tension: rank 3) through both backends
    rng = np.random.default_rng(9)
    A = rng.normal(size=(3, 3)) * 3
    r, u, length = geometry(A, np.zeros(3), np.eye(3), rng.normal(size=(3, 3)) * 0.2)
    for backend in ("numpy", "numba"):
        e = stiffness_pose_errors((r, u, length), np.zeros(3), np.full(3, K_CABLE), PROCESS_VERTICES,
                                  backend=backend)
        assert np.isinf(e.position_error) and np.isinf(e.orientation_error)
    # threshold is a parameter
    Kc = np.diag([1.0] * 5 + [1e-6])
    assert np.isfinite(pose_errors(Kc, PROCESS_VERTICES).position_error)
    assert np.isinf(pose_errors(Kc, PROCESS_VERTICES, rcond_min=1e-5).position_error)
    assert RCOND_MIN < 1e-6


def test_numba_ill_conditioned_matches_numpy():
    geo, tau, k = _random_batch(5, 10)
    Kc = stiffness_matrix(geo, tau, k)
    rc = 1.0 / (np.abs(Kc).sum(-2).max(-1) * np.abs(np.linalg.inv(Kc)).sum(-2).max(-1))
    thr = np.sort(rc)[2] * 1.0000001  # make the 3 worst-conditioned ones "singular"
    a = stiffness_pose_errors(geo, tau, k, PROCESS_VERTICES, rcond_min=thr)
    b = stiffness_pose_errors(geo, tau, k, PROCESS_VERTICES, rcond_min=thr, backend="numpy")
    assert np.isinf(a.position_error).sum() == 3
    np.testing.assert_array_equal(np.isinf(a.position_error), np.isinf(b.position_error))


def test_pose_error_ok():
    dt = np.array([[1e-3, 1e-3, 1e-3], [2e-3, 0, 0], [np.inf] * 3, [np.nan] * 3])
    dphi = np.array([[1e-3, 1e-3, 1e-3], [0, 0, 0], [0, 0, 0], [0, 0, 0]])
    ok = pose_error_ok(dt, dphi, [1.5e-3, 1e-3, 1e-3], [1e-3, 1e-3, 1e-3])
    np.testing.assert_array_equal(ok, [True, False, False, False])
    assert not pose_error_ok(dt[0], dphi[0], [1e-2] * 3, [1e-3, 1e-3, 0.9e-3])
    assert pose_error_ok(dt[0], dphi[0], [1e-2] * 3, [1e-3] * 3).shape == ()


# --- bad input ---------------------------------------------------------------------------
def _good():
    geo, tau, k = _random_batch(2, 11)
    return geo, tau, k


@pytest.mark.parametrize("case, field", [
    ("geometry_type", "geometry"), ("r_shape", "geometry.r"), ("unit_shape", "geometry.unit"),
    ("length_shape", "geometry.length"), ("r_nan", "geometry.r"), ("length_zero", "geometry.length"),
    ("tau_negative", "tensions"), ("tau_inf", "tensions"), ("tau_shape", "tensions"),
    ("k_zero", "k"), ("k_nan", "k"), ("k_shape", "k")])
def test_stiffness_bad_input(case, field):
    (r, u, length), tau, k = _good()
    if case == "geometry_type":
        geo = [r, u]
    elif case == "r_shape":
        geo = (r[..., :2], u, length)
    elif case == "unit_shape":
        geo = (r, u[:1], length)
    elif case == "length_shape":
        geo = (r, u, length[:, :3])
    elif case == "r_nan":
        r = r.copy()
        r[0, 0, 0] = np.nan
        geo = (r, u, length)
    elif case == "length_zero":
        length = length.copy()
        length[1, 2] = 0.0
        geo = (r, u, length)
    else:
        geo = (r, u, length)
    tau, k = tau.copy(), k.copy()
    if case == "tau_negative":
        tau[0, 0] = -1.0
    elif case == "tau_inf":
        tau[0, 0] = np.inf
    elif case == "tau_shape":
        tau = tau[:, :3]
    elif case == "k_zero":
        k = np.zeros(8)
    elif case == "k_nan":
        k = np.full(8, np.nan)
    elif case == "k_shape":
        k = np.ones(5)
    for fn in (lambda: stiffness_matrix(geo, tau, k),
               lambda: stiffness_pose_errors(geo, tau, k, PROCESS_VERTICES)):
        with pytest.raises(ProblemError) as exc:
            fn()
        assert exc.value.field == field


@pytest.mark.parametrize("K, verts, field", [
    (np.eye(5), PROCESS_VERTICES, "K"), (np.full((6, 6), np.inf), PROCESS_VERTICES, "K"),
    (np.eye(6), np.ones((4, 5)), "process_vertices"), (np.eye(6), np.ones((0, 6)), "process_vertices"),
    (np.eye(6), np.full((1, 6), np.nan), "process_vertices")])
def test_pose_errors_bad_input(K, verts, field):
    with pytest.raises(ProblemError) as exc:
        pose_errors(K, verts)
    assert exc.value.field == field


def test_other_bad_input():
    geo, tau, k = _good()
    with pytest.raises(ProblemError, match="backend"):
        stiffness_pose_errors(geo, tau, k, PROCESS_VERTICES, backend="cuda")
    with pytest.raises(ProblemError) as exc:
        stiffness_pose_errors(geo, tau, k, np.ones((2, 3)))
    assert exc.value.field == "process_vertices"
    for args, field in [((np.ones((2, 2)), np.ones((2, 3)), [1] * 3, [1] * 3), "max_abs_dt"),
                        ((np.ones((2, 3)), np.ones((3, 3)), [1] * 3, [1] * 3), "max_abs_dphi"),
                        ((np.ones(3), np.ones(3), [1] * 2, [1] * 3), "dt_max"),
                        ((np.ones(3), np.ones(3), [1] * 3, [1, -1, 1]), "dphi_max"),
                        ((np.ones(3), np.ones(3), [1, np.nan, 1], [1] * 3), "dt_max")]:
        with pytest.raises(ProblemError) as exc:
            pose_error_ok(*args)
        assert exc.value.field == field
    with pytest.raises(ProblemError) as exc:
        ea_axial_stiffness([1.0, 0.0], [1.0, 1.0], EA)
    assert exc.value.field == "lengths"
    with pytest.raises(ProblemError) as exc:
        ea_axial_stiffness([1.0, 2.0], [1.0, 1.0], -1.0)
    assert exc.value.field == "ea"
