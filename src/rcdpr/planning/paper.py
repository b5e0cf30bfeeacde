"""The paper planner: Steps VII-X as published (paper §3.7-3.10), a DAG shortest path."""

from __future__ import annotations

import time

import numpy as np

from rcdpr.deadline import poll
from rcdpr.errors import PlanningError, setting
from rcdpr.planning import costs as C
from rcdpr.planning.graph import build_graph
from rcdpr.planning.result import Plan, _check_budget, _finish, _groups_of, _require_groups
from rcdpr.planning.selection import select_configurations
from rcdpr.planning.exact import SMALL_BUDGET
from rcdpr.planning.settings import DEFAULTS
from rcdpr.progress import Tracker

_STAGE = "paper planner"


def _dag_shortest(graph, w, use, L):
    """Shortest ``N0 -> Ne`` path on the topologically ordered DAG with budget layers.

    One pass over the arcs in source order (compiled :func:`rcdpr.planning._kernels.dag_push`;
    every arc into a node comes from a lower node, so a node is final before its arcs are
    relaxed), remembering the first arc attaining each ``(node, layer)`` minimum. ``use=None``
    means no arc uses budget.

    Returns (value per layer at Ne (L,), list of arcs of the best path at layer L - 1).
    """
    from rcdpr.planning._kernels import dag_push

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

    Returns (value per layer at Ne (L,), list of arcs of the best path at layer L - 1).
    """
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


def plan_paper(fmap, objective, configurations=None, selection=None, h1=DEFAULTS.h1,
               h2=DEFAULTS.h2, budget=None, budget_kind=DEFAULTS.budget_kind,
               should_cancel=None, progress=None) -> Plan:
    """Steps VII-X of the paper: shortest path on the reconfiguration graph.

    Parameters
    ----------
    fmap : FeasibilityMap
    objective : str or Objective
    configurations : ConfigurationSet-like, optional
        ``.exit_points(indices) -> (n, m, 3)``, ``.parameters(index) -> dict``; needed for
        ``mu1``, budgets and the exit-point changes of the steps.
    selection : Selection, optional
        Result of :func:`rcdpr.planning.selection.select_configurations` (computed when omitted).
    h1, h2 : thresholds of Step VII.
    budget : int, optional
        At most this many exit-point changes (``budget_kind="changes"``) or reconfigurations.
    should_cancel : callable () -> bool, optional
        Polled by the selection when it is computed here, and between the stages (graph,
        each shortest-path pass;
        :mod:`rcdpr.deadline`). Each stage is one vectorized or compiled pass over the graph
        and is not interrupted inside; the graph is bounded by the selection and the budget
        clamp.
    progress : rcdpr.progress.ProgressCallback, optional
        The selection's sub-steps when it is computed here, then stage ``"paper planner"``
        counting its parts (graph, arc weights, shortest-path passes).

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
    sel = selection if selection is not None else \
        select_configurations(fmap, h1, h2, should_cancel=should_cancel, progress=progress)
    t1 = time.perf_counter()
    if not sel.complete:
        from rcdpr.planning.coverage import NoPlanError, diagnose_coverage

        covered = sel.feasible[sel.filtered].any(axis=0)
        raise NoPlanError(diagnose_coverage(fmap, covered, sel.h1, sel.h2))
    groups = _groups_of(configurations, fmap.n_configs)
    _require_groups(groups, obj, budget)
    gc = sel.graph_configs
    C.check_metrics(fmap, gc, ("mu2", "mu3", "mu4"))
    poll(should_cancel, _STAGE)
    tracker = Tracker(progress, _STAGE, 3 + int(budget is not None and budget > SMALL_BUDGET),
                      "parts")
    tracker.report()
    graph = build_graph(sel.feasible[gc], gc)                          # Step VIII
    tracker.advance()
    poll(should_cancel, _STAGE)
    t2 = time.perf_counter()
    total, m1 = _arc_weights(obj, graph, fmap, groups, gc, budget)     # Step IX
    tracker.advance()
    use, L = _budget_layers(graph, total, m1, budget, budget_kind, should_cancel, tracker)
    t3 = time.perf_counter()
    poll(should_cancel, _STAGE)
    val, path = _dag_shortest(graph, total, use, L)                   # Step X
    tracker.finish()
    t4 = time.perf_counter()
    if path is None:
        raise _no_path(budget, budget_kind)
    assign = _assignment(graph, path, gc, fmap.n_points)
    tradeoff = [] if budget is None else _tradeoff(val, L)
    plan = _finish("paper", obj, assign, val[L - 1], fmap, groups, configurations,
                   budget=budget, budget_kind=budget_kind if budget is not None else None,
                   tradeoff=tradeoff, selection=sel.summary(), graph=graph.counts(),
                   meta={"time_selection_s": t1 - t0, "time_graph_s": t2 - t1,
                         "time_costs_s": t3 - t2, "time_search_s": t4 - t3,
                         "path_nodes": [graph.node_label(int(graph.arc_dst[a])) for a in path]})
    plan._graph = graph
    return plan


