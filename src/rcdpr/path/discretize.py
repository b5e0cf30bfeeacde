"""Discretization of the route into ``n_P`` platform poses by arc length (paper §3.4)."""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field as dc_field

import numpy as np

from rcdpr import admission
from rcdpr.errors import PathError
from rcdpr.deadline import Deadline
from rcdpr.path.route import (ROUTE_COUNT_CAP, _Graph, _iter_routes, _pair, _route_starts,
                              euler_trail, postman_augmentations)
from rcdpr.path.spec import PathSpec
from rcdpr.rotations import rpy_to_matrix

# =====================================================================================
# Discretization
# =====================================================================================

def _intervals_for_n(lengths: np.ndarray, n_points: int) -> np.ndarray:
    """Split ``n_points - 1`` intervals among legs of ``lengths`` [m], at least one each.

    D'Hondt apportionment: every extra interval goes to the leg whose current spacing
    ``lengths[k] / q[k]`` is largest (minimizes the largest spacing; ties -> lower leg index).
    """
    import heapq
    q = np.ones(len(lengths), dtype=int)
    heap = [(-float(l), k) for k, l in enumerate(lengths)]
    heapq.heapify(heap)
    for _ in range(n_points - 1 - len(lengths)):
        _, k = heapq.heappop(heap)
        q[k] += 1
        heapq.heappush(heap, (-float(lengths[k] / q[k]), k))
    return q


@dataclass
class Path:
    """A discretized task path ``P = {P_i, i = 0..n_P-1}`` (paper §3.4; 0-based indices).

    Attributes
    ----------
    positions : ndarray, shape (n_P, 3)
        CoM positions [m], base frame.
    rotations : ndarray, shape (n_P, 3, 3)
        Platform orientations R_i (task rotation, or the segment's override).
    segment : ndarray of int, shape (n_P,)
        Segment traversed from point i on (index into ``segments``; the last point belongs to
        the last leg). Ids >= len(spec.segments) are new straight supplementary segments.
    leg : ndarray of int, shape (n_P,)
        Index of the route leg (traversal) the point belongs to, same convention.
    is_via : ndarray of bool, shape (n_P,)
        Whether point i is a via-point visit.
    via_indices : dict[str, list[int]]
        Path indices of each via point's visits, in visit order (a revisit appears again at a
        later, never consecutive, index).
    route : list[str]
        Via points in visiting order (n_legs + 1 names; a cycle ends with its start).
    supplementary : list[tuple[str, str]]
        Supplementary traversals added by the postman (with multiplicity, sorted).
    length : float
        Route length [m] (covered segments + supplementary segments).
    route_options : int or None
        Number of optimal routes (None: more than ``ROUTE_COUNT_CAP``).
    route_index : int
        Which optimal route this is.
    closed : bool
        Whether the route ends where it starts.
    segments : list[tuple[str, str]]
        Segment id -> via-point pair (user segments, then new straight ones).
    leg_supplementary : ndarray of bool, shape (n_legs,)
        Whether leg k is a supplementary traversal (the first traversal of a user segment is
        the covering one, later traversals of it are supplementary).
    covered_length : float
        Sum of the user segment lengths [m].
    via_points : dict[str, ndarray (3,)]
        The via points [m].
    n_covered : int
        Number of user segments (ids ``0..n_covered-1`` of ``segments``).
    """

    positions: np.ndarray
    rotations: np.ndarray
    segment: np.ndarray
    leg: np.ndarray
    is_via: np.ndarray
    via_indices: dict[str, list[int]]
    route: list[str]
    supplementary: list[tuple[str, str]]
    length: float
    route_options: int | None
    route_index: int
    closed: bool
    segments: list[tuple[str, str]]
    leg_supplementary: np.ndarray
    covered_length: float
    via_points: dict[str, np.ndarray] = dc_field(default_factory=dict)
    n_covered: int = 0

    @property
    def n_points(self) -> int:
        return int(self.positions.shape[0])

    def quaternions(self) -> np.ndarray:
        """Orientations as unit quaternions (x, y, z, w; w >= 0), shape (n_P, 4)."""
        from rcdpr.rotations import matrix_to_quaternion
        return matrix_to_quaternion(self.rotations)


