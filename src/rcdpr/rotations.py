"""Rotations of the base frame: roll/pitch/yaw and quaternions to matrices and back (REP-103).

The one place where an orientation becomes a matrix; every part of the core (problem
orientations, path orientation overrides, ROS requests) goes through these functions. The
quaternion ones use :class:`scipy.spatial.transform.Rotation` (imported on first use);
roll/pitch/yaw is written out (see :func:`rpy_to_matrix`).

Conventions: ``rpy = [roll, pitch, yaw]`` [rad] are extrinsic rotations about x, y, z of the
base frame, ``R = Rz(yaw) Ry(pitch) Rx(roll)``; quaternions are ``[x, y, z, w]`` (scalar last,
as ``geometry_msgs/Quaternion``).
"""

from __future__ import annotations

import numpy as np

from rcdpr.errors import ProblemError

__all__ = ["rpy_to_matrix", "matrix_to_rpy", "quaternion_to_matrix", "matrix_to_quaternion"]


def rpy_to_matrix(rpy) -> np.ndarray:
    """Rotation matrix of ``[roll, pitch, yaw]`` [rad], shape (..., 3) -> (..., 3, 3).

    ``R = Rz(yaw) Ry(pitch) Rx(roll)`` written out (scipy's ``Rotation.from_euler("xyz")``, the
    reference it is tested against, would cost every command that loads a problem the ~0.5 s
    import of ``scipy.spatial``).
    """
    a = np.asarray(rpy, dtype=float)
    cr, cp, cy = np.cos(a[..., 0]), np.cos(a[..., 1]), np.cos(a[..., 2])
    sr, sp, sy = np.sin(a[..., 0]), np.sin(a[..., 1]), np.sin(a[..., 2])
    rows = [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr]]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def matrix_to_rpy(R) -> np.ndarray:
    """``[roll, pitch, yaw]`` [rad] of rotation matrices, shape (..., 3, 3) -> (..., 3).

    Inverse of :func:`rpy_to_matrix` (scipy's extrinsic ``"xyz"`` Euler angles; pitch in
    [-pi/2, pi/2]). Used where an input in quaternions meets a field in roll/pitch/yaw (the
    per-segment orientations of a ROS request, ``rcdpr.app.requests``).
    """
    R = np.asarray(R, dtype=float)
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R.reshape(-1, 3, 3)).as_euler("xyz").reshape(R.shape[:-2] + (3,))


def quaternion_to_matrix(q, field: str = "orientation") -> np.ndarray:
    """Rotation matrix of a quaternion ``[x, y, z, w]``, shape (4,) -> (3, 3).

    The quaternion is normalized. The all-zero quaternion (a default-constructed ROS message)
    means identity; a non-zero one shorter than 1e-9, a non-finite one or one with other than
    four entries raises :class:`rcdpr.errors.ProblemError` naming ``field``.
    """
    try:
        a = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        raise ProblemError(field, f"expected 4 numbers, got {q!r}") from None
    if a.shape != (4,):
        raise ProblemError(field, f"expected 4 numbers, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ProblemError(field, f"must be finite, got {a.tolist()}")
    n = float(np.linalg.norm(a))
    if n == 0.0:
        return np.eye(3)
    if n < 1e-9:
        raise ProblemError(field, f"quaternion {a.tolist()} is too close to zero to normalize")
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(a).as_matrix()


def matrix_to_quaternion(R) -> np.ndarray:
    """Quaternion ``[x, y, z, w]`` (``w >= 0``) of rotation matrices, shape (..., 3, 3) -> (..., 4)."""
    R = np.asarray(R, dtype=float)
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat()
    q = np.where(q[:, 3:4] < 0, -q, q)
    return q.reshape(R.shape[:-2] + (4,))
