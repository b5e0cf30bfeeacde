"""The exact planner beyond the paper: a dynamic program over (path point, configuration)."""

from __future__ import annotations

import time

import numpy as np

from rcdpr import admission
from rcdpr.deadline import poll
from rcdpr.errors import PlanningError, ProblemError, setting
from rcdpr.mapping.fmap import take_rows
from rcdpr.planning import costs as C
from rcdpr.planning.result import (
    _NO_HANDOVER,
    Plan,
    _check_budget,
    _finish,
    _groups_of,
    _require_groups,
)
from rcdpr.planning.selection import select_configurations
from rcdpr.planning.settings import DEFAULTS
from rcdpr.planning.switch import SwitchStructure
from rcdpr.progress import Tracker

#: memory for the stored DP rows of :func:`_dp_solve` [bytes]; beyond it, checkpoints
MAX_DP_BYTES = 256 * 2**20


#: budgets up to this are solved as given; above it, first the unbudgeted plan (see
#: :func:`plan_exact`)
SMALL_BUDGET = 64

#: DP cell updates (configurations x budget layers x switch subsets x path points) between two
#: polls of ``should_cancel`` in :func:`_dp_solve` (about 10-50 ms of the compiled kernel)
POLL_WORK = 20_000_000
_STAGE = "exact planner"


