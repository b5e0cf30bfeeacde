"""Task data (Step IV, paper §3.4, §3.5.4, §4.1.3): mass, wrench bounds, orientation, error limits."""

from __future__ import annotations

import numpy as np
from pydantic import model_validator

from rcdpr.errors import ProblemError
from rcdpr.model.fields import (
    DEFAULT_GRAVITY,
    MAX_FORCE,
    MAX_GRAVITY,
    MAX_MASS,
    PositiveFloat,
    ScalarOrList,
    Vec3,
    Vec6,
    _per_axis,
    _readonly,
    _set,
    _Strict,
    check_bound,
)
from rcdpr.model.pose import Orientation


class Task(_Strict):
    """Task data: mass, wrench bounds (eqs. 1-2), orientation, pose-error thresholds (eqs. 8-9).

    After validation ``gravity`` (3,), ``process_wrench_min`` / ``process_wrench_max`` (6,)
    [N, N m] and ``position_error_max`` [m] / ``orientation_error_max`` [rad] (3,) are
    read-only arrays. ``rotation`` is the (3, 3) matrix of ``orientation``.
    """

    mass: PositiveFloat
    gravity: Vec3 = list(DEFAULT_GRAVITY)
    process_wrench_min: Vec6 = [0.0] * 6
    process_wrench_max: Vec6 = [0.0] * 6
    orientation: Orientation = Orientation()
    position_error_max: ScalarOrList
    orientation_error_max: ScalarOrList

    @model_validator(mode="after")
    def _derive(self):
        lo = np.asarray(self.process_wrench_min, dtype=float)
        hi = np.asarray(self.process_wrench_max, dtype=float)
        check_bound(self.mass, "mass", MAX_MASS, "kg", "platform mass")
        check_bound(self.gravity, "gravity", MAX_GRAVITY, "m/s^2", "gravity component")
        check_bound(lo, "process_wrench_min", MAX_FORCE, "N or N m", "process wrench")
        check_bound(hi, "process_wrench_max", MAX_FORCE, "N or N m", "process wrench")
        for k in range(6):
            if lo[k] > hi[k]:
                raise ProblemError(f"process_wrench_max[{k}]",
                                   f"{hi[k]!r} is below process_wrench_min[{k}] = {lo[k]!r}")
        _set(self, "gravity", _readonly(self.gravity))
        _set(self, "process_wrench_min", _readonly(lo))
        _set(self, "process_wrench_max", _readonly(hi))
        _set(self, "position_error_max",
             _per_axis(self.position_error_max, "position_error_max", positive=True))
        _set(self, "orientation_error_max",
             _per_axis(self.orientation_error_max, "orientation_error_max", positive=True))
        return self

    @property
    def rotation(self) -> np.ndarray:
        """Constant platform orientation R, shape (3, 3)."""
        return self.orientation.rotation

    def weight_wrench(self) -> np.ndarray:
        """Weight wrench w_g = [m g; 0] [N, N m], shape (6,) (moment zero about the CoM)."""
        return np.concatenate([self.mass * np.asarray(self.gravity), np.zeros(3)])

    def process_wrench_vertices(self) -> np.ndarray:
        """Vertices of the process-wrench box of eqs. 1-2 (weight excluded), shape (n_pv, 6).

        Components with ``min == max`` collapse, so the box has ``2 ** n_free`` vertices, in
        ``itertools.product`` order over the components (min before max).
        """
        lo, hi = np.asarray(self.process_wrench_min), np.asarray(self.process_wrench_max)
        axes = [np.array([lo[k]]) if lo[k] == hi[k] else np.array([lo[k], hi[k]]) for k in range(6)]
        grids = np.meshgrid(*axes, indexing="ij")
        return np.stack([g.ravel() for g in grids], axis=-1)

    def required_wrench_vertices(self) -> np.ndarray:
        """Vertices of the required wrench set [w_e]_r: w_g + process vertices, shape (n_v, 6).

        This is the hyper-rectangle tested for inclusion in the available wrench set (eq. 6).
        """
        return self.weight_wrench() + self.process_wrench_vertices()
