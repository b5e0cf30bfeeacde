"""Task path of the moving-platform CoM: via points and segments -> Chinese postman ->
Eulerian trail -> discretized poses (paper §3.4, Fig. 5; case study §4.1.3, Figs. 14-15).

The user gives a set of via points and the segments between them that the platform CoM must
follow (a route-inspection problem, paper ref. [28]). The segment graph is made Eulerian by
adding the cheapest *supplementary segments* (Chinese postman: minimum-weight perfect matching
of the odd-degree via points), an Eulerian cycle or path is extracted (Fleury's algorithm as in
the paper; networkx's Hierholzer implementation is used as a cross-check) and the route is
discretized into ``n_P`` poses ``P_i`` by arc length, keeping every via-point visit as a path
point. See ``docs/path.md`` for the decisions (supplementary segments, revisits, ties).
"""

from __future__ import annotations

import math
import os
import pathlib
from dataclasses import dataclass, field as dc_field
from typing import Any, Literal

import numpy as np
import pydantic
from pydantic import BaseModel, ConfigDict, Field

from rcdpr.errors import PathError

__all__ = ["OrientationOverride", "PathSpec", "Path", "build_path", "load_path_spec",
           "fleury", "networkx_trail", "is_euler_trail", "postman_augmentations"]

#: Two via points closer than this [m] are considered coincident.
COINCIDENT_TOL = 1e-9


class OrientationOverride(BaseModel):
    """Platform orientation on one segment (overrides the task's constant rotation).

    ``rpy`` = (roll, pitch, yaw) [rad], fixed axes x-y-z (REP-103): R = Rz(yaw) Ry(pitch) Rx(roll).
    """

    model_config = ConfigDict(extra="forbid")
    segment: tuple[str, str]
    rpy: tuple[float, float, float]

    @pydantic.field_validator("rpy")
    @classmethod
    def _finite(cls, v):
        if not all(math.isfinite(x) for x in v):
            raise ValueError(f"must be finite, got {list(v)}")
        return v


