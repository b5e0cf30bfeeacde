"""Analysis of the reconfiguration planning of a map, as in the paper's case study (§4.2-4.4).

Step VII over a grid of thresholds, the existence of an admissible plan (Corollary 2), the
thresholds chosen for the bundled cases, the paper and exact planners for every criterion
(Table 2), the trade-off against a budget of reconfigurations, and the single configurations
covering the inner path (Table 3). ``bench/reproduce_section4.py`` runs it on the bundled
cases and :mod:`casestudy.page` writes the results as ``docs/results.md``.
"""

from __future__ import annotations

import time

import numpy as np

from rcdpr.errors import PlanningError
from rcdpr.planning.costs import COST_NAMES
from rcdpr.planning import plan_exact, plan_paper
from rcdpr.planning.graph import build_graph
from rcdpr.planning.selection import clean_map, point_ranges, select_configurations
from rcdpr.planning.settings import DEFAULTS

__all__ = ["PAPER_THRESHOLDS", "GRID_H1", "GRID_H1_DEEP", "GRID_H2", "first_blocked_point",
           "threshold_grid", "choose_thresholds", "paper_graph_check", "outer_results",
           "inner_results", "costs_row", "criterion_value"]

#: The paper's Step VII thresholds (h1, h2) of §4.2.1 — the planning defaults are defined as them.
PAPER_THRESHOLDS = (DEFAULTS.h1, DEFAULTS.h2)
GRID_H1 = (20, 15, 12, 10, 8)
GRID_H1_DEEP = (6, 5, 4, 3, 2)
GRID_H2 = (0.25, 0.2, 0.15, 0.1, 0.05)
TRADEOFF_EXTRA = 5
BUDGET_TIME_LIMIT_S = 60.0


def first_blocked_point(feasible):
    """First path point an admissible plan cannot reach, or None if a plan exists.

    A plan assigns to every point a configuration feasible there and may switch from ``C_j``
    to ``C_k`` at point ``P_i`` only if both are feasible at ``P_i`` (Corollary 2; this is the
    admissibility of :func:`rcdpr.planning.exact_dp`). The set ``R_i`` of configurations some
    admissible partial plan can occupy at ``P_i`` obeys ``R_0 = F_0`` and
    ``R_i = F_i`` if ``R_{i-1} & F_i`` is not empty (switch at ``P_i``), else empty.

    Parameters
    ----------
    feasible : array_like of bool, shape (n_configs, n_points)

    Returns
    -------
    int or None
        0-based index of the first point with ``R_i`` empty.
    """
    f = np.asarray(feasible, dtype=bool)
    if f.shape[1] == 0:
        return None
    if not f[:, 0].any():
        return 0
    # R_{i-1} is F_{i-1} whenever it is not empty, so the chain breaks at the first point i
    # where no configuration is feasible at both P_{i-1} and P_i.
    link = (f[:, :-1] & f[:, 1:]).any(axis=0)
    bad = np.flatnonzero(~link)
    return int(bad[0]) + 1 if bad.size else None


def threshold_grid(fmap, h1s, h2s):
    """Cheap Step VII(a-b) over a grid: ``n_C'``, cover of the path, plan existence.

    Returns a list of dicts with ``h1, h2, n_filtered, covered, uncovered (ranges),
    blocked_at`` (see :func:`first_blocked_point`).
    """
    f = np.asarray(fmap.feasible, dtype=bool)
    n_p = f.shape[1]
    out = []
    for h1 in h1s:
        cleaned = clean_map(f, h1)
        counts = cleaned.sum(axis=1)
        for h2 in h2s:
            keep = counts >= h2 * n_p - 1e-9 * max(n_p, 1)   # as select_configurations
            sub = cleaned[keep]
            union = sub.any(axis=0)
            out.append({"h1": h1, "h2": h2, "n_filtered": int(keep.sum()),
                        "covered": bool(union.all()), "uncovered": point_ranges(~union),
                        "blocked_at": first_blocked_point(sub)})
    return out


def choose_thresholds(grid):
    """Largest ``h1``, then largest ``h2``, whose selection covers the path and admits a plan."""
    ok = [g for g in grid if g["covered"] and g["blocked_at"] is None]
    if not ok:
        return None
    best = max(ok, key=lambda g: (g["h1"], g["h2"]))
    return best["h1"], best["h2"]


def _timed(fn, *a, **kw):
    t = time.perf_counter()
    r = fn(*a, **kw)
    return r, time.perf_counter() - t


