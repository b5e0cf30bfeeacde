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
import mmap
import os
from typing import ClassVar, Optional

import numpy as np

from rcdpr.constraints.evaluate import CONSTRAINT_BITS
from rcdpr.errors import ProblemError

__all__ = ["FeasibilityMap", "take_rows"]


def take_rows(a, rows) -> np.ndarray:
    """``a[rows]`` for a 2-D array; read with ``os.preadv`` when ``a`` is a C-ordered memmap.

    The rows of an out-of-core map (``rcdpr.mapping.store``) are read from its file into a new
    array, without mapping them: reading scattered rows through the mapping makes the kernel
    map ~64 KB of cached file around each touched page ("fault-around"), e.g. 815 MiB of RSS
    for 20,000 rows (69 MiB) of a 1.3 GB metric file. Runs of consecutive rows are one read.

    Parameters
    ----------
    a : array_like, shape (n, k)
    rows : array_like of int, shape (r,)

    Returns
    -------
    ndarray, shape (r, k), ``a``'s dtype
    """
    idx = np.asarray(rows, dtype=np.intp).reshape(-1)
    if not (isinstance(a, np.memmap) and a.ndim == 2 and a.flags.c_contiguous
            and getattr(a, "_mmap", None) is not None and a.filename):
        return np.asarray(a)[idx]
    n = a.shape[0]
    if idx.size and (idx.min() < -n or idx.max() >= n):
        raise IndexError(f"row index out of range for {n} rows")
    idx = np.where(idx < 0, idx + n, idx)
    # file position of a[0, 0]: the mapping starts at offset rounded down to the granularity
    start = a.offset - a.offset % mmap.ALLOCATIONGRANULARITY
    base = np.frombuffer(a._mmap, np.uint8).ctypes.data
    pos0 = start + (a.ctypes.data - base)
    rb = a.strides[0]
    out = np.empty((idx.size, a.shape[1]), dtype=a.dtype)
    if idx.size == 0:
        return out
    cut = np.flatnonzero(np.diff(idx) != 1) + 1
    firsts = np.r_[0, cut]
    lasts = np.r_[cut, idx.size]
    flat = memoryview(out.reshape(-1).view(np.uint8))
    fd = os.open(a.filename, os.O_RDONLY)
    try:
        for i0, i1 in zip(firsts.tolist(), lasts.tolist()):
            buf, pos = flat[i0 * rb: i1 * rb], pos0 + int(idx[i0]) * rb
            while len(buf):
                got = os.preadv(fd, [buf], pos)
                if got <= 0:
                    raise OSError(f"{a.filename}: short read at {pos}")
                buf, pos = buf[got:], pos + got
    finally:
        os.close(fd)
    return out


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
