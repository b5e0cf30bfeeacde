"""Tests of rcdpr.constraints.statics: inverse kinematics (§2.1) and the wrench matrix of eq. 3."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from rcdpr.errors import ProblemError
from rcdpr.constraints.statics import CableGeometry, cable_geometry, wrench_matrix

RNG_SEED = 1234


def _random_scene(rng, lead=(5,), m=8):
    anchors = rng.uniform(-0.2, 0.2, (m, 3))
    exits = rng.uniform(-3, 3, lead + (m, 3))
    t = rng.uniform(-1, 1, lead + (3,))
    R = Rotation.random(int(np.prod(lead)), random_state=rng.integers(1 << 31)).as_matrix().reshape(lead + (3, 3))
    return exits, t, R, anchors


def test_geometry_matches_per_cable_loop():
    rng = np.random.default_rng(RNG_SEED)
    exits, t, R, b = _random_scene(rng, (7,))
    g = cable_geometry(exits, t, R, b)
    assert isinstance(g, CableGeometry)
    for p in range(7):
        for i in range(8):
            B = t[p] + R[p] @ b[i]
            assert_allclose(g.r[p, i], R[p] @ b[i], rtol=0, atol=1e-14)
            assert_allclose(g.vec[p, i], exits[p, i] - B, rtol=0, atol=1e-13)
            assert_allclose(g.length[p, i], np.linalg.norm(exits[p, i] - B), rtol=1e-14)
            assert_allclose(g.unit[p, i], (exits[p, i] - B) / np.linalg.norm(exits[p, i] - B), rtol=0, atol=1e-14)


def test_geometry_broadcasts_configurations_against_points():
    rng = np.random.default_rng(RNG_SEED + 1)
    exits = rng.uniform(-3, 3, (4, 1, 8, 3))  # (n_configs, 1, m, 3)
    t = rng.uniform(-1, 1, (6, 3))  # (n_points, 3)
    b = rng.uniform(-0.2, 0.2, (8, 3))
    g = cable_geometry(exits, t, np.eye(3), b)
    assert g.vec.shape == (4, 6, 8, 3) and g.length.shape == (4, 6, 8) and g.unit.shape == (4, 6, 8, 3)
    assert g.r.shape == (4, 6, 8, 3)
    assert_allclose(g.vec[2, 3], exits[2, 0] - t[3] - b, atol=1e-14)
    # single pose: no leading dimension
    g1 = cable_geometry(exits[0, 0], t[0], np.eye(3), b)
    assert g1.length.shape == (8,) and g1.unit.shape == (8, 3)


def test_wrench_matrix_columns_and_shape():
    rng = np.random.default_rng(RNG_SEED + 2)
    exits, t, R, b = _random_scene(rng, (3, 2))
    g = cable_geometry(exits, t, R, b)
    W = wrench_matrix(g.unit, g.r)
    assert W.shape == (3, 2, 6, 8) and W.flags.c_contiguous
    assert_allclose(W[1, 1, :3, 4], g.unit[1, 1, 4])
    assert_allclose(W[1, 1, 3:, 4], np.cross(g.r[1, 1, 4], g.unit[1, 1, 4]))


def test_wrench_matrix_is_minus_transpose_of_length_jacobian():
    """Virtual work: for a platform twist (dt, dphi), dl_i = -[u_i; r_i x u_i] . [dt; dphi].

    Checked against central finite differences of the cable lengths of the inverse
    kinematics (independent of the wrench-matrix formula).
    """
    rng = np.random.default_rng(RNG_SEED + 3)
    exits, t, R, b = _random_scene(rng, (1,))
    exits, t, R = exits[0], t[0], R[0]
    W = wrench_matrix(*(lambda g: (g.unit, g.r))(cable_geometry(exits, t, R, b)))
    h = 1e-6
    J = np.empty((8, 6))
    for k in range(6):
        d = np.zeros(6)
        d[k] = h
        lp = cable_geometry(exits, t + d[:3], Rotation.from_rotvec(d[3:]).as_matrix() @ R, b).length
        lm = cable_geometry(exits, t - d[:3], Rotation.from_rotvec(-d[3:]).as_matrix() @ R, b).length
        J[:, k] = (lp - lm) / (2 * h)
    assert_allclose(J, -W.T, atol=1e-8)


def test_wrench_matrix_gives_net_wrench_of_cable_forces():
    """W tau = sum of forces tau_i u_i and of their moments about the platform origin."""
    rng = np.random.default_rng(RNG_SEED + 4)
    exits, t, R, b = _random_scene(rng, (1,))
    g = cable_geometry(exits[0], t[0], R[0], b)
    W = wrench_matrix(g.unit, g.r)
    tau = rng.uniform(0, 100, 8)
    B = t[0] + (R[0] @ b.T).T
    f = tau[:, None] * (exits[0] - B) / np.linalg.norm(exits[0] - B, axis=1)[:, None]
    moment = np.cross(B - t[0], f).sum(axis=0)
    assert_allclose(W @ tau, np.concatenate([f.sum(axis=0), moment]), atol=1e-10)


def test_zero_length_cable_gives_zero_unit_not_nan():
    b = np.array([[0.1, 0.0, 0.0]] * 6 + [[0.0, 0.1, 0.0], [0.0, 0.0, 0.1]])
    exits = np.arange(24, dtype=float).reshape(8, 3)
    t = np.array([0.5, -0.2, 0.3])
    exits[3] = t + b[3]  # exit point on the platform anchor
    g = cable_geometry(exits, t, np.eye(3), b)
    assert g.length[3] <= 1e-12
    assert np.all(g.unit[3] == 0.0)
    assert np.all(np.isfinite(g.unit))
    W = wrench_matrix(g.unit, g.r)
    assert np.all(np.isfinite(W)) and np.all(W[:, 3] == 0.0)


@pytest.mark.parametrize("kwargs, field", [
    (dict(anchors=np.zeros((8, 2))), "anchors"),
    (dict(exit_points=np.zeros((7, 3))), "exit_points"),
    (dict(exit_points=np.zeros((8,))), "exit_points"),
    (dict(positions=np.zeros((4,))), "positions"),
    (dict(rotations=np.eye(2)), "rotations"),
    (dict(positions=np.full(3, np.nan)), "positions"),
    (dict(exit_points=np.full((8, 3), np.inf)), "exit_points"),
    (dict(exit_points=np.zeros((2, 8, 3)), positions=np.zeros((3, 3))), "positions"),
    (dict(anchors="abc"), "anchors"),
])
def test_cable_geometry_bad_input(kwargs, field):
    args = dict(exit_points=np.ones((8, 3)), positions=np.zeros(3), rotations=np.eye(3),
                anchors=np.full((8, 3), 0.1))
    args.update(kwargs)
    with pytest.raises(ProblemError) as err:
        cable_geometry(**args)
    assert err.value.field == field


@pytest.mark.parametrize("unit, r, field", [
    (np.zeros((8, 2)), np.zeros((8, 3)), "unit"),
    (np.zeros((8, 3)), np.zeros((7, 3)), "r"),
    (np.zeros((2, 8, 3)), np.zeros((3, 8, 3)), "r"),
    (np.full((8, 3), np.nan), np.zeros((8, 3)), "unit"),
])
def test_wrench_matrix_bad_input(unit, r, field):
    with pytest.raises(ProblemError) as err:
        wrench_matrix(unit, r)
    assert err.value.field == field