def costs_row(plan, seconds) -> dict:
    """One table row of a plan: mu1..mu5 (mu3 in mm), n_r, steps, time [s], configurations."""
    c = plan.costs
    return {"mu1": c["mu1"], "mu2": c["mu2"], "mu3_mm": c["mu3"] * 1e3, "mu4": c["mu4"],
            "mu5": c["mu5"], "mu5_paper": c["mu5_paper"], "n_r": c["n_reconfigurations"],
            "n_steps": len(plan.steps), "seconds": seconds, "objective_value": plan.objective_value,
            "configs": list(dict.fromkeys(s.config for s in plan.steps))}


def criterion_value(row, mu) -> float:
    """The value of criterion ``mu`` in a :func:`costs_row` row (mu3 in mm)."""
    return {"mu1": row["mu1"], "mu2": row["mu2"], "mu3": row["mu3_mm"], "mu4": row["mu4"],
            "mu5": row["mu5"]}[mu]


def paper_graph_check(fmap, h1, h2):
    """Step VII + VIII at ``(h1, h2)``: selection summary, graph counts and ``N0 -> Ne`` path or not."""
    sel, t_sel = _timed(select_configurations, fmap, h1, h2)
    res = {"h1": h1, "h2": h2, "selection": sel.summary(), "t_selection": t_sel}
    if not sel.complete:
        res["path"] = None
        return res, sel
    gc = sel.graph_configs
    graph, t_graph = _timed(build_graph, sel.feasible[gc], gc)
    res["graph"] = graph.counts()
    res["t_graph"] = t_graph
    res["blocked_at"] = first_blocked_point(sel.feasible[gc])
    try:
        plan_paper(fmap, "mu3", selection=sel)
        res["path"] = True
    except PlanningError:
        res["path"] = False
    return res, sel


def outer_results(fmap, configurations, grid_h1=GRID_H1, grid_h2=GRID_H2,
                  tradeoff_mus=("mu2", "mu4"),
                  tradeoff_extra=TRADEOFF_EXTRA, budget_time_limit=BUDGET_TIME_LIMIT_S, log=print):
    """Everything of §4.2 for one map (see the module docstring). Returns a dict."""
    R = {"n_configs": fmap.n_configs, "n_points": fmap.n_points,
         "feasible_fraction": float(np.mean(fmap.feasible))}
    R["grid"] = threshold_grid(fmap, grid_h1, grid_h2)
    chosen = choose_thresholds(R["grid"])
    R["chosen"] = chosen
    log(f"thresholds: paper {PAPER_THRESHOLDS}, chosen {chosen}")
    # paper-graph path existence for every covered grid pair
    R["graph_checks"] = []
    for g in R["grid"]:
        if g["covered"]:
            chk, _ = paper_graph_check(fmap, g["h1"], g["h2"])
            g["paper_path"] = chk["path"]
            g["t_selection"] = chk["t_selection"]
            R["graph_checks"].append(chk)
    # Step VII at the paper's thresholds
    sel_p, t_p = _timed(select_configurations, fmap, *PAPER_THRESHOLDS)
    R["paper_thresholds"] = {"selection": sel_p.summary(), "t_selection": t_p}
    gcp = sel_p.graph_configs
    gp, tg = _timed(build_graph, sel_p.feasible[gcp], gcp)
    R["paper_thresholds"].update(graph=gp.counts(), t_graph=tg)
    if chosen is None:
        R["plans"] = None
        return R
    h1, h2 = chosen
    sel, t_sel = _timed(select_configurations, fmap, h1, h2)
    gc = sel.graph_configs
    graph, t_graph = _timed(build_graph, sel.feasible[gc], gc)
    R["selection"] = sel.summary()
    R["n_dominant_classes"] = len(sel.classes)
    R["t_selection"] = t_sel
    R["graph"] = graph.counts()
    R["t_graph"] = t_graph
    R["graph_blocked_at"] = first_blocked_point(sel.feasible[gc])
    R["covers"] = [[int(c) for c in cov] for cov in sel.covers[:5]]
    R["cover_runs"] = {int(c): point_ranges(sel.feasible[c]) for c in sel.cover_configs}
    R["cover_params"] = {int(c): configurations.parameters(int(c)) for c in sel.cover_configs}
    plans = {"paper": {}, "exact": {}}
    objects = {"paper": {}, "exact": {}}
    for mu in COST_NAMES:
        t = time.perf_counter()
        try:
            p, t = _timed(plan_paper, fmap, mu, configurations, selection=sel)
            plans["paper"][mu] = costs_row(p, t) | {"t_graph": p.meta["time_graph_s"],
                                                     "t_costs": p.meta["time_costs_s"],
                                                     "t_search": p.meta["time_search_s"]}
            objects["paper"][mu] = p
        except PlanningError as e:     # Steps VIII-X ran; the search found no N0 -> Ne path
            plans["paper"][mu] = {"error": str(e), "seconds": time.perf_counter() - t}
        p, t = _timed(plan_exact, fmap, mu, configurations, selection=sel)
        plans["exact"][mu] = costs_row(p, t) | {"t_search": p.meta["time_search_s"],
                                                 "n_states": p.meta["n_states"]}
        objects["exact"][mu] = p
        log(f"  {mu}: exact mu1={p.costs['mu1']} n_r={p.costs['n_reconfigurations']} ({t:.1f} s)")
    R["plans"] = plans
    R["plan_objects"] = objects
    # trade-off: budget of R reconfigurations (exact planner)
    ub = objects["exact"]["mu1"].costs["n_reconfigurations"]
    R["tradeoff"] = {}
    for mu in tradeoff_mus:
        p0, t0 = _timed(plan_exact, fmap, mu, configurations, selection=sel, budget=ub,
                        budget_kind="reconfigurations", tradeoff_extra=0)
        r_min = p0.tradeoff[0]["budget"]
        rows, note = [], None
        for r in range(r_min, r_min + tradeoff_extra + 1):
            p, t = _timed(plan_exact, fmap, mu, configurations, selection=sel, budget=r,
                          budget_kind="reconfigurations", tradeoff_extra=0)
            rows.append({"R": r} | costs_row(p, t))
            if t > budget_time_limit and r < r_min + tradeoff_extra:
                note = f"stopped after R = {r}: one budget run took {t:.0f} s"
                break
        R["tradeoff"][mu] = {"r_min": r_min, "rows": rows, "note": note,
                             "probe_budget": ub, "probe_seconds": t0,
                             "unbudgeted": plans["exact"][mu]}
        log(f"  trade-off {mu}: R_min = {r_min}, {len(rows)} budgets")
    R["_selection"] = sel
    return R