class PathSpec(BaseModel):
    """The ``path:`` section of a problem (paper §3.4).

    Fields
    ------
    via_points : {name: [x, y, z]}
        Via points N_k in the base frame [m], finite, pairwise distinct.
    segments : [[name_a, name_b], ...]
        Undirected segments to cover (each exactly once at least). A segment given twice (in
        either direction) is an error: the postman adds the repeats that are needed itself.
    start : str or None
        Via point where the route starts (default: chosen by the optimizer, ties broken by
        declaration order).
    closed : bool or None
        True: Eulerian cycle (back to the start); False: open Eulerian path; None: whichever is
        shorter (the cycle on a tie).
    n_points : int or None
        Number n_P of discretized poses (including the first and the last). Exactly one of
        ``n_points`` and ``spacing`` is given.
    spacing : float or None
        Maximum distance [m] between consecutive poses; n_P follows.
    orientations : list of {segment: [a, b], rpy: [r, p, y]} or None
        Per-segment platform orientation [rad]; repeats of that segment use it too.
    supplementary : "repeat" or "straight"
        How the postman makes the graph Eulerian: ``repeat`` (default) traverses existing
        segments again along shortest paths of the segment graph (stays on the user's
        segments, safe near obstacles); ``straight`` adds straight lines between via points
        (shorter, but they may cross the structure: only on the user's explicit request).
    route : int
        Which of the optimal routes (0-based, deterministic order; see ``Path.route_options``).
    """

    model_config = ConfigDict(extra="forbid")

    via_points: dict[str, tuple[float, float, float]]
    segments: list[tuple[str, str]]
    start: str | None = None
    closed: bool | None = None
    n_points: int | None = Field(default=None)
    spacing: float | None = Field(default=None)
    orientations: list[OrientationOverride] | None = None
    supplementary: Literal["repeat", "straight"] = "repeat"
    route: int = Field(default=0, ge=0)

    @pydantic.model_validator(mode="after")
    def _check(self):
        # Raised as PathError (a ValueError): pydantic wraps it in a ValidationError whose
        # ctx["error"] is this PathError; PathSpec.parse() unwraps it again.
        self.check()
        return self

    # -- validation -------------------------------------------------------------------
    def check(self) -> None:
        """Semantic checks; raise :class:`PathError` with the field relative to ``path``."""
        names = list(self.via_points)
        if not names:
            raise PathError("via_points", "at least two via points are needed")
        xyz = np.array([self.via_points[n] for n in names], dtype=float).reshape(-1, 3)
        for k, n in enumerate(names):
            if not np.all(np.isfinite(xyz[k])):
                raise PathError(f"via_points.{n}", f"coordinates must be finite, got {xyz[k].tolist()}")
        if len(names) > 1:
            d = np.linalg.norm(xyz[:, None, :] - xyz[None, :, :], axis=-1)
            d[np.tril_indices(len(names))] = np.inf
            i, j = np.unravel_index(np.argmin(d), d.shape)
            if d[i, j] <= COINCIDENT_TOL:
                raise PathError(f"via_points.{names[j]}",
                                f"coincides with via point {names[i]!r}; a via point visited "
                                "several times is given once and reached by several segments")
        if not self.segments:
            raise PathError("segments", "at least one segment is needed")
        seen: dict[frozenset, int] = {}
        for k, (a, b) in enumerate(self.segments):
            for end in (a, b):
                if end not in self.via_points:
                    raise PathError(f"segments[{k}]", f"unknown via point {end!r}; known: {names}")
            if a == b or np.linalg.norm(xyz[names.index(a)] - xyz[names.index(b)]) <= COINCIDENT_TOL:
                raise PathError(f"segments[{k}]", f"zero-length segment [{a}, {b}]")
            key = frozenset((a, b))
            if key in seen:
                raise PathError(f"segments[{k}]",
                                f"duplicate of segments[{seen[key]}] [{a}, {b}] (segments are "
                                "undirected; repeats needed by the route are added automatically)")
            seen[key] = k
        used = {v for s in self.segments for v in s}
        for n in names:
            if n not in used:
                raise PathError(f"via_points.{n}", "is not an end of any segment")
        # connectivity (union-find over the segment graph)
        parent = {n: n for n in names}

        def find(x):
            while parent[x] != x:
                parent[x] = parent[parent[x]]
                x = parent[x]
            return x

        for a, b in self.segments:
            parent[find(a)] = find(b)
        roots = {find(n) for n in names}
        if len(roots) > 1:
            comps: dict[str, list[str]] = {}
            for n in names:
                comps.setdefault(find(n), []).append(n)
            parts = sorted(comps.values(), key=lambda c: names.index(c[0]))
            raise PathError("segments", f"the segments are not connected: {len(parts)} separate "
                            f"groups of via points {parts}; add segments joining them")
        if self.start is not None and self.start not in self.via_points:
            raise PathError("start", f"{self.start!r} is not a via point; known: {names}")
        if (self.n_points is None) == (self.spacing is None):
            raise PathError("n_points", "give exactly one of n_points and spacing")
        if self.n_points is not None and self.n_points < 2:
            raise PathError("n_points", f"must be >= 2, got {self.n_points}")
        if self.spacing is not None and not (math.isfinite(self.spacing) and self.spacing > 0):
            raise PathError("spacing", f"must be a finite length > 0 [m], got {self.spacing}")
        for k, o in enumerate(self.orientations or []):
            if frozenset(o.segment) not in seen:
                raise PathError(f"orientations[{k}].segment",
                                f"{list(o.segment)} is not one of the segments")

    # -- parsing ----------------------------------------------------------------------
    @classmethod
    def parse(cls, data: Any, field: str = "path") -> "PathSpec":
        """Validate a mapping; any failure becomes :class:`PathError` with a dotted field."""
        try:
            return cls.model_validate(data)
        except pydantic.ValidationError as exc:
            raise path_error_from_validation(exc, field) from None


def path_error_from_validation(exc: pydantic.ValidationError, field: str = "path") -> PathError:
    """Turn the first error of a pydantic ValidationError of a PathSpec into a PathError."""
    err = exc.errors()[0]
    inner = (err.get("ctx") or {}).get("error")
    loc = ".".join(f"[{p}]" if isinstance(p, int) else str(p) for p in err["loc"]).replace(".[", "[")
    base = f"{field}.{loc}" if loc else field
    if isinstance(inner, PathError):
        sub = inner.field
        return PathError(f"{base}.{sub}" if sub else base, inner.problem)
    return PathError(base, err["msg"])


