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
from typing import ClassVar, Optional

import numpy as np

from rcdpr.constraints.evaluate import CONSTRAINT_BITS
from rcdpr.errors import ProblemError

__all__ = ["FeasibilityMap"]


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
        Bitmask of violated constraints, see :data:`rcdpr.constraints.evaluate.CONSTRAINT_BITS`.
    key : str, optional
        Content hash of everything the map depends on (:func:`rcdpr.mapping.key.map_key`).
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

    #: The arrays of a map with their dtype, in this order: the one field list used by the
    #: engine, the store (HDF5 datasets, chunk files), the ``.npz`` files and the messages.
    FIELDS: ClassVar[dict] = {
        "feasible": np.dtype(np.bool_),
        "capacity_margin": np.dtype(np.float64),
        "tension_norm": np.dtype(np.float64),
        "position_error": np.dtype(np.float64),
        "failed": np.dtype(np.uint8),
    }

    def __post_init__(self):
        shape = np.shape(self.feasible)
        if len(shape) != 2:
            raise ProblemError("fmap.feasible", f"expected shape (n_configs, n_points), got {shape}")
        for name in list(self.FIELDS)[1:]:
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