def _dp_rows_polled(R, k, p0, args, should_cancel, tracker=None):
    """``dp_rows(R[:k], p0, *args)`` in blocks of path points, polling ``should_cancel`` and
    advancing ``tracker`` by the rows computed between blocks (``dp_rows`` fills ``R[1:]``
    from ``R[0]``, so a block starting at row ``a`` is ``dp_rows(R[a:b], p0 + a)``: the same
    values).
    """
    from rcdpr.planning._kernels import dp_rows

    if should_cancel is None and (tracker is None or tracker.callback is None):
        dp_rows(R[:k], p0, *args)
        return
    _, n, L = R.shape
    n_s = args[2].shape[1]                                   # glab_t (n, n_S)
    block = max(2, int(POLL_WORK // max(1, n * L * max(n_s, 1))) + 1)
    for a in range(0, max(k - 1, 1), block - 1):
        poll(should_cancel, _STAGE)
        b = min(a + block, k)
        dp_rows(R[a:b], p0 + a, *args)
        if tracker is not None:
            tracker.advance(max(b - a - 1, 0))


def useful_budget(n_points: int, m: int, kind: str) -> int:
    """The largest budget any plan can use: ``n_P - 1`` switches, each changing at most the
    ``m`` exit points (``kind = "changes"``, eq. 17) or counting 1 (``"reconfigurations"``).

    A larger budget constrains nothing: it is the unbudgeted problem, so the exact planner
    clamps it to this (``--budget 1000000`` made the DP allocate 10^6 budget
    layers). The plan still reports the budget asked for; ``meta["budget_clamped_to"]`` the
    one solved.
    """
    switches = max(int(n_points) - 1, 0)
    return switches * int(m) if kind == "changes" else switches


def budget_used(groups, assignment, kind: str) -> int:
    """Budget units a plan uses: exit-point changes (cables whose exit-point group differs,
    eq. 17) or reconfigurations (points where any differs). ``groups`` (n, m) of the local
    configurations, ``assignment`` (n_P,) local indices.
    """
    g = np.asarray(groups)[np.asarray(assignment)]
    diff = g[1:] != g[:-1]
    return int(diff.sum() if kind == "changes" else diff.any(axis=1).sum())


def _kind_code(kind):
    return 0 if kind is None else (1 if kind == "changes" else 2)


def _dp_solve(cost, feasible, structure: SwitchStructure, lam: float, L: int, kind, targets,
              max_bytes: int | None = None, should_cancel=None, progress=None,
              stage: str = _STAGE):
    """Forward DP (compiled :func:`rcdpr.planning._kernels.dp_rows`) and backtracking of the
    best plan of every layer in ``targets`` in one pass.

    The rows ``(n, L)`` of all points are kept when they fit in ``max_bytes``; otherwise only
    every ``K``-th row is kept (checkpoints) and the rows in between are recomputed segment by
    segment during backtracking (twice the forward work, ``O(K L n)`` memory).
    ``should_cancel`` is polled and ``progress`` reported (stage ``stage``, DP rows computed,
    the recomputation of the backtracking included) between blocks of path points
    (:data:`POLL_WORK`).

    Returns
    -------
    final : ndarray of float, shape (L,)
        Best value with at most ``b`` budget units.
    assignments : dict int -> ndarray of int, shape (n_points,)
        Best plan (local indices) of every finite target layer.
    """
    from rcdpr.planning._kernels import dp_backtrack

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
    # the rows kept plus one checkpoint row per segment: refuse before allocating
    need = row_bytes * (min(K, n_p) + (len(seg_starts) if len(seg_starts) > 1 else 0))
    admission.check_memory("budget" if L > 1 else "h2", need,
                           f"the exact planner ({n:,} configurations x {n_p:,} points x {L:,} "
                           "budget layers)", f"use a smaller {setting('budget')}, or higher "
                           f"{setting('h1')} / {setting('h2')} (fewer configurations)")
    R = np.empty((min(K, n_p), n, L))
    args = (cst, f, glab_t, n_groups, pen, use, gpen, guse)
    R[0] = cst[:, 0][:, None]
    ckpt = []
    R_last = R[0]                                            # row before the next segment
    # rows to compute: the forward pass, and again all segments but the last when backtracking
    recompute = sum(min(K, n_p - p0) - 1 for p0 in seg_starts[:-1]) if len(seg_starts) > 1 \
        else 0
    tracker = Tracker(progress, stage, max(n_p - 1, 0) + recompute, "DP rows (path points)")
    tracker.report()
    for p0 in seg_starts:
        k = min(K, n_p - p0)
        if p0:
            R[0] = R_last
        ckpt.append(R[0].copy() if len(seg_starts) > 1 else None)
        _dp_rows_polled(R, k, p0, args, should_cancel, tracker)
        R_last = R[k - 1].copy() if len(seg_starts) > 1 else R[k - 1]
    final_row = (R_last if n_p > 1 else R[0]).T.copy()      # (L, n)
    final = final_row.min(axis=1)
    tg = [int(t) for t in targets if np.isfinite(final[int(t)])]
    out = {}
    if not tg:
        tracker.finish()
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
            _dp_rows_polled(R, k, p0, args, should_cancel, tracker)
        dp_backtrack(R[:k], p0, cst, f, groups, float(lam), code, sc, sb, A)
    tracker.finish()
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

    The forward pass is the compiled kernel :func:`rcdpr.planning._kernels.dp_rows` over all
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


def plan_exact(fmap, objective, configurations=None, selection=None, h1=DEFAULTS.h1,
               h2=DEFAULTS.h2, budget=None, budget_kind=DEFAULTS.budget_kind,
               tradeoff_extra: int = 3, mu5_grid: int = 33, should_cancel=None,
               progress=None) -> Plan:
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
    should_cancel : callable () -> bool, optional
        Polled inside the DP between blocks of path points, between its passes, and by the
        selection when it is computed here (:mod:`rcdpr.deadline`).
    progress : rcdpr.progress.ProgressCallback, optional
        The selection's sub-steps when it is computed here, then each DP pass (stages
        ``"exact planner: unbudgeted pass"`` and ``"exact planner: budget DP (L layers)"``,
        DP rows), or for ``mu5`` the reference search (``"exact planner: mu5 search"``,
        references solved; the total grows with the refinements).

    Returns
    -------
    Plan
    """
    obj = objective if isinstance(objective, C.Objective) else C.parse_objective(objective)
    budget, budget_kind = _check_budget(budget, budget_kind)
    if "mu5" in obj.terms and obj.kind != "single":
        raise ProblemError("cost", "the exact planner optimizes mu5 (a standard deviation, not "
                           f"additive) only on its own; use {setting('planner', 'paper')} for "
                           "combinations")
    t0 = time.perf_counter()
    sel = selection if selection is not None else \
        select_configurations(fmap, h1, h2, should_cancel=should_cancel, progress=progress)
    t1 = time.perf_counter()
    fc, f = _covering_states(fmap, sel)
    groups = _groups_of(configurations, fmap.n_configs)
    st = _switch_structure(groups, fc, obj, budget)
    C.check_metrics(fmap, fc, ("mu2", "mu3", "mu4"))
    t2 = time.perf_counter()
    meta = {}
    if obj.primary == "mu5":
        value, a_loc, vals = _solve_mu5(fmap, fc, f, st, budget, budget_kind, mu5_grid, meta,
                                        should_cancel, progress)
        plans = None
    else:
        cost, lam = _point_costs(obj, fmap, fc, f)
        value, a_loc, vals, plans = _solve_additive(cost, lam, f, st, budget, budget_kind,
                                                    tradeoff_extra, meta, should_cancel,
                                                    progress)
    t3 = time.perf_counter()
    tradeoff = []
    if budget is not None and obj.primary != "mu5":
        tradeoff = _tradeoff(fmap, fc, f, obj, vals, plans, groups)
    meta.update({"time_selection_s": t1 - t0, "time_setup_s": t2 - t1, "time_search_s": t3 - t2,
                 "n_states": int(len(fc)), "n_switch_subsets": st.n_subsets})
    return _finish("exact", obj, fc[a_loc], value, fmap, groups, configurations, budget=budget,
                   budget_kind=budget_kind if budget is not None else None, tradeoff=tradeoff,
                   selection=sel.summary(), meta=meta)


def _covering_states(fmap, sel):
    """The DP's states: the filtered configurations ``fc`` (global indices) and their
    feasibility ``f`` (len(fc), n_P); :class:`NoPlanError` if they leave a point uncovered.
    """
    fc = sel.filtered
    f = sel.feasible[fc]
    cover = f.any(axis=0) if len(fc) else np.zeros(fmap.n_points, bool)
    if not cover.all():
        from rcdpr.planning.coverage import NoPlanError, diagnose_coverage

        raise NoPlanError(diagnose_coverage(fmap, cover, sel.h1, sel.h2))
    return fc, f


def _switch_structure(groups, fc, obj, budget) -> SwitchStructure:
    """Which cables a switch between two states moves (eq. 17), from the exit-point groups;
    without exit points every switch counts 1 (allowed only when neither ``mu1`` nor a budget
    is asked for).
    """
    _require_groups(groups, obj, budget)
    if groups is None:
        return SwitchStructure(np.arange(len(fc))[:, None])
    return SwitchStructure(groups[fc])


def _solve_mu5(fmap, fc, f, st, budget, budget_kind, mu5_grid, meta, should_cancel, progress):
    """``mu5`` (standard deviation of the tension norm): the parametric search over references
    ``r`` of :func:`plan_exact`; returns ``(value, local assignment, DP values)`` and records
    the variance gap bound in ``meta``.
    """
    n_p = fmap.n_points
    x = np.asarray(take_rows(fmap.tension_norm, fc), float)
    lo, hi = float(x[f].min()), float(x[f].max())
    refs = list(np.linspace(lo, hi, max(2, mu5_grid)))
    b_mu5 = None if budget is None else min(budget, useful_budget(n_p, st.m, budget_kind))
    best = (np.inf, None, None)
    tried = set()
    search = Tracker(progress, f"{_STAGE}: mu5 search", len(refs), "references")
    search.report()
    while refs:
        search.update(len(tried), len(tried) + len(refs))
        r = refs.pop(0)
        if r in tried:
            continue
        tried.add(r)
        L5 = 1 if b_mu5 is None else b_mu5 + 1
        vals, a5 = _dp_solve(np.where(f, (x - r) ** 2, 0.0) / n_p, f, st, 0.0, L5,
                             None if b_mu5 is None else budget_kind, [L5 - 1],
                             should_cancel=should_cancel)
        a = a5.get(L5 - 1)
        if a is None:
            raise PlanningError(_NO_HANDOVER if budget is None else
                                f"no plan within the budget of {budget} {budget_kind}")
        xa = x[a, np.arange(n_p)]
        if xa.std() < best[0] - 1e-15:
            best = (float(xa.std()), a, vals)
            refs.append(float(xa.mean()))           # refinement at the plan's own mean
    search.finish()
    d = (hi - lo) / (max(2, mu5_grid) - 1)
    meta["mu5_variance_gap_bound"] = d * d / 4
    value, a_loc, vals = best
    return float(value), a_loc, vals


def _point_costs(obj, fmap, fc, f):
    """The additive objective as ``(cost per state and point (len(fc), n_P), lam)``: ``lam``
    weighs one exit-point change (``mu1``); a lexicographic ``mu1`` first scales the second
    criterion by ``eps`` so that its whole path total stays below one change.
    """
    n_p = fmap.n_points
    lam = 0.0
    if obj.kind == "lex":
        sec = C.point_cost(fmap, fc, f, obj.terms[1])
        top = float(sec.max()) * n_p
        eps = 0.5 / top if top > 0 else 0.0
        return eps * sec, 1.0
    cost = np.zeros(f.shape)
    for name, wt in zip(obj.terms, obj.weights):
        if name == "mu1":
            lam = float(wt)
        elif wt:
            cost += wt * C.point_cost(fmap, fc, f, name)
    return cost, lam


def _solve_additive(cost, lam, f, st, budget, budget_kind, tradeoff_extra, meta, should_cancel,
                    progress):
    """One DP pass over every budget layer ``0 .. B`` (the plan and its trade-off curve);
    returns ``(value, local assignment, values per layer, plans per layer)``.

    A budget above :data:`SMALL_BUDGET` is first clamped to what the unbudgeted plan uses
    (recorded as ``meta["budget_clamped_to"]``).
    """
    n_p = f.shape[1]
    b_eff = budget
    if budget is not None:
        b_eff = min(budget, useful_budget(n_p, st.m, budget_kind))
        if b_eff > SMALL_BUDGET:          # the unbudgeted plan's own use bounds it further
            _, free = _dp_solve(cost, f, st, lam, 1, None, (0,),
                                should_cancel=should_cancel, progress=progress,
                                stage=f"{_STAGE}: unbudgeted pass")
            if 0 not in free:
                raise PlanningError(_NO_HANDOVER)
            b_eff = min(b_eff, budget_used(st.groups, free[0], budget_kind))
        if b_eff < budget:
            meta["budget_clamped_to"] = int(b_eff)
    B = b_eff
    if budget is not None and tradeoff_extra:
        B = min(b_eff + int(tradeoff_extra), useful_budget(n_p, st.m, budget_kind))
    L = 1 if B is None else B + 1
    vals, plans = _dp_solve(cost, f, st, lam, L, None if B is None else budget_kind,
                            range(L), should_cancel=should_cancel, progress=progress,
                            stage=f"{_STAGE}: budget DP ({L:,} layers)" if B is not None
                            else f"{_STAGE}: DP")
    if budget is not None and not np.isfinite(vals[b_eff]):
        raise PlanningError(f"no plan within the budget of {budget} {budget_kind}; "
                            f"the minimum is {_min_budget(vals)}")
    if budget is None and 0 not in plans:
        raise PlanningError(_NO_HANDOVER)
    a_loc = plans[b_eff if budget is not None else 0]
    value = float(vals[b_eff] if budget is not None else vals[0])
    return value, a_loc, vals, plans


def _tradeoff(fmap, fc, f, obj, vals, plans, groups) -> list:
    """Best value and costs of the best plan for every feasible budget layer (the trade-off
    curve of a budgeted plan), in the criterion's own units for a single objective.
    """
    tradeoff = []
    s_max = float(np.asarray(take_rows(fmap.capacity_margin, fc), float)[f].max())
    for b in range(len(vals)):
        if np.isfinite(vals[b]):
            t = {"budget": b, "objective_value": float(vals[b])}
            if obj.kind == "single":                # back in the criterion's own units
                t[obj.primary] = s_max - float(vals[b]) if obj.primary == "mu2" else \
                    float(vals[b])
            t["costs"] = C.plan_costs(fmap, fc[plans[b]], groups)
            tradeoff.append(t)
    return tradeoff


def _min_budget(vals):
    ok = np.flatnonzero(np.isfinite(vals))
    return int(ok[0]) if len(ok) else f"more than {len(vals) - 1}"