def load_path_spec(source: Any, base_dir: str | os.PathLike | None = None,
                   field: str = "path") -> PathSpec:
    """Load a PathSpec from a mapping, a PathSpec, or the name of a YAML file.

    A relative file name is resolved against ``base_dir`` (the problem YAML's directory).
    """
    if isinstance(source, PathSpec):
        return source
    if isinstance(source, (str, os.PathLike)):
        import yaml
        p = pathlib.Path(source)
        if not p.is_absolute() and base_dir is not None:
            p = pathlib.Path(base_dir) / p
        if not p.is_file():
            raise PathError(field, f"path file {str(p)!r} does not exist")
        try:
            data = yaml.safe_load(p.read_text())
        except yaml.YAMLError as exc:
            raise PathError(field, f"{p}: not valid YAML ({exc})") from None
        if isinstance(data, dict) and "path" in data and "via_points" not in data:
            data = data["path"]
        return PathSpec.parse(data, field)
    return PathSpec.parse(source, field)


# =====================================================================================
# Route inspection (Chinese postman) and Eulerian trails
# =====================================================================================

#: Relative tolerance under which two route lengths count as equally optimal.
TIE_RTOL = 1e-9
#: Stop counting the optimal routes after this many (``Path.route_options`` is then None).
ROUTE_COUNT_CAP = 1000
#: Perfect matchings are enumerated for ties only up to this many vertices to match.
TIE_ENUM_MAX_T = 12

Pair = tuple[int, int]


def _pair(a: int, b: int) -> Pair:
    return (a, b) if a < b else (b, a)


class _Graph:
    """Segment graph with vertices numbered in the declaration order of ``via_points``."""

    def __init__(self, spec: PathSpec):
        self.names = list(spec.via_points)
        self.index = {n: k for k, n in enumerate(self.names)}
        self.xyz = np.array([spec.via_points[n] for n in self.names], dtype=float)
        self.n = len(self.names)
        self.seg_pairs = [_pair(self.index[a], self.index[b]) for a, b in spec.segments]
        self.seg_id = {p: k for k, p in enumerate(self.seg_pairs)}
        self.deg = np.zeros(self.n, dtype=int)
        for a, b in self.seg_pairs:
            self.deg[a] += 1
            self.deg[b] += 1
        self.euclid = np.linalg.norm(self.xyz[:, None, :] - self.xyz[None, :, :], axis=-1)
        self.seg_len = np.array([self.euclid[a, b] for a, b in self.seg_pairs])
        self.adj: list[list[int]] = [[] for _ in range(self.n)]
        for a, b in self.seg_pairs:
            self.adj[a].append(b)
            self.adj[b].append(a)
        for lst in self.adj:
            lst.sort()
        self.dist = self._all_pairs()

    def _all_pairs(self) -> np.ndarray:
        import networkx as nx
        g = nx.Graph()
        g.add_nodes_from(range(self.n))
        for (a, b), w in zip(self.seg_pairs, self.seg_len):
            g.add_edge(a, b, weight=float(w))
        d = np.full((self.n, self.n), np.inf)
        for u, lengths in nx.all_pairs_dijkstra_path_length(g, weight="weight"):
            for v, w in lengths.items():
                d[u, v] = w
        return d

    def shortest_paths(self, u: int, v: int, limit: int = 16) -> list[list[int]]:
        """All shortest u-v paths through the segment graph (ties within TIE_RTOL), ordered
        lexicographically by vertex index; at most ``limit``."""
        target = self.dist[u, v]
        tol = TIE_RTOL * max(1.0, target)
        out: list[list[int]] = []

        def rec(path, acc):
            if len(out) >= limit:
                return
            a = path[-1]
            if a == v:
                out.append(list(path))
                return
            for b in self.adj[a]:
                w = self.euclid[a, b]
                if acc + w + self.dist[b, v] <= target + tol and b not in path:
                    path.append(b)
                    rec(path, acc + w)
                    path.pop()

        rec([u], 0.0)
        return out


