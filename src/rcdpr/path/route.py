"""Route inspection (Chinese postman) and Eulerian trails of the path graph (paper §3.4, Fig. 5)."""

from __future__ import annotations

import numpy as np

from rcdpr import deadline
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


#: Most odd-degree via points (vertices to match) of one postman matching. networkx's blossom
#: matching is O(T^3) on the complete graph of the T vertices to match: 100 took 3 s and 200
#: took 22 s on the shared 2-core machine (load 12), so the bound keeps one path under ~10 s.
MAX_ODD_VIA_POINTS = 128
#: Work bound of the route enumeration that counts the optimal routes (vertex visits of the
#: bridge tests of Fleury's rule, summed). The bundled paths need < 1 % of it; past it the count
#: stops (``Path.route_options`` is None) and only the routes enumerated so far can be chosen.
ROUTE_ENUM_WORK = 20_000_000


class _Graph:
    """Segment graph with vertices numbered in the declaration order of ``via_points``.

    Sparse: adjacency lists and per-segment lengths, O(V + E) memory. Shortest-path lengths are
    computed only from the vertices that are matched (:meth:`distances_from`), never V x V.
    """

    def __init__(self, spec: PathSpec):
        self.names = list(spec.via_points)
        self.index = {n: k for k, n in enumerate(self.names)}
        self.xyz = np.array([spec.via_points[n] for n in self.names], dtype=float).reshape(-1, 3)
        self.n = len(self.names)
        self.seg_pairs = [_pair(self.index[a], self.index[b]) for a, b in spec.segments]
        self.seg_id = {p: k for k, p in enumerate(self.seg_pairs)}
        ends = np.array(self.seg_pairs, dtype=np.int64).reshape(-1, 2)
        self.deg = np.bincount(ends.ravel(), minlength=self.n)
        self.seg_len = np.linalg.norm(self.xyz[ends[:, 0]] - self.xyz[ends[:, 1]], axis=1)
        self.adj: list[list[int]] = [[] for _ in range(self.n)]
        for a, b in self.seg_pairs:
            self.adj[a].append(b)
            self.adj[b].append(a)
        for lst in self.adj:
            lst.sort()
        self._dist: dict[int, np.ndarray] = {}

    def length(self, a: int, b: int) -> float:
        """Euclidean distance [m] between via points a and b."""
        return float(np.linalg.norm(self.xyz[a] - self.xyz[b]))

    def distances_from(self, sources, should_cancel=None) -> None:
        """Shortest-path lengths through the segments from each of ``sources`` to every vertex.

        scipy's Dijkstra (C, O(|sources| (E + V log V))) on the sparse segment graph; rows are
        kept per source (|sources| x V floats).
        """
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import dijkstra
        todo = [int(v) for v in sources if int(v) not in self._dist]
        if not todo:
            return
        ends = np.array(self.seg_pairs, dtype=np.int64).reshape(-1, 2)
        w = coo_matrix((self.seg_len, (ends[:, 0], ends[:, 1])), shape=(self.n, self.n)).tocsr()
        for k in range(0, len(todo), 16):
            deadline.poll(should_cancel, "path (shortest paths)")
            block = todo[k:k + 16]
            rows = dijkstra(w, directed=False, indices=block)
            for v, row in zip(block, np.atleast_2d(rows)):
                self._dist[v] = row

    def dist(self, u: int, v: int) -> float:
        """Shortest-path length [m] u -> v (one of them must have been a source)."""
        if v in self._dist:
            return float(self._dist[v][u])
        return float(self._dist[u][v])

    def shortest_paths(self, u: int, v: int, limit: int = 16) -> list[list[int]]:
        """All shortest u-v paths through the segment graph (ties within TIE_RTOL), ordered
        lexicographically by vertex index; at most ``limit``.

        Iterative depth-first search pruned by the distances to ``v`` (``v`` must have been a
        source of :meth:`distances_from`); every expanded vertex lies on a shortest path.
        """
        to_v = self._dist[v]
        target = float(to_v[u])
        tol = TIE_RTOL * max(1.0, target)
        out: list[list[int]] = []
        path, on_path = [u], {u}
        acc = [0.0]
        stack = [iter(self.adj[u])]
        while stack and len(out) < limit:
            a = path[-1]
            if a == v:
                out.append(list(path))
                nxt = None
            else:
                nxt = None
                for b in stack[-1]:
                    w = self.length(a, b)
                    if b not in on_path and acc[-1] + w + to_v[b] <= target + tol:
                        nxt = (b, w)
                        break
            if nxt is None:
                stack.pop()
                on_path.discard(path.pop())
                acc.pop()
                continue
            b, w = nxt
            path.append(b)
            on_path.add(b)
            acc.append(acc[-1] + w)
            stack.append(iter(self.adj[b]))
        return out


