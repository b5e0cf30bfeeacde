"""Orientations and poses of the problem description (REP-103 roll/pitch/yaw or quaternion)."""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
from pydantic import model_validator

from rcdpr.errors import ProblemError
from rcdpr.model.fields import Vec3, Vec4, _Strict
from rcdpr.rotations import quaternion_to_matrix, rpy_to_matrix


class Orientation(_Strict):
    """A constant orientation: roll/pitch/yaw or a quaternion (default identity).

    ``rpy = [roll, pitch, yaw]`` [rad] are extrinsic rotations about x, y, z of the base frame,
    i.e. ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (ROS REP-103). ``quaternion = [x, y, z, w]``
    (scalar last, as geometry_msgs/Quaternion); it is normalized and must be non-zero.
    """

    rpy: Optional[Vec3] = None
    quaternion: Optional[Vec4] = None

    @model_validator(mode="after")
    def _check(self):
        if self.rpy is not None and self.quaternion is not None:
            raise ProblemError("quaternion", "give either rpy or quaternion, not both")
        if self.quaternion is not None:
            q = np.asarray(self.quaternion, dtype=float)
            if not np.linalg.norm(q) > 1e-9:
                raise ProblemError("quaternion", "must be non-zero (it is normalized)")
        return self

    @property
    def rotation(self) -> np.ndarray:
        """Rotation matrix ``R``, shape (3, 3)."""
        if self.quaternion is not None:
            return quaternion_to_matrix(self.quaternion, "quaternion")
        if self.rpy is not None:
            return rpy_to_matrix(self.rpy)
        return np.eye(3)


class Pose(Orientation):
    """Placement of an object: ``position`` [m] plus an orientation (rpy or quaternion)."""

    position: Vec3 = [0.0, 0.0, 0.0]

    def apply(self, points: Any) -> np.ndarray:
        """Map points from the object frame to the world frame, shape (..., 3) -> (..., 3)."""
        p = np.asarray(points, dtype=float)
        return p @ self.rotation.T + np.asarray(self.position, dtype=float)