def _matchings(T: list[int], D: np.ndarray) -> tuple[float, list[list[Pair]]]:
    """Minimum-weight perfect matchings of the vertex list ``T`` under the metric ``D``.

    The optimum comes from networkx's ``min_weight_matching`` (blossom); ties are then
    enumerated by branch and bound when ``len(T) <= TIE_ENUM_MAX_T`` (otherwise only the
    networkx matching is returned). Returns (cost, matchings), each matching a sorted list of
    sorted pairs; the matchings are sorted lexicographically.
    """
    import networkx as nx
    if not T:
        return 0.0, [[]]
    g = nx.Graph()
    for i, a in enumerate(T):
        for b in T[i + 1:]:
            g.add_edge(a, b, weight=float(D[a, b]))
    m = nx.min_weight_matching(g, weight="weight")
    best_pairs = sorted(_pair(a, b) for a, b in m)
    best = float(sum(D[a, b] for a, b in best_pairs))
    if len(T) > TIE_ENUM_MAX_T:
        return best, [best_pairs]
    tol = TIE_RTOL * max(1.0, best)
    found: list[list[Pair]] = []

    def rec(rest, acc, cur):
        if acc > best + tol:
            return
        if not rest:
            found.append(sorted(cur))
            return
        a = rest[0]
        for k in range(1, len(rest)):
            b = rest[k]
            cur.append(_pair(a, b))
            rec(rest[1:k] + rest[k + 1:], acc + D[a, b], cur)
            cur.pop()

    rec(sorted(T), 0.0, [])
    found = sorted({tuple(f) for f in found})
    return best, [list(f) for f in found] or [best_pairs]


class _Augmentation:
    """An optimal Eulerization: extra traversals per vertex pair and the trail ends."""

    def __init__(self, counts: dict[Pair, int], extra: dict[Pair, int], ends: tuple[int, int] | None,
                 straight: set[Pair]):
        self.counts = counts          # total traversals per vertex pair (segments + supplementary)
        self.extra = extra            # supplementary traversals per vertex pair
        self.ends = ends              # (s, t) of an open path, None for a cycle
        self.straight = straight      # supplementary pairs that are new straight segments

    def key(self):
        return (self.ends is not None, self.ends or (), tuple(sorted(self.extra.items())))