def _matchings(T: list[int], D, dummies: int = 0) -> tuple[float, list[list[Pair]]]:
    """Minimum-weight perfect matchings of the vertex list ``T`` under the metric ``D(a, b)``.

    The optimum comes from networkx's ``min_weight_matching`` (blossom, O(|T|^3) on the complete
    graph of T); ties are then enumerated by branch and bound when ``len(T) <= TIE_ENUM_MAX_T``
    and there are no dummies (otherwise only the networkx matching is returned). ``dummies``
    (0, 1 or 2) extra vertices ``-1, -2`` are joined to every vertex of T at cost 0 and not to
    each other: a vertex matched to a dummy is left unmatched, i.e. it is a trail end. Returns
    (cost, matchings), each matching a sorted list of sorted pairs (dummy pairs included, with
    the dummy first); the matchings are sorted lexicographically.
    """
    import networkx as nx
    if not T and not dummies:
        return 0.0, [[]]
    g = nx.Graph()
    for i, a in enumerate(T):
        for b in T[i + 1:]:
            g.add_edge(a, b, weight=float(D(a, b)))
        for d in range(1, dummies + 1):
            g.add_edge(-d, a, weight=0.0)
    m = nx.min_weight_matching(g, weight="weight")
    best_pairs = sorted(_pair(a, b) for a, b in m)
    best = float(sum(D(a, b) for a, b in best_pairs if a >= 0))
    if dummies or len(T) > TIE_ENUM_MAX_T:
        return best, [best_pairs]
    tol = TIE_RTOL * max(1.0, best)
    found: list[list[Pair]] = []
    # branch and bound over pairings of the lowest unmatched vertex (explicit stack; depth
    # len(T) / 2 <= TIE_ENUM_MAX_T / 2)
    stack: list[tuple[list[int], float, list[Pair]]] = [(sorted(T), 0.0, [])]
    while stack:
        rest, acc, cur = stack.pop()
        if acc > best + tol:
            continue
        if not rest:
            found.append(sorted(cur))
            continue
        a = rest[0]
        for k in range(len(rest) - 1, 0, -1):
            b = rest[k]
            stack.append((rest[1:k] + rest[k + 1:], acc + D(a, b), cur + [_pair(a, b)]))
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
                          max_augmentations: int = 64, should_cancel=None,
                          ) -> tuple[bool, float, list[_Augmentation]]:
    """Chinese postman (route inspection, paper §3.4 and ref. [28]) on the segment graph.

    Let O be the odd-degree via points. An Euler trail from s to t exists in the augmented
    multigraph iff the supplementary traversals form a T-join with T = O xor {s, t} (T = O for
    a cycle). A minimum T-join is a minimum-weight perfect matching of T under the
    shortest-path metric of the segment graph (``repeat``: each matched pair is joined by
    repeating the segments of a shortest path between them, Fig. 5) or under the Euclidean
    metric (``straight``: each matched pair is joined by a new straight segment).

    For an open path without ``start`` the trail ends are the pair of odd vertices that is left
    unmatched at least cost (an optimal open path always ends in odd vertices when there are
    any); with ``start`` = s the end t is a vertex of A = O xor {s} (or t = s, a cycle): for t
    outside A, T = A + {t} and any matching of it pairs t with some a in A at a cost > 0 on
    top of a matching of A - {a}, which is the candidate t = a. With few vertices to match
    (``TIE_ENUM_MAX_T``) every candidate pair of ends is solved and the ties are enumerated;
    with more, one matching decides the ends: O with two zero-cost dummy vertices (no start) or
    A with one (start s), a vertex matched to a dummy being an end.

    Cost: Dijkstra from the T vertices, O(T (E + V log V)), then O(T^3) per matching
    (networkx blossom); T is at most :data:`MAX_ODD_VIA_POINTS` + 1.

    Returns
    -------
    closed : bool
        Whether the chosen route is a cycle (resolves ``spec.closed = None``: open only when
        strictly shorter).
    length : float
        Total route length [m] = segment lengths + supplementary lengths.
    augmentations : list
        All optimal augmentations found (ties), in a deterministic order.

    Raises
    ------
    PathError
        ``segments``: more than :data:`MAX_ODD_VIA_POINTS` odd-degree via points.
    """
    g = graph or _Graph(spec)
    straight = spec.supplementary == "straight"
    odd = [int(v) for v in np.flatnonzero(g.deg % 2)]
    s0 = None if spec.start is None else g.index[spec.start]
    if len(odd) > MAX_ODD_VIA_POINTS:
        raise PathError("segments", f"{len(odd):,} via points are ends of an odd number of "
                        f"segments; the Chinese postman matches at most {MAX_ODD_VIA_POINTS} "
                        "(exact blossom matching, O(n^3)); give a path with fewer branch points")
    if not straight:
        g.distances_from(odd + ([s0] if s0 is not None else []), should_cancel)

    def D(a, b):
        return g.length(a, b) if straight else g.dist(a, b)

    def evaluate_closed():
        cost, ms = _matchings(odd, D)
        return cost, [(cost, None, ms)]

    def evaluate_open():
        if s0 is None:
            if not odd:
                return 0.0, [(0.0, None, [[]])]
            if len(odd) > TIE_ENUM_MAX_T + 2:
                cost, ms = _matchings(odd, D, dummies=2)
                ends = tuple(sorted(b for a, b in ms[0] if a < 0))
                return cost, [(cost, ends, [[p for p in ms[0] if p[0] >= 0]])]
            cands = [((a, b), [v for v in odd if v not in (a, b)])
                     for i, a in enumerate(odd) for b in odd[i + 1:]]
        else:
            A = sorted(set(odd) ^ {s0})
            if len(A) > TIE_ENUM_MAX_T + 1:
                cost, ms = _matchings(A, D, dummies=1)
                t = next(b for a, b in ms[0] if a < 0)
                return cost, [(cost, (s0, t), [[p for p in ms[0] if p[0] >= 0]])]
            cands = [(None if t == s0 else (s0, t),
                      sorted(set(odd) if t == s0 else set(A) - {t}))
                     for t in sorted(set(A) | {s0})]
        res = []
        for ends, T in cands:
            deadline.poll(should_cancel, "path (Chinese postman)")
            cost, ms = _matchings(T, D)
            res.append((cost, ends, ms))
        best = min(r[0] for r in res)
        return best, res

    def ties(best, res):
        tol = TIE_RTOL * max(1.0, best + float(g.seg_len.sum()))
        return best, [r for r in res if r[0] <= best + tol]

    if spec.closed is True:
        closed, (cost, opts) = True, ties(*evaluate_closed())
    elif spec.closed is False:
        closed, (cost, opts) = False, ties(*evaluate_open())
    else:
        c_cost, c_opts = ties(*evaluate_closed())
        o_cost, o_opts = ties(*evaluate_open())
        tol = TIE_RTOL * max(1.0, c_cost + float(g.seg_len.sum()))
        if o_cost < c_cost - tol:
            closed, cost, opts = False, o_cost, o_opts
        else:
            closed, cost, opts = True, c_cost, c_opts

    base = {p: 1 for p in g.seg_pairs}
    augs: dict[tuple, _Augmentation] = {}
    for _, ends, matchings in opts:
        for m in matchings:
            deadline.poll(should_cancel, "path (Chinese postman)")
            # per matched pair, the alternative ways to join it
            choices: list[list[list[Pair]]] = []
            for a, b in m:
                if straight:
                    choices.append([[_pair(a, b)]])
                else:
                    g.distances_from([b], should_cancel)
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