def _arc_weights(obj, graph, fmap, groups, gc, budget):
    """Arc weights of the objective (Step IX, eqs. 17-24) ``(total (n_arcs,), m1)``: ``m1`` is
    the ``mu1`` weight of every arc (exit-point changes, None unless ``mu1`` or a budget needs
    it); a lexicographic ``mu1`` first scales the second criterion by ``eps`` so that its whole
    path total stays below one change. Built in place (36 M arcs on the outer case: no extra
    temporaries).
    """
    sw = C.switch_matrix(groups[gc]) if groups is not None else None
    n_p = fmap.n_points
    m1 = C.arc_cost("mu1", graph, fmap, sw) if "mu1" in obj.terms or budget is not None \
        else None
    if obj.kind == "lex":
        sec = C.arc_cost(obj.terms[1], graph, fmap, sw)
        top = float(sec.max()) * n_p
        eps = 0.5 / top if top > 0 else 0.0
        sec *= eps
        return np.add(sec, m1, out=sec), m1              # = m1 + eps sec, in place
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
    return total, m1


def _budget_layers(graph, total, m1, budget, budget_kind, should_cancel, tracker):
    """``(use, L)``: budget units of every arc (None without a budget) and the number of
    budget layers ``L`` of the search (1 without a budget).
    """
    if budget is None:
        return None, 1
    # budget units per arc: at most m (cables) -> int8 (the search kernel takes any int)
    it = np.int8 if m1.max(initial=0) < 127 else np.intp
    use = m1.astype(it) if budget_kind == "changes" else (m1 > 0).astype(it)
    L = budget + 1
    if budget > SMALL_BUDGET:
        # a budget the unbudgeted best path fits in is the unbudgeted problem (its value
        # is a lower bound and attained): clamp it to that path's use (D1:
        # --budget 1e20 asked for 1e20 layers)
        poll(should_cancel, _STAGE)
        _, free = _dag_shortest(graph, total, None, 1)
        if free is not None:
            L = min(budget, int(use[np.asarray(free, dtype=np.intp)].sum(dtype=np.int64))) + 1
        tracker.advance()
    return use, L


def _no_path(budget, budget_kind) -> PlanningError:
    """The error when the search finds no path from ``N0`` to ``Ne``."""
    if budget is not None:
        return PlanningError(f"no plan within the budget of {budget} {budget_kind}")
    return PlanningError("the reconfiguration graph has no path "
                         "from N0 to Ne: the covering configurations never overlap where one "
                         f"would have to hand over to the next (Corollary 2); try "
                         f"{setting('planner', 'exact')} (it may hand over at any common "
                         "point and use every filtered configuration), or lower the Step VII "
                         f"thresholds {setting('h1')} / {setting('h2')}")


def _assignment(graph, path, gc, n_p):
    """The configuration (global index) of every path point along the arcs of ``path``."""
    assign = np.full(n_p, -1, dtype=np.intp)
    for a in path:
        k = graph.arc_config[a]
        if k >= 0:
            assign[graph.arc_start[a]: graph.arc_stop[a]] = gc[k]
    assert (assign >= 0).all()
    return assign


def _tradeoff(val, L) -> list:
    """Best value for every budget layer that improves on the smaller budgets."""
    tradeoff = []
    for b in range(L):
        if np.isfinite(val[b]) and (b == 0 or val[b] < val[b - 1] or not tradeoff):
            tradeoff.append({"budget": b, "objective_value": float(val[b])})
    return tradeoff
