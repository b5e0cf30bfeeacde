"""Step VIII: the reconfiguration graph (paper §3.8, Definitions 2, 3, 5-7, eqs. 11-12, 14-16,
Corollary 2, Figs. 8-9).

Nodes ``N_{i,j,k}``: at path point ``i`` the robot switches from configuration ``C_j`` to ``C_k``.

* ``N0`` (virtual, point "-1") and one start node ``N_{1,0,k}`` per ``C_k`` feasible at the
  first point (the paper's ``P_1``, our point 0);
* intermediate nodes at points ``1 .. n_P - 2`` (the paper's ``P_2 .. P_{n_P - 1}``): for every
  NFT ``F_{i,j}`` (eq. 12) the nodes ``N_{i,j,k}`` with ``F_{i,k} = F_{i+1,k} = 1`` (eq. 15),
  for every PFT ``F_{i,j}`` (eq. 11) the nodes ``N_{i,k,j}`` with ``F_{i,k} = F_{i-1,k} = 1``
  (eq. 16); a node produced by both rules exists once;
* one end node ``N_{n_P,j,e}`` per ``C_j`` feasible at the last point, and ``Ne`` (virtual).

Arcs (Definition 5, eq. 14): ``N_{i,j,k} -> N_{i',k,k'}`` when ``i' > i`` and ``C_k`` is feasible
at every point ``i .. i'``; ``N0`` -> start nodes and end nodes -> ``Ne`` carry no cost.
An arc therefore means "use ``C_k`` from point ``i`` to point ``i'``". Counting convention of
the costs (see ``docs/planning.md``): the arc *covers* points ``i .. i'-1`` (half-open; the
reconfiguration point ``i'`` belongs to the next arc, in ``C_{k'}``), and an arc into an end
node covers ``i .. n_P - 1``. The covers of a path ``N0 -> Ne`` partition the path points.

Node order is topological: ``N0``, real nodes by (point, end-node last), ``Ne``; every arc goes
from a lower to a higher node index.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse

from rcdpr.errors import ProblemError

KIND_N0, KIND_START, KIND_MID, KIND_END, KIND_NE = 0, 1, 2, 3, 4


def transitions(feasible) -> tuple[np.ndarray, np.ndarray]:
    """Positive and negative feasibility transitions (Definitions 2-3, eqs. 11-12).

    Parameters
    ----------
    feasible : array_like of bool, shape (n_configs, n_points)

    Returns
    -------
    pft, nft : ndarray of bool, shape (n_configs, n_points)
        Only points ``1 .. n_points - 2`` can be transitions (eqs. 11-12 need ``i - 1`` and
        ``i + 1``); the path ends are handled by the start and end nodes.
    """
    f = np.asarray(feasible, dtype=bool)
    pft = np.zeros_like(f)
    nft = np.zeros_like(f)
    if f.shape[1] >= 3:
        mid, prev, nxt = f[:, 1:-1], f[:, :-2], f[:, 2:]
        pft[:, 1:-1] = mid & ~prev & nxt
        nft[:, 1:-1] = mid & ~nxt & prev
    return pft, nft


def run_end(feasible) -> np.ndarray:
    """Last point of the feasible run containing each point.

    Parameters
    ----------
    feasible : array_like of bool, shape (n_configs, n_points)

    Returns
    -------
    ndarray of int, shape (n_configs, n_points)
        ``run_end[k, i]``: last ``i' >= i`` with ``F[k, i..i']`` all feasible; ``-1`` where
        ``F[k, i]`` is infeasible.
    """
    f = np.asarray(feasible, dtype=bool)
    n_c, n_p = f.shape
    nxt = np.zeros_like(f)
    nxt[:, :-1] = f[:, 1:]
    is_end = f & ~nxt
    big = np.where(is_end, np.arange(n_p)[None, :], n_p)
    out = np.minimum.accumulate(big[:, ::-1], axis=1)[:, ::-1]
    return np.where(f, out, -1)


def _expand(starts, counts):
    """Concatenate ``arange(s, s + c)`` for all pairs (vectorized)."""
    total = int(counts.sum())
    offs = np.repeat(np.cumsum(counts) - counts, counts)
    return np.arange(total) - offs + np.repeat(starts, counts)


@dataclass
class ReconfigurationGraph:
    """Graph of Step VIII over a subset of configurations.

    Attributes
    ----------
    configs : ndarray of int, shape (n_k,)
        Global configuration index of each local configuration.
    feasible : ndarray of bool, shape (n_k, n_points)
        Reduced feasibility map the graph was built on.
    node_point : ndarray of int, shape (n_nodes,)
        0-based point of each node (``-1`` for ``N0``, ``n_points - 1`` for end nodes and ``Ne``).
    node_from, node_to : ndarray of int, shape (n_nodes,)
        Local configurations ``j`` and ``k`` of ``N_{i,j,k}`` (``-1`` for "0"/"e"/virtual).
    node_kind : ndarray of int, shape (n_nodes,)
        ``KIND_N0``, ``KIND_START``, ``KIND_MID``, ``KIND_END`` or ``KIND_NE``.
    arc_src, arc_dst : ndarray of int, shape (n_arcs,)
    arc_config : ndarray of int, shape (n_arcs,)
        Local configuration used along the arc (``-1`` for the virtual arcs).
    arc_start, arc_stop : ndarray of int, shape (n_arcs,)
        Half-open range of path points the arc covers (empty for virtual arcs).
    """

    configs: np.ndarray
    feasible: np.ndarray
    node_point: np.ndarray
    node_from: np.ndarray
    node_to: np.ndarray
    node_kind: np.ndarray
    arc_src: np.ndarray
    arc_dst: np.ndarray
    arc_config: np.ndarray
    arc_start: np.ndarray
    arc_stop: np.ndarray

    @property
    def n_nodes(self) -> int:
        return len(self.node_point)

    @property
    def n_arcs(self) -> int:
        return len(self.arc_src)

    @property
    def n_points(self) -> int:
        return int(self.feasible.shape[1])

    def counts(self) -> dict:
        """Node and arc counts, with and without the virtual nodes ``N0``, ``Ne``."""
        virt = (self.node_kind == KIND_N0) | (self.node_kind == KIND_NE)
        varc = virt[self.arc_src] | virt[self.arc_dst]
        return {"n_nodes": self.n_nodes, "n_arcs": self.n_arcs,
                "n_nodes_real": int((~virt).sum()), "n_arcs_real": int((~varc).sum()),
                "n_start": int((self.node_kind == KIND_START).sum()),
                "n_intermediate": int((self.node_kind == KIND_MID).sum()),
                "n_end": int((self.node_kind == KIND_END).sum())}

    def adjacency(self, weights=None) -> sparse.csr_matrix:
        """Sparse adjacency ``(n_nodes, n_nodes)``; data = ``weights`` (default arc index + 1)."""
        w = np.arange(1, self.n_arcs + 1, dtype=float) if weights is None else np.asarray(weights)
        return sparse.csr_matrix((w, (self.arc_src, self.arc_dst)),
                                 shape=(self.n_nodes, self.n_nodes))

    def to_networkx(self):
        """``networkx.DiGraph`` (small graphs: plotting, cross-checks). Nodes are labelled with
        the paper's 1-based ``(i, j, k)`` using global configuration indices.
        """
        import networkx as nx

        g = nx.DiGraph()
        for n in range(self.n_nodes):
            g.add_node(n, label=self.node_label(n), kind=int(self.node_kind[n]))
        for a in range(self.n_arcs):
            g.add_edge(int(self.arc_src[a]), int(self.arc_dst[a]), arc=a)
        return g

    def node_label(self, n: int) -> str:
        kind = self.node_kind[n]
        if kind == KIND_N0:
            return "N0"
        if kind == KIND_NE:
            return "Ne"
        j = "0" if self.node_from[n] < 0 else str(int(self.configs[self.node_from[n]]) + 1)
        k = "e" if self.node_to[n] < 0 else str(int(self.configs[self.node_to[n]]) + 1)
        return f"N{int(self.node_point[n]) + 1},{j},{k}"


def build_graph(feasible, configs=None) -> ReconfigurationGraph:
    """Build the reconfiguration graph of Step VIII (Definitions 5-7, Corollary 2).

    Nodes are generated vectorized over transition events; the arcs (eq. 14) are found by
    binary search and written by the compiled :func:`rcdpr.planning._kernels.fill_arcs`
    (:func:`build_graph_reference` is the plain-numpy equivalent).

    Parameters
    ----------
    feasible : array_like of bool, shape (n_k, n_points)
        Reduced (cleaned, selected) feasibility map, rows = the graph's configurations.
    configs : array_like of int, shape (n_k,), optional
        Global index of each row (default ``arange(n_k)``).

    Returns
    -------
    ReconfigurationGraph
        Arcs sorted by source node (hence topologically).
    """
    return _build(feasible, configs, compiled=True)


def build_graph_reference(feasible, configs=None) -> ReconfigurationGraph:
    """Plain-numpy reference of :func:`build_graph` (the same graph, arc for arc)."""
    return _build(feasible, configs, compiled=False)


def _build(feasible, configs, compiled) -> ReconfigurationGraph:
    f = np.asarray(feasible, dtype=bool)
    if f.ndim != 2:
        raise ProblemError("feasible", f"expected shape (n_k, n_points), got {f.shape}")
    n_k, n_p = f.shape
    configs = np.arange(n_k) if configs is None else np.asarray(configs, dtype=np.intp)
    if configs.shape != (n_k,):
        raise ProblemError("configs", f"expected one global index per row of feasible, shape "
                                      f"({n_k},), got {configs.shape}")
    pft, nft = transitions(f)
    nxt = np.zeros_like(f)
    nxt[:, :-1] = f[:, 1:]
    prv = np.zeros_like(f)
    prv[:, 1:] = f[:, :-1]
    both_next = (f & nxt).T          # (n_p, n_k): C_k feasible at i and i + 1
    both_prev = (f & prv).T          # (n_p, n_k): C_k feasible at i - 1 and i

    def pairs(events, partner):
        # events (n_k, n_p) bool; for each event (j, i): all k with partner[i, k]
        ej, ei = np.nonzero(events)
        csr = sparse.csr_matrix(partner)
        cnt = np.diff(csr.indptr)[ei]
        ks = csr.indices[_expand(csr.indptr[ei], cnt)]
        return np.repeat(ei, cnt), np.repeat(ej, cnt), ks

    i1, j1, k1 = pairs(nft, both_next)   # eq. 15: N_{i,j,k}
    i2, j2, k2 = pairs(pft, both_prev)   # eq. 16: N_{i,k,j} (j = the PFT config, k = partner)
    # distinct (i, j, k) in lexicographic order, by a 1-D unique of the code (i n_k + j) n_k + k
    code = np.unique((np.r_[i1, i2].astype(np.int64) * n_k + np.r_[j1, k2]) * n_k
                     + np.r_[k1, j2])
    mid = np.stack([code // (n_k * n_k), code // n_k % n_k, code % n_k], axis=1) \
        if len(code) else np.zeros((0, 3), dtype=np.intp)
    starts = np.flatnonzero(f[:, 0]) if n_p else np.zeros(0, np.intp)
    ends = np.flatnonzero(f[:, -1]) if n_p else np.zeros(0, np.intp)
    m1 = np.full(len(starts), -1)
    m2 = np.full(len(ends), -1)
    point = np.r_[-1, np.zeros(len(starts), int), mid[:, 0], np.full(len(ends), n_p - 1), n_p - 1]
    frm = np.r_[-1, m1, mid[:, 1], ends, -1]
    to = np.r_[-1, starts, mid[:, 2], m2, -1]
    kind = np.r_[KIND_N0, np.full(len(starts), KIND_START), np.full(len(mid), KIND_MID),
                 np.full(len(ends), KIND_END), KIND_NE]
    # topological order: key = 2 * point (+1 for end nodes); stable keeps N0 first / Ne last
    key = 2 * point + (kind == KIND_END) + 2 * (kind == KIND_NE)
    order = np.argsort(key, kind="stable")
    point, frm, to, kind, key = (np.ascontiguousarray(x[order], dtype=np.intp)
                                 for x in (point, frm, to, kind, key))
    n_nodes = len(point)

    # real arcs (Definition 5): source with to = k at point i -> target with from = k and
    # 2i < key(target) <= 2 * run_end[k, i] + 1
    re = run_end(f)
    tgt = np.flatnonzero(frm >= 0)
    span = 2 * n_p + 4
    gk = frm[tgt] * span + key[tgt]
    o = np.argsort(gk, kind="stable")
    tgt, gk = tgt[o], gk[o]
    src = np.flatnonzero(to >= 0)
    ks = to[src]
    lo = np.searchsorted(gk, ks * span + 2 * point[src], side="right")
    hi = np.searchsorted(gk, ks * span + 2 * re[ks, point[src]] + 1, side="right")
    cnt = np.maximum(hi - lo, 0)
    s_nodes = np.flatnonzero(kind == KIND_START)
    e_nodes = np.flatnonzero(kind == KIND_END)
    n_s, n_e, n_r = len(s_nodes), len(e_nodes), int(cnt.sum())
    n_arcs = n_s + n_r + n_e
    if compiled:
        from rcdpr.planning._kernels import fill_arcs

        arc_src, arc_dst, arc_cfg, arc_start, arc_stop = (np.empty(n_arcs, np.intp)
                                                          for _ in range(5))
        fill_arcs(src.astype(np.intp), lo.astype(np.intp), cnt.astype(np.intp),
                  tgt.astype(np.intp), to, point, kind, KIND_END, n_p, n_s, arc_src, arc_dst,
                  arc_cfg, arc_start, arc_stop)
        # virtual arcs: N0 -> start nodes (first), end nodes -> Ne (last)
        arc_src[:n_s], arc_dst[:n_s], arc_cfg[:n_s] = 0, s_nodes, -1
        arc_start[:n_s], arc_stop[:n_s] = 0, 0
        e = slice(n_s + n_r, n_arcs)
        arc_src[e], arc_dst[e], arc_cfg[e] = e_nodes, n_nodes - 1, -1
        arc_start[e], arc_stop[e] = n_p, n_p
    else:
        a_src = np.repeat(src, cnt)
        a_dst = tgt[_expand(lo, cnt)]
        a_cfg = to[a_src]
        a_start = point[a_src]
        a_stop = np.where(kind[a_dst] == KIND_END, n_p, point[a_dst])
        z_s, z_e = np.zeros(n_s, int), np.zeros(n_e, int)
        arc_src = np.r_[z_s, a_src, e_nodes].astype(np.intp)
        arc_dst = np.r_[s_nodes, a_dst, np.full(n_e, n_nodes - 1)].astype(np.intp)
        arc_cfg = np.r_[z_s - 1, a_cfg, z_e - 1].astype(np.intp)
        arc_start = np.r_[z_s, a_start, z_e + n_p].astype(np.intp)
        arc_stop = np.r_[z_s, a_stop, z_e + n_p].astype(np.intp)
    return ReconfigurationGraph(
        configs=configs, feasible=f, node_point=point, node_from=frm, node_to=to,
        node_kind=kind, arc_src=arc_src, arc_dst=arc_dst, arc_config=arc_cfg,
        arc_start=arc_start, arc_stop=arc_stop)