class _Multigraph:
    """Remaining edges of an Euler-trail search: ``nbr[u] = {v: multiplicity}``, O(V + E)."""

    def __init__(self, counts: dict[Pair, int], n: int):
        self.nbr: list[dict[int, int]] = [{} for _ in range(n)]
        self.edges = 0
        for (a, b), k in counts.items():
            if k:
                self.nbr[a][b] = self.nbr[a].get(b, 0) + k
                self.nbr[b][a] = self.nbr[b].get(a, 0) + k
                self.edges += k
        self.work = 0                  # vertices visited by bridge tests so far

    def remove(self, u: int, v: int) -> None:
        for a, b in ((u, v), (v, u)):
            k = self.nbr[a][b] - 1
            if k:
                self.nbr[a][b] = k
            else:
                del self.nbr[a][b]

    def add(self, u: int, v: int) -> None:
        self.nbr[u][v] = self.nbr[u].get(v, 0) + 1
        self.nbr[v][u] = self.nbr[v].get(u, 0) + 1

    def reaches(self, u: int, v: int) -> bool:
        """Whether v is reachable from u over the remaining edges (iterative search)."""
        seen = {u}
        stack = [u]
        while stack:
            a = stack.pop()
            if a == v:
                break
            for b in self.nbr[a]:
                if b not in seen:
                    seen.add(b)
                    stack.append(b)
        self.work += len(seen)
        return v in seen

    def safe_moves(self, u: int) -> list[int]:
        """Neighbours of u whose edge is not a bridge (Fleury's rule), or the only neighbour,
        in ascending order.

        Traversing a bridge while another edge is left at u strands that edge, and any
        non-bridge keeps an Euler trail of the remainder possible (Fleury's theorem), so these
        are exactly the moves from which the trail can be completed.
        """
        nb = self.nbr[u]
        total = sum(nb.values())
        out = []
        for v in sorted(nb):
            if nb[v] > 1 or total == 1:
                out.append(v)
                continue
            self.remove(u, v)
            ok = self.reaches(v, u)
            self.add(u, v)
            if ok:
                out.append(v)
        return out