def _check_rotation(rotation) -> np.ndarray:
    R = np.asarray(rotation, dtype=float)
    if R.shape != (3, 3):
        raise PathError("rotation", f"expected shape (3, 3), got {R.shape}")
    if not np.all(np.isfinite(R)):
        raise PathError("rotation", "must be finite")
    if not (np.allclose(R @ R.T, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0):
        raise PathError("rotation", "must be a rotation matrix (orthonormal, det +1)")
    return R


#: Time allowed to one :func:`build_path` [s] when the caller gives no deadline of its own.
PATH_SECONDS = 120.0


def build_path(spec: PathSpec, rotation=np.eye(3), route: int | None = None,
               should_cancel=None) -> Path:
    """Optimal route over all segments of ``spec`` and its discretization (paper §3.4, Fig. 5).

    Parameters
    ----------
    spec : PathSpec
        Via points, segments and discretization.
    rotation : array_like, shape (3, 3)
        Constant platform orientation R (the task's), used where no segment override applies.
    route : int or None
        Which optimal route (0-based); None -> ``spec.route``.
    should_cancel : callable () -> bool, optional
        Polled between the stages and inside the loops (see :mod:`rcdpr.deadline`); without
        it the computation has its own deadline of :data:`PATH_SECONDS`.

    Returns
    -------
    Path
        ``n_P`` poses; every via-point visit of the route is one of them.

    Raises
    ------
    PathError
        Bad spec, ``route`` out of range, or ``n_points`` below the number of via visits.
    DeadlineExceeded, Cancelled
        From ``should_cancel`` / the own deadline.

    Cost: O(V + E) memory; time O(T (E + V log V) + T^3) for the postman (T odd-degree via
    points, bounded), O(E log E) for route 0 (:func:`rcdpr.path.route.euler_trail`) and a
    bounded enumeration (:data:`rcdpr.path.route.ROUTE_ENUM_WORK`) to count the routes.
    """
    if not isinstance(spec, PathSpec):
        spec = PathSpec.parse(spec)
    spec.check()
    R0 = _check_rotation(rotation)
    k_route = spec.route if route is None else route
    if isinstance(k_route, bool) or not isinstance(k_route, (int, np.integer)) or k_route < 0:
        raise PathError("route", f"must be an integer >= 0, got {k_route!r}")
    if should_cancel is None:
        should_cancel = Deadline("path (Chinese postman and route)", PATH_SECONDS)
    g = _Graph(spec)
    closed, length, augs = postman_augmentations(spec, g, should_cancel=should_cancel)
    aug, trail, route_options = _chosen_route(spec, g, closed, augs, k_route, should_cancel)
    pairs, legs, leg_supp = _legs(g, aug, trail)

    tr = np.asarray(trail)
    a_xyz, b_xyz = g.xyz[tr[:-1]], g.xyz[tr[1:]]
    leg_len = np.linalg.norm(b_xyz - a_xyz, axis=1)
    q = _leg_intervals(spec, leg_len)
    pos, leg_idx, is_via = _sample_legs(a_xyz, b_xyz, g.xyz[tr[-1]], q)
    seg = legs[leg_idx]

    supplementary = sorted((g.names[a], g.names[b]) for (a, b), c in aug.extra.items()
                           for _ in range(c))
    return Path(positions=pos, rotations=_rotations(spec, g, seg, R0), segment=seg,
                leg=leg_idx, is_via=is_via, via_indices=_via_indices(g, tr, is_via),
                route=[g.names[int(v)] for v in tr],
                supplementary=supplementary, length=float(leg_len.sum()),
                route_options=route_options, route_index=int(k_route),
                closed=bool(tr[0] == tr[-1]),
                segments=[(g.names[a], g.names[b]) for a, b in pairs],
                leg_supplementary=leg_supp, covered_length=float(g.seg_len.sum()),
                via_points={n: g.xyz[k].copy() for k, n in enumerate(g.names)},
                n_covered=len(g.seg_pairs))


def _chosen_route(spec, g, closed, augs, k_route, should_cancel):
    """``(augmentation, trail, route_options)`` of optimal route ``k_route``.

    Route 0 in O(E log E) (:func:`euler_trail`); the bounded enumeration counts the routes (and
    finds route k > 0). ``route_options`` is the count when the enumeration was complete and
    below :data:`ROUTE_COUNT_CAP`, else None.
    """
    chosen = None
    if k_route == 0:
        first = augs[0]
        chosen = (first, euler_trail(first.counts, _route_starts(spec, g, first)[0], g.n,
                                     should_cancel))
    count = 0
    status: dict = {}
    for aug, trail in _iter_routes(spec, g, closed, augs, should_cancel, status=status):
        if count == k_route and chosen is None:
            chosen = (aug, trail)
        count += 1
        if chosen is not None and count >= ROUTE_COUNT_CAP:
            break
    exhausted = status.get("complete", False) and count < ROUTE_COUNT_CAP
    if chosen is None:
        if status.get("complete", False):
            raise PathError("route", f"there are only {count} optimal routes (0..{count - 1}), "
                            f"got route {k_route}")
        raise PathError("route", f"route {k_route} is beyond the routes enumerated within the "
                        f"work bound ({count}: 0..{count - 1}); this path is too large to "
                        "enumerate its routes further")
    return chosen[0], chosen[1], (count if exhausted else None)


def _legs(g, aug, trail):
    """``(pairs, legs, leg_supplementary)`` of a route.

    Segment ids of the legs: user segments keep their index, new straight ones follow
    (``pairs``, via point index pairs by id); a leg is supplementary when it is a straight
    addition or a segment already traversed.
    """
    pairs = list(g.seg_pairs)
    seg_of = dict(g.seg_id)
    for p in sorted(aug.straight):
        seg_of[p] = len(pairs)
        pairs.append(p)
    legs = np.array([seg_of[_pair(a, b)] for a, b in zip(trail[:-1], trail[1:])], dtype=int)
    first_use: set[int] = set()
    leg_supp = np.zeros(len(legs), dtype=bool)
    for k, s in enumerate(legs):
        leg_supp[k] = s >= len(g.seg_pairs) or s in first_use
        first_use.add(int(s))
    return pairs, legs, leg_supp


def _leg_intervals(spec, leg_len: np.ndarray) -> np.ndarray:
    """Intervals per leg (int, >= 1) for ``spec.n_points`` or ``spec.spacing``."""
    n_legs = len(leg_len)
    if spec.n_points is not None:
        if spec.n_points < n_legs + 1:
            raise PathError("n_points", f"{spec.n_points} is smaller than the {n_legs + 1} via-point "
                            "visits of the route; every visit must be a path point")
        return _intervals_for_n(leg_len, spec.n_points)
    qf = np.maximum(1.0, np.ceil(leg_len / spec.spacing - 1e-9))  # float: never overflows
    n = float(qf.sum()) + 1
    if n > admission.MAX_PATH_POINTS:
        smallest = float(leg_len.sum()) / (admission.MAX_PATH_POINTS - 1 - n_legs)
        raise PathError("spacing", f"{spec.spacing!r} m gives {n:,.0f} path points, more "
                                   f"than the limit of {admission.MAX_PATH_POINTS:,}; use a "
                                   f"spacing of at least {smallest:.3g} m")
    return qf.astype(int)


def _sample_legs(a_xyz: np.ndarray, b_xyz: np.ndarray, end: np.ndarray, q: np.ndarray):
    """``(positions (n_P, 3), leg (n_P,), is_via (n_P,))``: leg k contributes q[k] points (its
    start ... before its end), evenly spaced, then the route's final point ``end``.
    """
    n_legs = len(q)
    leg_of = np.repeat(np.arange(n_legs), q)
    offsets = np.concatenate([[0], np.cumsum(q)[:-1]])
    j = np.arange(leg_of.size) - offsets[leg_of]
    t = (j / q[leg_of])[:, None]
    pos = a_xyz[leg_of] + t * (b_xyz[leg_of] - a_xyz[leg_of])
    pos = np.vstack([pos, end[None, :]])
    return pos, np.append(leg_of, n_legs - 1), np.append(j == 0, True)


def _rotations(spec, g, seg: np.ndarray, R0: np.ndarray) -> np.ndarray:
    """Platform rotations (n_P, 3, 3): ``R0``, or a segment's override on its points."""
    rot = np.broadcast_to(R0, (len(seg), 3, 3)).copy()
    for o in spec.orientations or []:
        sid = g.seg_id[_pair(g.index[o.segment[0]], g.index[o.segment[1]])]
        rot[seg == sid] = rpy_to_matrix(o.rpy)
    return rot


def _via_indices(g, tr: np.ndarray, is_via: np.ndarray) -> dict[str, list[int]]:
    """``{via point name: [path point index of each visit]}``."""
    via_indices: dict[str, list[int]] = {}
    for name_k, i in zip(tr, np.flatnonzero(is_via)):
        via_indices.setdefault(g.names[int(name_k)], []).append(int(i))
    return via_indices