def postman_augmentations(spec: PathSpec, graph: _Graph | None = None,
                          max_augmentations: int = 64) -> tuple[bool, float, list[_Augmentation]]:
    """Chinese postman (route inspection, paper §3.4 and ref. [28]) on the segment graph.

    Let O be the odd-degree via points. An Euler trail from s to t exists in the augmented
    multigraph iff the supplementary traversals form a T-join with T = O xor {s, t} (T = O for
    a cycle). A minimum T-join is a minimum-weight perfect matching of T under the
    shortest-path metric of the segment graph (``repeat``: each matched pair is joined by
    repeating the segments of a shortest path between them, Fig. 5) or under the Euclidean
    metric (``straight``: each matched pair is joined by a new straight segment).

    For an open path without ``start`` the trail ends are the pair of odd vertices that is left
    unmatched at least cost (an optimal open path always ends in odd vertices when there are
    any); with ``start`` = s the end t ranges over every via point (t = s is a cycle).

    Returns
    -------
    closed : bool
        Whether the chosen route is a cycle (resolves ``spec.closed = None``: open only when
        strictly shorter).
    length : float
        Total route length [m] = segment lengths + supplementary lengths.
    augmentations : list
        All optimal augmentations found (ties), in a deterministic order.
    """
    g = graph or _Graph(spec)
    straight = spec.supplementary == "straight"
    D = g.euclid if straight else g.dist
    odd = [v for v in range(g.n) if g.deg[v] % 2]
    s0 = None if spec.start is None else g.index[spec.start]

    def cands_closed():
        return [(None, odd)]

    def cands_open():
        if s0 is None:
            if not odd:
                return [(None, [])]
            out = []
            for i, a in enumerate(odd):
                for b in odd[i + 1:]:
                    out.append(((a, b), [v for v in odd if v not in (a, b)]))
            return out
        out = []
        for t in range(g.n):
            T = set(odd) ^ {s0} ^ {t} if t != s0 else set(odd)
            out.append((None if t == s0 else (s0, t), sorted(T)))
        return out

    def evaluate(cands):
        res = []
        for ends, T in cands:
            cost, ms = _matchings(T, D)
            res.append((cost, ends, ms))
        best = min(r[0] for r in res)
        tol = TIE_RTOL * max(1.0, best + float(g.seg_len.sum()))
        return best, [r for r in res if r[0] <= best + tol]

    if spec.closed is True:
        closed, (cost, opts) = True, evaluate(cands_closed())
    elif spec.closed is False:
        closed, (cost, opts) = False, evaluate(cands_open())
    else:
        c_cost, c_opts = evaluate(cands_closed())
        o_cost, o_opts = evaluate(cands_open())
        tol = TIE_RTOL * max(1.0, c_cost + float(g.seg_len.sum()))
        if o_cost < c_cost - tol:
            closed, cost, opts = False, o_cost, o_opts
        else:
            closed, cost, opts = True, c_cost, c_opts

    base = {p: 1 for p in g.seg_pairs}
    augs: dict[tuple, _Augmentation] = {}
    for _, ends, matchings in opts:
        for m in matchings:
            # per matched pair, the alternative ways to join it
            choices: list[list[list[Pair]]] = []
            for a, b in m:
                if straight:
                    choices.append([[_pair(a, b)]])
                else:
                    choices.append([[_pair(p[k], p[k + 1]) for k in range(len(p) - 1)]
                                    for p in g.shortest_paths(a, b)])
            for combo in _product(choices, limit=max_augmentations):
                extra: dict[Pair, int] = {}
                for edges in combo:
                    for e in edges:
                        extra[e] = extra.get(e, 0) + 1
                counts = dict(base)
                for e, c in extra.items():
                    counts[e] = counts.get(e, 0) + c
                new = {e for e in extra if e not in g.seg_id}
                aug = _Augmentation(counts, extra, ends if ends and ends[0] != ends[1] else None, new)
                augs.setdefault(aug.key(), aug)
            if len(augs) >= max_augmentations:
                break
    ordered = [augs[k] for k in sorted(augs)]
    return closed, float(g.seg_len.sum() + cost), ordered


def _product(choices, limit):
    """Cartesian product of lists, at most ``limit`` items, in lexicographic order."""
    out = [[]]
    for opts in choices:
        out = [o + [c] for o in out for c in opts][:limit]
    return out


def _counts_matrix(counts: dict[Pair, int], n: int) -> np.ndarray:
    c = np.zeros((n, n), dtype=int)
    for (a, b), k in counts.items():
        c[a, b] += k
        c[b, a] += k
    return c


def _reaches(c: np.ndarray, u: int, v: int) -> bool:
    """Whether v is reachable from u in the multigraph with adjacency counts c."""
    seen = {u}
    stack = [u]
    while stack:
        a = stack.pop()
        if a == v:
            return True
        for b in np.flatnonzero(c[a]):
            b = int(b)
            if b not in seen:
                seen.add(b)
                stack.append(b)
    return False


def _safe_moves(c: np.ndarray, u: int) -> list[int]:
    """Neighbours of u whose edge is not a bridge (Fleury's rule), or the only neighbour.

    Traversing a bridge while another edge is left at u strands that edge, and any non-bridge
    keeps an Euler trail of the remainder possible (Fleury's theorem), so these are exactly the
    moves from which the trail can be completed.
    """
    nbrs = [int(b) for b in np.flatnonzero(c[u])]
    out = []
    total = int(c[u].sum())
    for v in nbrs:
        if c[u, v] > 1 or total == 1:
            out.append(v)
            continue
        c[u, v] -= 1
        c[v, u] -= 1
        ok = _reaches(c, v, u)
        c[u, v] += 1
        c[v, u] += 1
        if ok:
            out.append(v)
    return out