def fleury(counts: dict[Pair, int], start: int, n: int, should_cancel=None) -> list[int]:
    """Fleury's algorithm (paper §3.4, ref. [28]): Euler trail of a multigraph from ``start``.

    At every vertex the lowest-numbered neighbour whose edge is not a bridge of the remaining
    graph is taken (a bridge only when it is the last edge). ``counts`` maps vertex pairs to
    their multiplicity; returns the vertex sequence (length = number of edges + 1).
    O(E (V + E)): the reference for :func:`euler_trail`, which returns the same trail in O(E log E).
    """
    c = _Multigraph(counts, n)
    trail = [start]
    u = start
    for step in range(c.edges):
        if step % 256 == 0:
            deadline.poll(should_cancel, "path (Euler trail)")
        moves = c.safe_moves(u)
        if not moves:
            raise PathError("segments", "internal: the augmented graph has no Euler trail")
        v = moves[0]
        c.remove(u, v)
        trail.append(v)
        u = v
    return trail


def euler_trail(counts: dict[Pair, int], start: int, n: int, should_cancel=None) -> list[int]:
    """Fleury's trail (:func:`fleury`: lowest-numbered non-bridge neighbour first) by
    Hierholzer's algorithm in O(E log E).

    Iterative Hierholzer that always leaves a vertex by its lowest-numbered remaining edge and
    emits vertices when they are exhausted; the reversed emission order is the
    lexicographically smallest Euler trail from ``start``, which is the trail of Fleury's rule
    (cross-checked against :func:`fleury` on random multigraphs in tests/test_path.py). A bridge
    taken too early ends in a dead end whose sub-trail is emitted first and so lands at the end
    of the trail, exactly where Fleury's rule puts it.
    """
    left: dict[Pair, int] = {p: k for p, k in counts.items() if k}
    adj: list[list[int]] = [[] for _ in range(n)]
    for (a, b), k in left.items():
        adj[a].extend([b] * k)
        adj[b].extend([a] * k)
    for lst in adj:
        lst.sort(reverse=True)             # the lowest neighbour is popped from the end
    stack, out = [start], []
    steps = 0
    while stack:
        u = stack[-1]
        lst = adj[u]
        while lst and left[_pair(u, lst[-1])] == 0:
            lst.pop()
        if lst:
            v = lst.pop()
            left[_pair(u, v)] -= 1
            stack.append(v)
            steps += 1
            if steps % 4096 == 0:
                deadline.poll(should_cancel, "path (Euler trail)")
        else:
            out.append(stack.pop())
    trail = out[::-1]
    if len(trail) != sum(counts.values()) + 1:
        raise PathError("segments", "internal: the augmented graph has no Euler trail")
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