def inner_results(fmap, configurations, grid_h1=GRID_H1, grid_h2=GRID_H2):
    """§4.3 on one map: single configurations covering the path (Table 3), else fallback."""
    R = {"n_configs": fmap.n_configs, "n_points": fmap.n_points,
         "feasible_fraction": float(np.mean(fmap.feasible)),
         "raw_full": int(np.asarray(fmap.feasible).all(axis=1).sum())}
    sel, t = _timed(select_configurations, fmap, *PAPER_THRESHOLDS)
    R["selection"] = sel.summary()
    R["t_selection"] = t
    n_p = fmap.n_points
    pts = np.arange(n_p)
    cover = sel.feasible[sel.dominant].sum(axis=1)
    alone = sel.dominant[cover == n_p]
    R["alone"] = [int(c) for c in alone]
    order = np.argsort(-cover, kind="stable")[:6]
    rows = []
    for i in order:
        c = int(sel.dominant[i])
        f = sel.feasible[c]
        s = np.asarray(fmap.capacity_margin, float)[c, f]
        d = np.asarray(fmap.position_error, float)[c, f]
        x = np.asarray(fmap.tension_norm, float)[c, f]
        rows.append({"config": c, "params": configurations.parameters(c),
                     "coverage": float(f.mean()), "runs": point_ranges(f),
                     "mu2": float(s.mean()), "mu3_um": float(d.mean()) * 1e6,
                     "mu4": float(x.mean()), "mu5": float(x.std())})
    R["best_single"] = rows
    R["best_per_mu"] = {}
    if len(alone):
        a = alone
        for mu, arr, sign in (("mu2", fmap.capacity_margin, -1), ("mu3", fmap.position_error, 1),
                              ("mu4", fmap.tension_norm, 1)):
            v = np.asarray(arr, float)[a][:, pts].mean(axis=1)
            R["best_per_mu"][mu] = int(a[np.argmin(sign * v)])
        v = np.asarray(fmap.tension_norm, float)[a].std(axis=1)
        R["best_per_mu"]["mu5"] = int(a[np.argmin(v)])
    R["alone_costs"] = {}
    for c in set(R["best_per_mu"].values()):
        x = np.asarray(fmap.tension_norm, float)[c]
        R["alone_costs"][c] = {
            "params": configurations.parameters(c),
            "mu2": float(np.asarray(fmap.capacity_margin, float)[c].mean()),
            "mu3_um": float(np.asarray(fmap.position_error, float)[c].mean()) * 1e6,
            "mu4": float(x.mean()), "mu5": float(x.std())}
    R["grid"] = threshold_grid(fmap, grid_h1, grid_h2)
    chosen = choose_thresholds(R["grid"])
    R["chosen"] = chosen
    if chosen is not None:
        sel2 = select_configurations(fmap, *chosen)
        R["selection_chosen"] = sel2.summary()
        R["plans"] = {}
        for mu in COST_NAMES:
            p, t = _timed(plan_exact, fmap, mu, configurations, selection=sel2)
            R["plans"][mu] = costs_row(p, t)
    return R