def fleury(counts: dict[Pair, int], start: int, n: int) -> list[int]:
    """Fleury's algorithm (paper §3.4, ref. [28]): Euler trail of a multigraph from ``start``.

    At every vertex the lowest-numbered neighbour whose edge is not a bridge of the remaining
    graph is taken (a bridge only when it is the last edge). ``counts`` maps vertex pairs to
    their multiplicity; returns the vertex sequence (length = number of edges + 1).
    """
    c = _counts_matrix(counts, n)
    trail = [start]
    u = start
    for _ in range(int(c.sum()) // 2):
        moves = _safe_moves(c, u)
        if not moves:
            raise PathError("segments", "internal: the augmented graph has no Euler trail")
        v = moves[0]
        c[u, v] -= 1
        c[v, u] -= 1
        trail.append(v)
        u = v
    return trail


def networkx_trail(counts: dict[Pair, int], start: int, n: int) -> list[int]:
    """Euler trail/cycle from networkx (Hierholzer), for cross-checking :func:`fleury`."""
    import networkx as nx
    g = nx.MultiGraph()
    g.add_nodes_from(range(n))
    for (a, b), k in counts.items():
        for _ in range(k):
            g.add_edge(a, b)
    g.remove_nodes_from([v for v in list(g.nodes) if g.degree(v) == 0])
    if nx.is_eulerian(g):
        edges = list(nx.eulerian_circuit(g, source=start))
    else:
        edges = list(nx.eulerian_path(g, source=start))
    return [start] + [e[1] for e in edges]


def is_euler_trail(trail: list[int], counts: dict[Pair, int]) -> bool:
    """Whether ``trail`` traverses every vertex pair exactly ``counts[pair]`` times."""
    used: dict[Pair, int] = {}
    for a, b in zip(trail[:-1], trail[1:]):
        p = _pair(a, b)
        used[p] = used.get(p, 0) + 1
    return used == {p: k for p, k in counts.items() if k}


def _iter_trails(counts: dict[Pair, int], start: int, n: int):
    """All Euler trails from ``start`` as vertex sequences, in lexicographic order.

    Depth-first over Fleury's safe moves, so no branch dead-ends; the first one is
    :func:`fleury`'s trail. Parallel traversals of the same vertex pair are indistinguishable
    (same straight line), so trails are distinct as vertex sequences.
    """
    c = _counts_matrix(counts, n)
    m = int(c.sum()) // 2
    trail = [start]

    def rec(u, left):
        if left == 0:
            yield list(trail)
            return
        for v in _safe_moves(c, u):
            c[u, v] -= 1
            c[v, u] -= 1
            trail.append(v)
            yield from rec(v, left - 1)
            trail.pop()
            c[u, v] += 1
            c[v, u] += 1

    yield from rec(start, m)


def _iter_routes(spec: PathSpec, g: _Graph, closed: bool, augs: list[_Augmentation]):
    """Optimal routes in the public order: augmentation, start vertex, trail (lexicographic)."""
    for aug in augs:
        if aug.ends is None:
            starts = [g.index[spec.start]] if spec.start is not None else [0]
        elif spec.start is not None:
            starts = [g.index[spec.start]]
        else:
            starts = sorted(aug.ends)
        for s in starts:
            for trail in _iter_trails(aug.counts, s, g.n):
                yield aug, trail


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


def _rpy_matrix(rpy) -> np.ndarray:
    from scipy.spatial.transform import Rotation
    return Rotation.from_euler("xyz", rpy).as_matrix()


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
        """Orientations as unit quaternions (x, y, z, w), shape (n_P, 4)."""
        from scipy.spatial.transform import Rotation
        return Rotation.from_matrix(self.rotations).as_quat()


def _check_rotation(rotation) -> np.ndarray:
    R = np.asarray(rotation, dtype=float)
    if R.shape != (3, 3):
        raise PathError("rotation", f"expected shape (3, 3), got {R.shape}")
    if not np.all(np.isfinite(R)):
        raise PathError("rotation", "must be finite")
    if not (np.allclose(R @ R.T, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0):
        raise PathError("rotation", "must be a rotation matrix (orthonormal, det +1)")
    return R


def build_path(spec: PathSpec, rotation=np.eye(3), route: int | None = None) -> Path:
    """Optimal route over all segments of ``spec`` and its discretization (paper §3.4, Fig. 5).

    Parameters
    ----------
    spec : PathSpec
        Via points, segments and discretization.
    rotation : array_like, shape (3, 3)
        Constant platform orientation R (the task's), used where no segment override applies.
    route : int or None
        Which optimal route (0-based); None -> ``spec.route``.

    Returns
    -------
    Path
        ``n_P`` poses; every via-point visit of the route is one of them.

    Raises
    ------
    PathError
        Bad spec, ``route`` out of range, or ``n_points`` below the number of via visits.
    """
    if not isinstance(spec, PathSpec):
        spec = PathSpec.parse(spec)
    spec.check()
    R0 = _check_rotation(rotation)
    k_route = spec.route if route is None else route
    if isinstance(k_route, bool) or not isinstance(k_route, (int, np.integer)) or k_route < 0:
        raise PathError("route", f"must be an integer >= 0, got {k_route!r}")
    g = _Graph(spec)
    closed, length, augs = postman_augmentations(spec, g)

    chosen = None
    count = 0
    for aug, trail in _iter_routes(spec, g, closed, augs):
        if count == k_route:
            chosen = (aug, trail)
        count += 1
        if chosen is not None and count >= ROUTE_COUNT_CAP:
            break
    exhausted = count < ROUTE_COUNT_CAP or chosen is None
    if chosen is None:
        raise PathError("route", f"there are only {count} optimal routes (0..{count - 1}), "
                        f"got route {k_route}")
    route_options = count if exhausted else None
    aug, trail = chosen

    # segment ids of the legs: user segments keep their index, new straight ones follow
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

    tr = np.asarray(trail)
    a_xyz, b_xyz = g.xyz[tr[:-1]], g.xyz[tr[1:]]
    leg_len = np.linalg.norm(b_xyz - a_xyz, axis=1)
    n_legs = len(legs)
    if spec.n_points is not None:
        if spec.n_points < n_legs + 1:
            raise PathError("n_points", f"{spec.n_points} is smaller than the {n_legs + 1} via-point "
                            "visits of the route; every visit must be a path point")
        q = _intervals_for_n(leg_len, spec.n_points)
    else:
        q = np.maximum(1, np.ceil(leg_len / spec.spacing - 1e-9)).astype(int)

    # points: leg k contributes q[k] points (its start ... before its end), then the final one
    leg_of = np.repeat(np.arange(n_legs), q)
    offsets = np.concatenate([[0], np.cumsum(q)[:-1]])
    j = np.arange(leg_of.size) - offsets[leg_of]
    t = (j / q[leg_of])[:, None]
    pos = a_xyz[leg_of] + t * (b_xyz[leg_of] - a_xyz[leg_of])
    pos = np.vstack([pos, g.xyz[tr[-1]][None, :]])
    leg_idx = np.append(leg_of, n_legs - 1)
    is_via = np.append(j == 0, True)
    seg = legs[leg_idx]

    rot = np.broadcast_to(R0, (pos.shape[0], 3, 3)).copy()
    for o in spec.orientations or []:
        sid = g.seg_id[_pair(g.index[o.segment[0]], g.index[o.segment[1]])]
        rot[seg == sid] = _rpy_matrix(o.rpy)

    via_idx = np.flatnonzero(is_via)
    via_indices: dict[str, list[int]] = {}
    for name_k, i in zip(tr, via_idx):
        via_indices.setdefault(g.names[int(name_k)], []).append(int(i))

    supplementary = sorted((g.names[a], g.names[b]) for (a, b), c in aug.extra.items()
                           for _ in range(c))
    return Path(positions=pos, rotations=rot, segment=seg, leg=leg_idx, is_via=is_via,
                via_indices=via_indices, route=[g.names[int(v)] for v in tr],
                supplementary=supplementary, length=float(leg_len.sum()),
                route_options=route_options, route_index=int(k_route),
                closed=bool(tr[0] == tr[-1]),
                segments=[(g.names[a], g.names[b]) for a, b in pairs],
                leg_supplementary=leg_supp, covered_length=float(g.seg_len.sum()),
                via_points={n: g.xyz[k].copy() for k, n in enumerate(g.names)},
                n_covered=len(g.seg_pairs))
