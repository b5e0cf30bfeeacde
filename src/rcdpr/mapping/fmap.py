"""The feasibility map container (paper §3.6, Definition 1).

This module only holds data; :mod:`rcdpr.mapping.engine` computes it and :mod:`rcdpr.mapping.store`
persists it. Index conventions (a public contract shared with plans, bags and messages):

* configuration index ``j`` follows :class:`rcdpr.model.ConfigurationSet` order (product of
  the design-parameter value sets in declared order, last parameter varying fastest);
* path point index ``i`` follows the discretized path, ``0 .. n_points - 1`` (the paper
  counts from 1: its ``P_1`` is our point 0).

Arrays are stored configuration-major, shape ``(n_configs, n_points)``; the paper writes
``F_{i,j}`` with the point first.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from rcdpr.errors import ProblemError

#: Bit of :attr:`FeasibilityMap.failed` for each constraint (paper §3.5). A set bit means the
#: constraint phi_l(i, j) = 1 (violated).
CONSTRAINT_BITS = {
    "wrench_feasibility": 1,  # §3.5.1, eq. 6: capacity margin <= 0
    "cable_interference": 2,  # §3.5.2, eq. 7: cable-cable distance < cable diameter
    "environment_collision": 4,  # §3.5.3: cable-environment distance < cable radius
    "pose_error": 8,  # §3.5.4, eqs. 8-9: pose error outside the thresholds
}


def failed_names(bits: int) -> list[str]:
    """Names of the violated constraints encoded in a failure bitmask."""
    return [name for name, bit in CONSTRAINT_BITS.items() if int(bits) & bit]


@dataclass
class FeasibilityMap:
    """Feasibility map F and the per-(configuration, point) metrics the cost functions need.

    Attributes
    ----------
    feasible : ndarray of bool, shape (n_configs, n_points)
        ``F[j, i]`` of Definition 1 (eq. 10): every constraint satisfied.
    capacity_margin : ndarray of float, shape (n_configs, n_points)
        Capacity margin ``S_{i,j}`` of eq. 19 with the normalization of eqs. 20-21 [N].
        ``-inf`` where the wrench matrix is rank deficient.
    tension_norm : ndarray of float, shape (n_configs, n_points)
        2-norm of the minimum-norm tension vector at the nominal wrench [N]; NaN where no
        tension distribution exists.
    position_error : ndarray of float, shape (n_configs, n_points)
        Largest ``||delta t||_2`` over the process-force vertices (eq. 4) [m]; NaN where
        undefined (no tension distribution).
    failed : ndarray of uint8, shape (n_configs, n_points)
        Bitmask of violated constraints, see :data:`CONSTRAINT_BITS`.
    key : str, optional
        Content hash of everything the map depends on (see :mod:`rcdpr.mapping.store`).
    meta : dict
        Free-form provenance: case name, timings, parameter names, ...
    """

    feasible: np.ndarray
    capacity_margin: np.ndarray
    tension_norm: np.ndarray
    position_error: np.ndarray
    failed: np.ndarray
    key: Optional[str] = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        shape = np.shape(self.feasible)
        if len(shape) != 2:
            raise ProblemError("fmap.feasible", f"expected shape (n_configs, n_points), got {shape}")
        for name in ("capacity_margin", "tension_norm", "position_error", "failed"):
            got = np.shape(getattr(self, name))
            if got != shape:
                raise ProblemError(f"fmap.{name}", f"expected shape {shape} like fmap.feasible, "
                                                   f"got {got}")

    @property
    def n_configs(self) -> int:
        return int(self.feasible.shape[0])

    @property
    def n_points(self) -> int:
        return int(self.feasible.shape[1])

    @classmethod
    def from_feasible(cls, feasible, capacity_margin=None, tension_norm=None,
                      position_error=None) -> "FeasibilityMap":
        """Build a map from a boolean array alone (tests, worked examples of §3.6-3.7).

        Missing metrics default to 1.0 where feasible and NaN / -inf elsewhere.
        """
        f = np.asarray(feasible, dtype=bool)
        ones = np.where(f, 1.0, np.nan)
        return cls(
            feasible=f,
            capacity_margin=(np.where(f, 1.0, -np.inf) if capacity_margin is None
                             else np.asarray(capacity_margin, float)),
            tension_norm=ones.copy() if tension_norm is None else np.asarray(tension_norm, float),
            position_error=(ones.copy() if position_error is None
                            else np.asarray(position_error, float)),
            failed=np.where(f, 0, CONSTRAINT_BITS["wrench_feasibility"]).astype(np.uint8),
        )
