"""rcdpr.rotations: quaternions and roll/pitch/yaw to matrices, checked by independent constructions."""

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from rcdpr.errors import ProblemError
from rcdpr.rotations import matrix_to_quaternion, quaternion_to_matrix, rpy_to_matrix


def _hamilton(a, b):
    """Quaternion product a * b, both [x, y, z, w]."""
    (x1, y1, z1, w1), (x2, y2, z2, w2) = a, b
    return np.array([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
                     w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2])


def _rotate(q, v):
    """v rotated by the unit quaternion q: the vector part of q * (v, 0) * conj(q)."""
    conj = np.array([-q[0], -q[1], -q[2], q[3]])
    return _hamilton(_hamilton(q, np.append(v, 0.0)), conj)[:3]


quaternions = st.tuples(*[st.floats(-1, 1)] * 4)


@given(q=quaternions)
def test_quaternion_matrix_rotates_like_the_quaternion_product(q):
    assume(np.linalg.norm(q) > 1e-3)
    R = quaternion_to_matrix(q)
    u = np.asarray(q) / np.linalg.norm(q)
    for v in np.eye(3):
        assert_allclose(R @ v, _rotate(u, v), atol=1e-12)
    assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)


@given(q=quaternions)
def test_matrix_to_quaternion_inverts_and_has_w_nonnegative(q):
    assume(np.linalg.norm(q) > 1e-3)
    R = quaternion_to_matrix(q)
    back = matrix_to_quaternion(R)
    assert back.shape == (4,) and back[3] >= 0
    assert_allclose(quaternion_to_matrix(back), R, atol=1e-12)
    u = np.asarray(q) / np.linalg.norm(q)
    assert min(np.abs(back - u).max(), np.abs(back + u).max()) < 1e-9  # q and -q: same rotation


def test_matrix_to_quaternion_is_batched():
    rng = np.random.default_rng(0)
    Q = rng.normal(size=(2, 5, 4))
    R = np.array([[quaternion_to_matrix(q) for q in row] for row in Q])
    back = matrix_to_quaternion(R)
    assert back.shape == (2, 5, 4) and np.all(back[..., 3] >= 0)
    assert_allclose(back, matrix_to_quaternion(R.reshape(-1, 3, 3)).reshape(2, 5, 4))


def test_zero_quaternion_is_identity_and_bad_ones_name_the_field():
    assert_allclose(quaternion_to_matrix([0, 0, 0, 0]), np.eye(3))
    for bad, what in [([0, 0, 0, 1e-12], "too close to zero"), ([0, 0, np.nan, 1], "finite"),
                      ([0, 0, 1], "4 numbers"), ("abc", "4 numbers")]:
        with pytest.raises(ProblemError, match=what) as exc:
            quaternion_to_matrix(bad, "goal.orientation")
        assert exc.value.field == "goal.orientation"


@given(rpy=st.tuples(*[st.floats(-np.pi, np.pi)] * 3))
def test_rpy_is_rz_ry_rx(rpy):
    r, p, y = rpy
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    assert_allclose(rpy_to_matrix(rpy), Rz @ Ry @ Rx, atol=1e-12)


@given(rpy=st.tuples(*[st.floats(-2 * np.pi, 2 * np.pi)] * 3))
def test_rpy_agrees_with_scipy_from_euler(rpy):
    from scipy.spatial.transform import Rotation

    assert_allclose(rpy_to_matrix(rpy), Rotation.from_euler("xyz", rpy).as_matrix(), atol=1e-12)


def test_rpy_broadcasts_over_leading_axes():
    rpy = np.array([[0.1, -0.4, 2.0], [3.0, 0.2, -1.0]])
    stacked = rpy_to_matrix(rpy.reshape(2, 1, 3))
    assert stacked.shape == (2, 1, 3, 3)
    for k in range(2):
        assert_allclose(stacked[k, 0], rpy_to_matrix(rpy[k]), atol=0)
