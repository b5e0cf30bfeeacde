"""Route inspection (Chinese postman) and Eulerian trails of the path graph (paper §3.4, Fig. 5)."""

from __future__ import annotations

import numpy as np

from rcdpr.errors import PathError
from rcdpr.path.spec import PathSpec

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
        lexicographically by vertex index; at most ``limit``.
        """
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