class _WorkBound(Exception):
    """The route enumeration used up :data:`ROUTE_ENUM_WORK`."""


def _iter_trails(counts: dict[Pair, int], start: int, n: int, budget: list[int],
                 should_cancel=None):
    """All Euler trails from ``start`` as vertex sequences, in lexicographic order.

    Depth-first (explicit stack) over Fleury's safe moves, so no branch dead-ends; the first
    one is :func:`fleury`'s trail. Parallel traversals of the same vertex pair are
    indistinguishable (same straight line), so trails are distinct as vertex sequences.
    ``budget[0]`` is the work left (vertices visited by bridge tests); raises
    :class:`_WorkBound` when it runs out.
    """
    c = _Multigraph(counts, n)
    m = c.edges
    trail = [start]
    moves = [c.safe_moves(start)]
    pos = [0]
    steps = 0
    while moves:
        if c.work > budget[0]:
            raise _WorkBound
        steps += 1
        if steps % 256 == 0:
            deadline.poll(should_cancel, "path (route enumeration)")
        k = pos[-1]
        if k < len(moves[-1]):
            pos[-1] = k + 1
            v = moves[-1][k]
            c.remove(trail[-1], v)
            trail.append(v)
            if len(trail) - 1 == m:
                yield list(trail)
                moves.append([])
            else:
                moves.append(c.safe_moves(v))
            pos.append(0)
            continue
        moves.pop()
        pos.pop()
        if len(trail) > 1:
            v = trail.pop()
            c.add(trail[-1], v)
    budget[0] -= c.work


def _route_starts(spec: PathSpec, g: _Graph, aug: _Augmentation) -> list[int]:
    if spec.start is not None:
        return [g.index[spec.start]]
    return [0] if aug.ends is None else sorted(aug.ends)


def _iter_routes(spec: PathSpec, g: _Graph, closed: bool, augs: list[_Augmentation],
                 should_cancel=None, work: int = ROUTE_ENUM_WORK, status: dict | None = None):
    """Optimal routes in the public order: augmentation, start vertex, trail (lexicographic).

    Stops when the enumeration has used ``work`` (see :data:`ROUTE_ENUM_WORK`); then
    ``status["complete"]`` is False (True when every route was enumerated).
    """
    budget = [work]
    status = {} if status is None else status
    status["complete"] = False
    try:
        for aug in augs:
            for s in _route_starts(spec, g, aug):
                for trail in _iter_trails(aug.counts, s, g.n, budget, should_cancel):
                    yield aug, trail
    except _WorkBound:
        return
    status["complete"] = True
