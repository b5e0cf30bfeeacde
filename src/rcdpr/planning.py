"""Step X: the optimal reconfiguration plan (paper §3.10), and an exact planner beyond the paper.

Two planners share the objectives of :mod:`rcdpr.costs`:

``paper``
    Steps VII-X as published: selection (:mod:`rcdpr.selection`), the graph of Definitions 5-7
    over the configurations of the minimum covers (:mod:`rcdpr.graph`), arc costs (eqs. 17-24)
    and the shortest path ``N0 -> Ne``. The graph is a DAG whose node order is topological, so
    the shortest path is a dynamic program over the nodes in that order — exact, linear in the
    arcs, and unlike Dijkstra it also handles the budget-augmented states.

``exact``
    A dynamic program over (path point, configuration) states using *every* filtered
    configuration, that may reconfigure at any point where both configurations are feasible
    (the condition of Corollary 2). No arc list is built: the transition
    ``min_{c'} V(c') + lam * sw(c', c)`` (``sw`` = exit-point changes, eq. 17) is computed
    exactly from per-cable exit-point groups (see :class:`SwitchStructure`). Budgets on the
    number of exit-point changes or of reconfigurations augment the state by the budget used.

Both return a :class:`Plan`. Every plan assigns one configuration to every path point, is
feasible at every point of the cleaned map, and switches only at points where both
configurations are feasible.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from itertools import combinations

import numpy as np

from rcdpr import costs as C
from rcdpr.errors import PlanningError, ProblemError
from rcdpr.graph import build_graph
from rcdpr.selection import point_ranges, select_configurations

BUDGET_KINDS = ("changes", "reconfigurations")


# ------------------------------------------------------------------------------ switch costs
class SwitchStructure:
    """Exact ``min_{c'} [W(c') + lam * sw(c', c)]`` for all ``c`` without an ``n x n`` matrix.

    ``sw(c', c) = m - s(c', c)`` where ``s`` counts the cables whose exit point is the same.
    For a subset ``S`` of cables let ``A_S(c) = min { W(c') : c' has the exit points of c on
    every cable of S }`` (a group-by minimum). Then

        min_{c'} W(c') + lam sw(c', c) = min_S A_S(c) + lam (m - |S|)

    exactly: the true shared set ``S*`` of the minimizer appears among the subsets, and every
    term is an upper bound of the true cost of its own minimizer (it shares at least ``S``).
    ``S = {}`` is the global minimum; ``S = all`` includes staying in ``c``. Subsets whose
    partition of the configurations equals the one of a larger subset are dropped (dominated),
    as are subsets whose groups are all singletons. The group minima of all subsets are one
    ``numpy.minimum.reduceat`` over a precomputed concatenated order.

    Parameters
    ----------
    groups : array_like of int, shape (n, m)
        Exit-point group of each configuration and cable (:func:`rcdpr.costs.exit_point_groups`).
    """

    def __init__(self, groups):
        g = np.asarray(groups, dtype=np.intp)
        self.groups = g
        n, m = g.shape
        self.n, self.m = n, m
        seen = {}
        memo = {(): np.zeros(n, np.int64)}

        def labels(S):
            # canonical partition labels (numbered by first occurrence) of the rows g[:, S],
            # built from those of S[:-1] with 1-D uniques (no row-wise unique per subset)
            if S not in memo:
                prev = labels(S[:-1])
                col = g[:, S[-1]].astype(np.int64)
                code = prev * (int(col.max()) + 1) + col
                _, first, inv = np.unique(code, return_index=True, return_inverse=True)
                rank = np.empty(len(first), np.int64)
                rank[np.argsort(first, kind="stable")] = np.arange(len(first))
                memo[S] = rank[inv.reshape(-1)]
            return memo[S]

        for size in range(m, 0, -1):                      # larger subsets first
            for S in combinations(range(m), size):
                lab = labels(S) if n else np.zeros(0, np.int64)
                n_groups = int(lab.max()) + 1 if n else 0
                if n_groups == n and size < m:
                    continue                              # only singletons: dominated by S=all
                key = lab.tobytes()
                if key in seen:
                    continue                              # same partition as a larger subset
                seen[key] = (size, lab, n_groups)
        self.sizes = np.array([v[0] for v in seen.values()], dtype=np.intp)
        labs = [v[1] for v in seen.values()]
        orders, starts, glabs, off = [], [], [], 0
        for i, lab in enumerate(labs):
            o = np.argsort(lab, kind="stable")
            sl = lab[o]
            st = np.flatnonzero(np.r_[True, sl[1:] != sl[:-1]]) if n else np.zeros(0, np.intp)
            orders.append(o)
            starts.append(st + i * n)
            glabs.append(lab + off)
            off += len(st)
        self.order = np.concatenate(orders) if orders else np.zeros(0, np.intp)
        self.starts = np.concatenate(starts) if starts else np.zeros(0, np.intp)
        self.glab = np.stack(glabs) if glabs else np.zeros((0, n), np.intp)

    @property
    def n_subsets(self) -> int:
        return len(self.sizes)

    def transition(self, W, lam: float, kind: str | None = None) -> np.ndarray:
        """Best predecessor value of every configuration, per budget layer.

        Parameters
        ----------
        W : ndarray of float, shape (L, n)
            Value of each predecessor state per budget layer (``inf`` = not allowed). Layer
            ``b`` holds the best value using *at most* ``b`` budget units.
        lam : float
            Weight of one exit-point change.
        kind : {None, "changes", "reconfigurations"}
            What a switch consumes from the budget (``None``: no budget, ``L`` must be 1).

        Returns
        -------
        ndarray of float, shape (L, n)
            ``out[b, c] = min_{c', b'} W[b', c'] + lam * sw(c', c)`` over ``b' + use <= b``.
        """
        L = W.shape[0]
        m = self.m
        vals = W[:, self.order]
        mins = np.minimum.reduceat(vals, self.starts, axis=1) if self.starts.size else \
            np.zeros((L, 0))
        A = mins[:, self.glab]                             # (L, n_S, n)
        A += (lam * (m - self.sizes)).astype(float)[None, :, None]
        out = np.full(W.shape, np.inf)
        gmin = W.min(axis=1) + lam * m                     # S = {}: any predecessor
        if kind is None:
            out = A.min(axis=1) if A.shape[1] else out
            return np.minimum(out, gmin[:, None])
        use = (m - self.sizes) if kind == "changes" else (self.sizes < m).astype(np.intp)
        for u in np.unique(use):
            sel = use == u
            mu = A[:, sel].min(axis=1)
            if u < L:
                out[u:] = np.minimum(out[u:], mu[: L - u])
        u0 = m if kind == "changes" else 1
        if u0 < L:
            out[u0:] = np.minimum(out[u0:], gmin[: L - u0, None])
        return out


_THRESHOLD_HINT = ("lower the Step VII thresholds (e.g. --h1 10 --h2 0.05; the paper's "
                   "defaults are h1 = 20, h2 = 0.25)")
_NO_HANDOVER = ("no admissible plan: somewhere along the path no two usable configurations are "
                "feasible at a common point where one could hand over to the next (Corollary 2); "
                + _THRESHOLD_HINT)


def transition_dense(W, switch, lam: float, kind: str | None = None) -> np.ndarray:
    """Reference of :meth:`SwitchStructure.transition` with the dense ``(n, n)`` switch matrix
    (plain numpy, ``O(L^2 n^2)``); used by the tests."""
    L, n = W.shape
    sw = np.asarray(switch)
    out = np.full((L, n), np.inf)
    if kind is None:
        use = np.zeros_like(sw)
    elif kind == "changes":
        use = sw
    else:
        use = (sw > 0).astype(np.intp)
    for b in range(L):
        for bp in range(b + 1):
            ok = use == (b - bp)
            cand = np.where(ok, W[bp][:, None] + lam * sw, np.inf)   # (c', c)
            out[b] = np.minimum(out[b], cand.min(axis=0))
        if b:
            out[b] = np.minimum(out[b], out[b - 1])
    return out


# ------------------------------------------------------------------------------------ plans
@dataclass
class Plan:
    """A reconfiguration plan.

    Attributes
    ----------
    planner : {"paper", "exact"}
    objective : str
        The objective as given (``mu1``, ``lex:mu1,mu2``, ...).
    assignment : ndarray of int, shape (n_points,)
        Global configuration index used at every path point.
    steps : list of dict
        Ordered steps: ``first``/``last`` point (inclusive, 0-based), ``config`` (global index),
        ``parameters`` (design parameters), ``changes`` (list of ``{cable, from, to}`` exit-point
        moves needed to *enter* the step; empty for the first step).
    costs : dict
        ``mu1`` .. ``mu5`` of the plan (Table 2; see :func:`rcdpr.costs.plan_costs`),
        ``mu5_paper``, ``n_reconfigurations``, ``n_switches``.
    objective_value : float
        Value of the scalarized objective the planner minimized.
    budget, budget_kind : the budget constraint, if any.
    tradeoff : list of dict
        Best objective and costs for each budget from the minimum feasible one (exact planner).
    selection, graph : dict
        Summaries of Step VII and of the graph (paper planner).
    meta : dict
        Timings and bounds.
    """

    planner: str
    objective: str
    assignment: np.ndarray
    steps: list
    costs: dict
    objective_value: float
    budget: int | None = None
    budget_kind: str | None = None
    tradeoff: list = field(default_factory=list)
    selection: dict = field(default_factory=dict)
    graph: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)

    @property
    def n_points(self) -> int:
        return len(self.assignment)

    def to_dict(self) -> dict:
        return {"planner": self.planner, "objective": self.objective,
                "budget": self.budget, "budget_kind": self.budget_kind,
                "objective_value": self.objective_value, "costs": self.costs,
                "n_points": self.n_points, "steps": self.steps,
                "assignment": [int(a) for a in self.assignment], "tradeoff": self.tradeoff,
                "selection": self.selection, "graph": self.graph, "meta": self.meta}


def _check_budget(budget, kind):
    if budget is not None:
        if isinstance(budget, bool) or not isinstance(budget, (int, np.integer)) or budget < 0:
            raise ProblemError("budget", f"must be an integer >= 0, got {budget!r}")
        budget = int(budget)
    if kind not in BUDGET_KINDS:
        raise ProblemError("budget_kind", f"must be one of {BUDGET_KINDS}, got {kind!r}")
    return budget, kind


def _groups_of(configurations, n_configs):
    if configurations is None:
        return None
    ep = np.asarray(configurations.exit_points(np.arange(n_configs)), dtype=float)
    if ep.shape[0] != n_configs:
        raise ProblemError("configurations", f"has {ep.shape[0]} configurations, the map "
                           f"{n_configs}")
    return C.exit_point_groups(ep)


def make_steps(assignment, configurations=None, atol: float = 1e-9) -> list:
    """Ordered plan steps from a per-point assignment (see :class:`Plan`)."""
    segs = C.segments(assignment)
    steps = []
    ep = None
    if configurations is not None:
        ep = np.asarray(configurations.exit_points(np.array([s[0] for s in segs])), float)
    for n, (c, s, e) in enumerate(segs):
        step = {"first": s, "last": e, "config": c, "parameters": None, "changes": None}
        if configurations is not None:
            step["parameters"] = {k: float(v) for k, v in configurations.parameters(c).items()}
            ch = []
            if n:
                moved = np.flatnonzero(np.abs(ep[n] - ep[n - 1]).max(axis=1) > atol)
                ch = [{"cable": int(l), "from": ep[n - 1, l].tolist(), "to": ep[n, l].tolist()}
                      for l in moved]
            step["changes"] = ch
        steps.append(step)
    return steps


def _finish(planner, objective, assignment, value, fmap, groups, configurations, **kw) -> Plan:
    costs = C.plan_costs(fmap, assignment, groups)
    costs["mu5_paper"] = C.mu5_paper(fmap, assignment)
    return Plan(planner=planner, objective=objective.text, assignment=np.asarray(assignment),
                steps=make_steps(assignment, configurations), costs=costs,
                objective_value=float(value), **kw)


def _needs_mu1(objective, budget):
    return "mu1" in objective.terms or budget is not None


# ------------------------------------------------------------------------------ paper planner
def _dag_shortest(graph, w, use, L):
    """Shortest ``N0 -> Ne`` path on the topologically ordered DAG with budget layers.

    One pass over the arcs in source order (compiled :func:`rcdpr._planning_kernels.dag_push`;
    every arc into a node comes from a lower node, so a node is final before its arcs are
    relaxed), remembering the first arc attaining each ``(node, layer)`` minimum. ``use=None``
    means no arc uses budget.

    Returns (value per layer at Ne (L,), list of arcs of the best path at layer L - 1)."""
    from rcdpr._planning_kernels import dag_push

    n = graph.n_nodes
    src, dst = graph.arc_src, graph.arc_dst
    if len(src) > 1 and (src[1:] < src[:-1]).any():     # not from build_graph: sort
        o = np.argsort(src, kind="stable")
    else:
        o = None
    pick = (lambda x: x) if o is None else (lambda x: x[o])
    V = np.full((n, L), np.inf)
    P = np.full((n, L), -1, dtype=np.int64)
    c64 = np.ascontiguousarray                           # no copy when already int64 / float
    has_use = use is not None
    uu = np.asarray(use) if has_use else np.zeros(0, np.int64)
    if has_use and not np.issubdtype(uu.dtype, np.integer):
        uu = uu.astype(np.int64)
    dag_push(n, c64(pick(src), dtype=np.int64), c64(pick(dst), dtype=np.int64),
             c64(pick(np.asarray(w)), dtype=float), c64(pick(uu)) if has_use else uu, has_use,
             L, V, P)
    node, b, path = n - 1, L - 1, []
    if not np.isfinite(V[node, b]):
        return V[n - 1], None
    while node != 0:
        a = int(P[node, b])
        a = a if o is None else int(o[a])
        path.append(a)
        node, b = int(src[a]), b - (int(uu[a]) if has_use else 0)
    return V[n - 1], path[::-1]


def _dag_shortest_reference(graph, w, use, L):
    """Plain-numpy reference of :func:`_dag_shortest` (pull over levels): shortest
    ``N0 -> Ne`` path on the topologically ordered DAG with budget layers.

    Returns (value per layer at Ne (L,), list of arcs of the best path at layer L - 1)."""
    n = graph.n_nodes
    V = np.full((n, L), np.inf)
    V[0] = 0.0
    o = np.argsort(graph.arc_dst, kind="stable")
    src, dst, ww, uu = graph.arc_src[o], graph.arc_dst[o], w[o], use[o]
    bl = np.arange(L)[None, :]
    # levels: nodes by index are topological; group arcs by the level (point key) of dst
    key = 2 * graph.node_point + (graph.node_kind == 3) + 2 * (graph.node_kind == 4)
    akey = key[dst]
    cut = np.flatnonzero(np.r_[True, akey[1:] != akey[:-1], True])
    for a, b in zip(cut[:-1], cut[1:]):                  # <= 2 n_P + 3 levels
        s, d, wl, ul = src[a:b], dst[a:b], ww[a:b], uu[a:b]
        idx = bl - ul[:, None]
        vals = V[s[:, None], np.maximum(idx, 0)] + wl[:, None]
        vals[idx < 0] = np.inf
        np.minimum.at(V, (np.broadcast_to(d[:, None], vals.shape), np.broadcast_to(bl, vals.shape)),
                      vals)
    indptr = np.searchsorted(dst, np.arange(n + 1))
    node, b, path = n - 1, L - 1, []
    if not np.isfinite(V[node, b]):
        return V[n - 1], None
    while node != 0:
        r = np.arange(indptr[node], indptr[node + 1])
        bp = b - uu[r]
        cand = np.where(bp >= 0, V[src[r], np.maximum(bp, 0)] + ww[r], np.inf)
        i = int(np.argmin(cand))
        path.append(int(o[r[i]]))
        node, b = int(src[r[i]]), int(bp[i])
    return V[n - 1], path[::-1]


def plan_paper(fmap, objective, configurations=None, selection=None, h1=20, h2=0.25,
               budget=None, budget_kind="changes") -> Plan:
    """Steps VII-X of the paper: shortest path on the reconfiguration graph.

    Parameters
    ----------
    fmap : FeasibilityMap
    objective : str or Objective
    configurations : ConfigurationSet-like, optional
        ``.exit_points(indices) -> (n, m, 3)``, ``.parameters(index) -> dict``; needed for
        ``mu1``, budgets and the exit-point changes of the steps.
    selection : Selection, optional
        Result of :func:`rcdpr.selection.select_configurations` (computed when omitted).
    h1, h2 : thresholds of Step VII.
    budget : int, optional
        At most this many exit-point changes (``budget_kind="changes"``) or reconfigurations.

    Returns
    -------
    Plan

    Raises
    ------
    PlanningError
        The path is not covered, or no plan fits the budget.
    """
    obj = objective if isinstance(objective, C.Objective) else C.parse_objective(objective)
    budget, budget_kind = _check_budget(budget, budget_kind)
    t0 = time.perf_counter()
    sel = selection if selection is not None else select_configurations(fmap, h1, h2)
    t1 = time.perf_counter()
    if not sel.complete:
        raise PlanningError("no combination of configurations covers the path; uncovered "
                            f"points (0-based, inclusive): {sel.uncovered}; {_THRESHOLD_HINT}")
    groups = _groups_of(configurations, fmap.n_configs)
    if groups is None and _needs_mu1(obj, budget):
        raise ProblemError("configurations", "mu1 and budgets need the exit points of the "
                           "configurations (give the case or a map with exit_points)")
    gc = sel.graph_configs
    C.check_metrics(fmap, gc, ("mu2", "mu3", "mu4"))
    graph = build_graph(sel.feasible[gc], gc)
    t2 = time.perf_counter()
    sw = C.switch_matrix(groups[gc]) if groups is not None else None
    n_p = fmap.n_points
    # arc weights built in place (36 M arcs on the outer case: no extra temporaries)
    m1 = C.arc_cost("mu1", graph, fmap, sw) if "mu1" in obj.terms or budget is not None \
        else None
    if obj.kind == "lex":
        sec = C.arc_cost(obj.terms[1], graph, fmap, sw)
        top = float(sec.max()) * n_p
        eps = 0.5 / top if top > 0 else 0.0
        sec *= eps
        total = np.add(sec, m1, out=sec)                 # = m1 + eps sec, in place
    else:
        total = None
        for name, wt in zip(obj.terms, obj.weights):
            if wt:
                x = (m1 if budget is None else m1.copy()) if name == "mu1" else \
                    C.arc_cost(name, graph, fmap, sw)
                if wt != 1:
                    x *= wt
                total = x if total is None else np.add(total, x, out=total)
        if total is None:
            total = np.zeros(graph.n_arcs)
    use = None
    L = 1
    if budget is not None:
        # budget units per arc: at most m (cables) -> int8 (the search kernel takes any int)
        it = np.int8 if m1.max(initial=0) < 127 else np.intp
        use = m1.astype(it) if budget_kind == "changes" else (m1 > 0).astype(it)
        L = budget + 1
    t3 = time.perf_counter()
    val, path = _dag_shortest(graph, total, use, L)
    t4 = time.perf_counter()
    if path is None:
        raise PlanningError(f"no plan within the budget of {budget} {budget_kind}"
                            if budget is not None else "the reconfiguration graph has no path "
                            "from N0 to Ne: the covering configurations never overlap where one "
                            "would have to hand over to the next (Corollary 2); try --planner "
                            "exact (it may hand over at any common point and use every filtered "
                            "configuration), or lower the Step VII thresholds --h1 / --h2")
    assign = np.full(n_p, -1, dtype=np.intp)
    for a in path:
        k = graph.arc_config[a]
        if k >= 0:
            assign[graph.arc_start[a]: graph.arc_stop[a]] = gc[k]
    assert (assign >= 0).all()
    tradeoff = []
    if budget is not None:
        for b in range(L):
            if np.isfinite(val[b]) and (b == 0 or val[b] < val[b - 1] or not tradeoff):
                tradeoff.append({"budget": b, "objective_value": float(val[b])})
    plan = _finish("paper", obj, assign, val[L - 1], fmap, groups, configurations,
                   budget=budget, budget_kind=budget_kind if budget is not None else None,
                   tradeoff=tradeoff, selection=sel.summary(), graph=graph.counts(),
                   meta={"time_selection_s": t1 - t0, "time_graph_s": t2 - t1,
                         "time_costs_s": t3 - t2, "time_search_s": t4 - t3,
                         "path_nodes": [graph.node_label(int(graph.arc_dst[a])) for a in path]})
    plan._graph = graph
    return plan


# ------------------------------------------------------------------------------ exact planner
#: memory for the stored DP rows of :func:`_dp_solve` [bytes]; beyond it, checkpoints
MAX_DP_BYTES = 256 * 2**20


def _kind_code(kind):
    return 0 if kind is None else (1 if kind == "changes" else 2)


def _dp_solve(cost, feasible, structure: SwitchStructure, lam: float, L: int, kind, targets,
              max_bytes: int | None = None):
    """Forward DP (compiled :func:`rcdpr._planning_kernels.dp_rows`) and backtracking of the
    best plan of every layer in ``targets`` in one pass.

    The rows ``(n, L)`` of all points are kept when they fit in ``max_bytes``; otherwise only
    every ``K``-th row is kept (checkpoints) and the rows in between are recomputed segment by
    segment during backtracking (twice the forward work, ``O(K L n)`` memory).

    Returns
    -------
    final : ndarray of float, shape (L,)
        Best value with at most ``b`` budget units.
    assignments : dict int -> ndarray of int, shape (n_points,)
        Best plan (local indices) of every finite target layer.
    """
    from rcdpr._planning_kernels import dp_backtrack, dp_rows

    f = np.ascontiguousarray(feasible, dtype=bool)
    n, n_p = f.shape
    cst = np.ascontiguousarray(np.where(f, cost, np.inf), dtype=float)
    st = structure
    m = st.m
    glab_t = np.ascontiguousarray(st.glab.T, dtype=np.int64)
    n_groups = max(1, int(st.starts.size))
    pen = (lam * (m - st.sizes)).astype(float)
    code = _kind_code(kind)
    if code == 0:
        use = np.zeros(st.n_subsets, np.int64)
        guse = 0
    elif code == 1:
        use = (m - st.sizes).astype(np.int64)
        guse = m
    else:
        use = (st.sizes < m).astype(np.int64)
        guse = 1
    gpen = float(lam * m)
    # a subset never beats S = {} (the global minimum) when it uses as much budget and costs
    # as much (lam = 0 and budget in reconfigurations: every S except "all cables")
    keep = ~((use >= guse) & (pen >= gpen))
    glab_t = np.ascontiguousarray(glab_t[:, keep])
    pen, use = np.ascontiguousarray(pen[keep]), np.ascontiguousarray(use[keep])
    groups = np.ascontiguousarray(st.groups, dtype=np.int64)
    row_bytes = 8 * L * max(n, 1)
    budget_bytes = MAX_DP_BYTES if max_bytes is None else max_bytes
    K = n_p if n_p * row_bytes <= budget_bytes else max(2, budget_bytes // row_bytes)
    # segment j covers the points p_j .. p_j + K - 1 with p_j = j (K - 1) (one shared point)
    seg_starts = list(range(0, max(n_p - 1, 1), max(K - 1, 1)))
    R = np.empty((min(K, n_p), n, L))
    R[0] = cst[:, 0][:, None]
    ckpt = []
    for p0 in seg_starts:
        k = min(K, n_p - p0)
        if p0:
            R[0] = R_last
        ckpt.append(R[0].copy() if len(seg_starts) > 1 else None)
        dp_rows(R[:k], p0, cst, f, glab_t, n_groups, pen, use, gpen, guse)
        R_last = R[k - 1].copy() if len(seg_starts) > 1 else R[k - 1]
    final_row = (R_last if n_p > 1 else R[0]).T.copy()      # (L, n)
    final = final_row.min(axis=1)
    tg = [int(t) for t in targets if np.isfinite(final[int(t)])]
    out = {}
    if not tg:
        return final, out
    A = np.empty((len(tg), n_p), dtype=np.int64)
    sc = np.array([int(np.argmin(final_row[t])) for t in tg], dtype=np.int64)
    sb = np.array(tg, dtype=np.int64)
    A[:, n_p - 1] = sc
    for j in range(len(seg_starts) - 1, -1, -1):
        p0 = seg_starts[j]
        k = min(K, n_p - p0)
        if len(seg_starts) > 1 and j < len(seg_starts) - 1:   # the last one is still in R
            R[0] = ckpt[j]
            dp_rows(R[:k], p0, cst, f, glab_t, n_groups, pen, use, gpen, guse)
        dp_backtrack(R[:k], p0, cst, f, groups, float(lam), code, sc, sb, A)
    for i, t in enumerate(tg):
        out[t] = A[i].astype(np.intp)
    return final, out


def exact_dp(cost, feasible, structure: SwitchStructure, lam: float, budget=None,
             budget_kind="changes"):
    """Exact DP over (point, configuration[, budget used]) states.

    A plan assigns a configuration ``a_q`` to every point ``q``; it is admissible when
    ``F[a_q, q]`` for all ``q`` and, at every switch ``a_{q-1} != a_q``, also ``F[a_{q-1}, q]``
    (both feasible at the reconfiguration point, Corollary 2). Its value is
    ``sum_q cost[a_q, q] + lam * sum_q sw(a_{q-1}, a_q)`` (eqs. 17-23 per point).

    The forward pass is the compiled kernel :func:`rcdpr._planning_kernels.dp_rows` over all
    ``L`` budget layers at once; :func:`exact_dp_reference` is the plain-numpy equivalent.

    Parameters
    ----------
    cost : ndarray of float, shape (n, n_points)
        Per-point weights (only read where feasible).
    feasible : ndarray of bool, shape (n, n_points)
    structure : SwitchStructure
        Built on the exit-point groups of the same ``n`` configurations.
    lam : float
        Weight of one exit-point change.
    budget : int, optional
        Maximum budget (``budget_kind`` units), ``None`` for none.

    Returns
    -------
    values : ndarray of float, shape (L,)
        Best value with at most ``b`` budget units (``L = budget + 1``, or 1).
    assignment : ndarray of int, shape (n_points,) or None
        Best plan of the last layer (local indices), None when infeasible.
    """
    L = 1 if budget is None else budget + 1
    kind = None if budget is None else budget_kind
    final, a = _dp_solve(cost, feasible, structure, lam, L, kind, [L - 1])
    return final, a.get(L - 1)


def exact_dp_reference(cost, feasible, structure: SwitchStructure, lam: float, budget=None,
                       budget_kind="changes"):
    """Plain-numpy reference of :func:`exact_dp` (used by the tests): the same admissible
    plans, values (eqs. 17-23 per point), parameters and returns, one point at a time.
    """
    f = np.asarray(feasible, bool)
    n, n_p = f.shape
    L = 1 if budget is None else budget + 1
    kind = None if budget is None else budget_kind
    cst = np.where(f, cost, np.inf)
    V = np.empty((n_p, L, n))
    V[0] = cst[:, 0][None, :]
    pen = np.where(f, 0.0, np.inf)
    for q in range(1, n_p):                      # over points; each step vectorized over states
        W = V[q - 1] + pen[:, q][None, :]        # predecessor must be feasible at q too
        V[q] = structure.transition(W, lam, kind) + cst[:, q][None, :]
    final = V[-1].min(axis=1)
    if not np.isfinite(final[-1]):
        return final, None
    g = structure.groups
    a = np.empty(n_p, dtype=np.intp)
    b = L - 1
    c = int(np.argmin(V[-1, b]))
    a[-1] = c
    for q in range(n_p - 1, 0, -1):              # backtrack by recomputation (no pointers)
        sw = (g != g[c]).sum(axis=1)
        if kind is None:
            use = np.zeros(n, np.intp)
        elif kind == "changes":
            use = sw
        else:
            use = (sw > 0).astype(np.intp)
        bp = b - use
        cand = np.where((bp >= 0) & f[:, q], V[q - 1, np.maximum(bp, 0), np.arange(n)] + lam * sw,
                        np.inf)
        best = cand.min()
        c_new = c if cand[c] <= best + 1e-12 * max(1.0, abs(best)) else int(np.argmin(cand))
        b = int(bp[c_new])
        c = c_new
        a[q - 1] = c
    return final, a


def plan_exact(fmap, objective, configurations=None, selection=None, h1=20, h2=0.25,
               budget=None, budget_kind="changes", tradeoff_extra: int = 3,
               mu5_grid: int = 33) -> Plan:
    """Exact planner over every filtered configuration (beyond the paper).

    Parameters
    ----------
    fmap, objective, configurations, selection, h1, h2, budget, budget_kind
        As :func:`plan_paper`.
    tradeoff_extra : int
        With a budget, also report the trade-off curve: the best value (and the costs of the
        best plan) for every budget from the minimum feasible one up to
        ``budget + tradeoff_extra``, all from the same DP pass as the plan.
    mu5_grid : int
        Grid size of the parametric search for ``mu5`` (true standard deviation): for a fixed
        reference ``r`` the objective ``sum (x - r)^2`` is additive; ``min_a var(a) =
        min_r min_a mean (x_a - r)^2``, so a grid of spacing ``d`` over the tension range finds
        a plan whose variance is within ``d^2 / 4`` of the optimum (then refined by re-solving
        at the plan's own mean until no improvement). The bound is in ``meta``.

    Returns
    -------
    Plan
    """
    obj = objective if isinstance(objective, C.Objective) else C.parse_objective(objective)
    budget, budget_kind = _check_budget(budget, budget_kind)
    if "mu5" in obj.terms and obj.kind != "single":
        raise ProblemError("cost", "the exact planner optimizes mu5 (a standard deviation, not "
                           "additive) only on its own; use --planner paper for combinations")
    t0 = time.perf_counter()
    sel = selection if selection is not None else select_configurations(fmap, h1, h2)
    t1 = time.perf_counter()
    fc = sel.filtered
    f = sel.feasible[fc]
    cover = f.any(axis=0) if len(fc) else np.zeros(fmap.n_points, bool)
    if not cover.all():
        raise PlanningError("no filtered configuration covers the points (0-based, inclusive) "
                            f"{point_ranges(~cover)}; {_THRESHOLD_HINT}")
    groups = _groups_of(configurations, fmap.n_configs)
    if groups is None:
        if _needs_mu1(obj, budget):
            raise ProblemError("configurations", "mu1 and budgets need the exit points of the "
                               "configurations (give the case or a map with exit_points)")
        g_loc = np.arange(len(fc))[:, None]             # every switch counts 1 (unused)
    else:
        g_loc = groups[fc]
    C.check_metrics(fmap, fc, ("mu2", "mu3", "mu4"))
    st = SwitchStructure(g_loc)
    t2 = time.perf_counter()
    n_p = fmap.n_points
    lam = 0.0
    meta = {}
    if obj.primary == "mu5":
        x = np.asarray(fmap.tension_norm, float)[fc]
        lo, hi = float(x[f].min()), float(x[f].max())
        refs = list(np.linspace(lo, hi, max(2, mu5_grid)))
        best = (np.inf, None, None)
        tried = set()
        while refs:
            r = refs.pop(0)
            if r in tried:
                continue
            tried.add(r)
            vals, a = exact_dp(np.where(f, (x - r) ** 2, 0.0) / n_p, f, st, 0.0, budget,
                               budget_kind)
            if a is None:
                raise PlanningError(_NO_HANDOVER if budget is None else
                                    f"no plan within the budget of {budget} {budget_kind}")
            xa = x[a, np.arange(n_p)]
            if xa.std() < best[0] - 1e-15:
                best = (float(xa.std()), a, vals)
                refs.append(float(xa.mean()))           # refinement at the plan's own mean
        d = (hi - lo) / (max(2, mu5_grid) - 1)
        meta["mu5_variance_gap_bound"] = d * d / 4
        value, a_loc, vals = best
        value = float(value)
    else:
        if obj.kind == "lex":
            sec = C.point_cost(fmap, fc, f, obj.terms[1])
            top = float(sec.max()) * n_p
            eps = 0.5 / top if top > 0 else 0.0
            cost, lam = eps * sec, 1.0
        else:
            cost = np.zeros(f.shape)
            for name, wt in zip(obj.terms, obj.weights):
                if name == "mu1":
                    lam = float(wt)
                elif wt:
                    cost += wt * C.point_cost(fmap, fc, f, name)
        B = budget
        if budget is not None and tradeoff_extra:
            B = budget + int(tradeoff_extra)
        L = 1 if B is None else B + 1
        # one DP pass: every budget layer 0..B, and the best plan of each (trade-off curve)
        vals, plans = _dp_solve(cost, f, st, lam, L, None if B is None else budget_kind,
                                range(L))
        if budget is not None and not np.isfinite(vals[budget]):
            raise PlanningError(f"no plan within the budget of {budget} {budget_kind}; "
                                f"the minimum is {_min_budget(vals)}")
        if budget is None and 0 not in plans:
            raise PlanningError(_NO_HANDOVER)
        a_loc = plans[budget if budget is not None else 0]
        value = float(vals[budget] if budget is not None else vals[0])
    t3 = time.perf_counter()
    assign = fc[a_loc]
    tradeoff = []
    if budget is not None and obj.primary != "mu5":
        s_max = float(np.asarray(fmap.capacity_margin, float)[fc][f].max())
        for b in range(len(vals)):
            if np.isfinite(vals[b]):
                t = {"budget": b, "objective_value": float(vals[b])}
                if obj.kind == "single":                # back in the criterion's own units
                    t[obj.primary] = s_max - float(vals[b]) if obj.primary == "mu2" else \
                        float(vals[b])
                t["costs"] = C.plan_costs(fmap, fc[plans[b]], groups)
                tradeoff.append(t)
    meta.update({"time_selection_s": t1 - t0, "time_setup_s": t2 - t1, "time_search_s": t3 - t2,
                 "n_states": int(len(fc)), "n_switch_subsets": st.n_subsets})
    return _finish("exact", obj, assign, value, fmap, groups, configurations, budget=budget,
                   budget_kind=budget_kind if budget is not None else None, tradeoff=tradeoff,
                   selection=sel.summary(), meta=meta)


def _min_budget(vals):
    ok = np.flatnonzero(np.isfinite(vals))
    return int(ok[0]) if len(ok) else f"more than {len(vals) - 1}"


def plan(problem_or_none, fmap, objective="mu1", planner="paper", budget=None, h1=20, h2=0.25,
         *, configurations=None, budget_kind="changes", selection=None, **kw) -> Plan:
    """Plan the reconfigurations of a feasibility map (contract of ``docs/contracts.md``).

    Parameters
    ----------
    problem_or_none : rcdpr.model.Problem or None
        Source of the configuration set (``problem.configurations()``) when
        ``configurations`` is not given.
    fmap : FeasibilityMap
    objective : str
        ``mu1`` .. ``mu5``, ``lex:mu1,muX`` or ``weighted:mu1=1,mu4=0.01``.
    planner : {"paper", "exact"}
    budget : int, optional
    h1, h2 : Step VII thresholds (defaults of §4.2.1).

    Returns
    -------
    Plan
    """
    if planner not in ("paper", "exact"):
        raise ProblemError("planner", f"must be 'paper' or 'exact', got {planner!r}")
    if configurations is None and problem_or_none is not None:
        configurations = problem_or_none.configurations()
    fn = plan_paper if planner == "paper" else plan_exact
    return fn(fmap, objective, configurations=configurations, selection=selection, h1=h1, h2=h2,
              budget=budget, budget_kind=budget_kind, **kw)
