"""Reproduce the case study of the paper (§4.2-4.4, Tables 2-4) on the bundled cases.

Regenerates, from ``tubular-outer`` and ``tubular-inner``, the numbers of Gagliardini et al.
2016 §4 next to the paper's and writes ``docs/results.md`` (markdown) plus
``docs/images/results-*.png``. Run from the repository root:

    scripts/rcdpr-env python bench/reproduce_section4.py

Options: ``--store DIR`` (persistent map store; default ``$RCDPR_CACHE`` or
``~/.cache/rcdpr/maps``, so a second run only loads the maps), ``--out FILE``, ``--images DIR``,
``--deep`` (also search the Step VII thresholds with ``h1 < 8``, where the cover enumeration of
Step VII(e) can take minutes per pair).

What is computed (outer case):

* the feasibility map (Step VI), its size, feasible fraction and time;
* a threshold grid ``h1 x h2``: ``n_C'``, whether the filtered configurations cover the path,
  whether *any* admissible plan exists (:func:`first_blocked_point`, Corollary 2), and for the
  covered pairs whether the paper's graph has an ``N0 -> Ne`` path;
* Step VII at the paper's thresholds ``h1 = 20, h2 = 0.25`` and at the chosen thresholds
  (:func:`choose_thresholds`: the largest ``h1``, then the largest ``h2``, of the grid for which
  the selection covers the path and an admissible plan exists);
* Step VIII graph counts, the paper planner and the exact planner for ``mu1 .. mu5``
  (Table 2), the improvement of the exact planner, and the trade-off of ``mu2`` and ``mu4``
  against a budget of ``R`` reconfigurations;
* timings of Steps VII, VIII(+IX) and X (Table 4).

Inner case: the dominant configurations that cover the whole path alone and the best of them
per criterion (Table 3); when none does, the best coverage and the exact planner's plan.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rcdpr.errors import PlanningError
from rcdpr.planning.graph import build_graph
from rcdpr.planning import plan_exact, plan_paper
from rcdpr.planning.selection import point_ranges, select_configurations

ROOT = Path(__file__).resolve().parents[1]
MUS = ("mu1", "mu2", "mu3", "mu4", "mu5")
PAPER_THRESHOLDS = (20, 0.25)
GRID_H1 = (20, 15, 12, 10, 8)
GRID_H1_DEEP = (6, 5, 4, 3, 2)
GRID_H2 = (0.25, 0.2, 0.15, 0.1, 0.05)
TRADEOFF_EXTRA = 5
BUDGET_TIME_LIMIT_S = 60.0

#: The paper's numbers (§4.2.1-4.2.2, Tables 2-4). mu3 in mm (Table 2), um (Table 3).
PAPER = {
    "n_configs": 14400, "n_points_outer": 450, "n_points_inner": 500,
    "h1": 20, "h2": 0.25, "n_filtered": 1186, "n_dominant": 76, "n_m": 3, "n_covers": 784,
    "n_cover_configs": 57, "n_nodes": 452, "n_arcs": 10752,
    "table2": {  # optimized criterion -> (mu1, mu2 [N], mu3 [mm], mu4 [N], mu5 [N])
        "mu1": (30, 234.8, 0.208, 578.1, 233.9),
        "mu2": (34, 281.3, 0.217, 615.0, 232.8),
        "mu3": (56, 260.4, 0.132, 751.2, 504.5),
        "mu4": (42, 238.9, 0.205, 542.3, 203.5),
        "mu5": (60, 135.0, 0.227, 561.8, 158.5),
    },
    # reconfigurations named in §4.2.3 (mu1: five, mu2: five, mu4: seven, mu5: ten)
    "n_reconfigurations": {"mu1": 5, "mu2": 5, "mu4": 7, "mu5": 10},
    "inner_n_configs": 810, "inner_n_dominant": 14,
    "table3": [  # (w1, w2, w3) -> (mu2 [N], mu3 [um], mu4 [N], mu5 [N])
        ((0.75, 2.0, 1.25), (526.31, 157, 841.99, 365.67)),
        ((0.75, 2.0, 0.25), (166.67, 331, 625.81, 205.69)),
    ],
    "time_s": {"step_vi": 142335.0, "step_vii": 10.61, "step_viii": 492.64, "step_x": 0.018},
    "machine": "Intel Core i7-3630QM @ 2.40 GHz, 8 GB RAM",
}


# ------------------------------------------------------------------------------ analysis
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
    blocked_at`` (see :func:`first_blocked_point`)."""
    from rcdpr.planning.selection import clean_map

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


def _costs_row(plan, seconds):
    c = plan.costs
    return {"mu1": c["mu1"], "mu2": c["mu2"], "mu3_mm": c["mu3"] * 1e3, "mu4": c["mu4"],
            "mu5": c["mu5"], "mu5_paper": c["mu5_paper"], "n_r": c["n_reconfigurations"],
            "n_steps": len(plan.steps), "seconds": seconds, "objective_value": plan.objective_value,
            "configs": list(dict.fromkeys(int(s["config"]) for s in plan.steps))}


def _value(row, mu):
    return {"mu1": row["mu1"], "mu2": row["mu2"], "mu3": row["mu3_mm"], "mu4": row["mu4"],
            "mu5": row["mu5"]}[mu]


def paper_graph_check(fmap, h1, h2):
    """Step VII + VIII at ``(h1, h2)``: selection summary, graph counts, ``N0 -> Ne`` path?"""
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
    for mu in MUS:
        t = time.perf_counter()
        try:
            p, t = _timed(plan_paper, fmap, mu, configurations, selection=sel)
            plans["paper"][mu] = _costs_row(p, t) | {"t_graph": p.meta["time_graph_s"],
                                                     "t_costs": p.meta["time_costs_s"],
                                                     "t_search": p.meta["time_search_s"]}
            objects["paper"][mu] = p
        except PlanningError as e:     # Steps VIII-X ran; the search found no N0 -> Ne path
            plans["paper"][mu] = {"error": str(e), "seconds": time.perf_counter() - t}
        p, t = _timed(plan_exact, fmap, mu, configurations, selection=sel)
        plans["exact"][mu] = _costs_row(p, t) | {"t_search": p.meta["time_search_s"],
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
            rows.append({"R": r} | _costs_row(p, t))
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
    R["grid"] = threshold_grid(fmap, grid_h1, grid_h2)
    chosen = choose_thresholds(R["grid"])
    R["chosen"] = chosen
    if chosen is not None:
        sel2 = select_configurations(fmap, *chosen)
        R["selection_chosen"] = sel2.summary()
        R["plans"] = {}
        for mu in MUS:
            p, t = _timed(plan_exact, fmap, mu, configurations, selection=sel2)
            R["plans"][mu] = _costs_row(p, t)
    return R


# ------------------------------------------------------------------------------ rendering
def _f(x, nd=1):
    if x is None:
        return "—"
    if isinstance(x, (int, np.integer)):
        return f"{int(x):,}"
    return f"{x:,.{nd}f}"


def _params(p):
    return ", ".join(f"{k} = {v:g}" for k, v in p.items())


def _ranges(r, limit=6):
    s = ", ".join(f"{a}–{b}" if a != b else f"{a}" for a, b in r[:limit])
    return s + (", …" if len(r) > limit else "") if r else "none"


def machine_info():
    cpu = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        import psutil
        ram = f"{psutil.virtual_memory().total / 2**30:.0f} GB RAM"
    except Exception:  # pragma: no cover - psutil is in the pinned stack
        ram = "RAM unknown"
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return {"cpu": cpu, "cores": usable, "ram": ram, "python": platform.python_version(),
            "numpy": np.__version__, "os": platform.platform(), "load": load}


def render(res) -> str:
    o, inn, m = res["outer"], res["inner"], res["machine"]
    P = PAPER
    L = []
    w = L.append
    w("# Reproducing §4 of the paper on the bundled cases")
    w("")
    w("Generated by `bench/reproduce_section4.py` — do not edit by hand. Regenerate with")
    w("")
    w("```")
    w(res["command"])
    w("```")
    w("")
    w(f"Run on {res['date']}: {m['cpu']}, {m['cores']} usable cores, {m['ram']}, "
      f"Python {m['python']}, numpy {m['numpy']} ({m['os']}); load average "
      f"{m['load']:.1f} at the start (the machine is shared). Whole script: "
      f"**{res['total_s']:.0f} s** (maps {'loaded from' if res['all_cached'] else 'computed into'} "
      f"the store `{res['store']}`).")
    w("")
    w("Indices are 0-based, as in the plan JSON and the PNG: configuration `j` is row `j` of "
      "the map (product order of the layout parameters), path point `i = 0` is the paper's "
      "`P_1`.")
    w("")
    w("> **The paper's numbers are a reference, not a target.** The paper does not give the "
      "tubular structure's geometry nor the Eulerian path point by point; both are "
      "reconstructed from the text and figures (`src/rcdpr/cases/README.md`, `docs/path.md`), "
      "and the pose-error thresholds (eqs. 8–9) are our assumption. Feasibility maps, and "
      "with them every count and cost below, depend on those choices. The structure of the "
      "results (which steps work, how the exact planner compares with the paper's) is what "
      "transfers; the absolute values do not.")
    w("")
    # ---------------------------------------------------------------- outer
    w("## Outer faces (`tubular-outer`, §4.2)")
    w("")
    w("### Feasibility map (Step VI)")
    w("")
    mo = res["map_outer"]
    w("| | ours | paper |")
    w("|---|---:|---:|")
    w(f"| configurations × path points | {o['n_configs']:,} × {o['n_points']} | "
      f"{P['n_configs']:,} × {P['n_points_outer']} |")
    w(f"| feasible poses `F = 1` | {100 * o['feasible_fraction']:.2f} % | not given |")
    w(f"| Step VI time | {mo['cold_s']:.1f} s cold ({mo['workers']} workers, metrics "
      f"`{mo['metrics']}`); {mo['this_run_s']:.1f} s in this run "
      f"({'store hit' if mo['cache_hit'] else 'computed'}) | "
      f"{P['time_s']['step_vi']:,.0f} s (39.5 h) |")
    w("")
    w("### Step VII thresholds")
    w("")
    w("`covered`: the filtered configurations (cleaned map, `p_j >= h2`) cover every path point. "
      "`plan exists`: some plan over them satisfies Corollary 2 (switching from `C_j` to `C_k` "
      "at `P_i` needs both feasible at `P_i`); otherwise the first point no plan can reach is "
      "given. `paper graph path`: the graph of Step VIII over the configurations of the "
      "minimum covers has an `N0 -> Ne` path.")
    w("")
    w("| h1 | h2 | n_C' | covered | plan exists | paper graph path | Step VII time [s] |")
    w("|---:|---:|---:|---|---|---|---:|")
    for g in o["grid"]:
        cov = "yes" if g["covered"] else f"no ({_ranges(g['uncovered'], 3)} uncovered)"
        pe = "yes" if g["blocked_at"] is None else f"no (blocked at i = {g['blocked_at']})"
        pp = {True: "yes", False: "no", None: "—"}[g.get("paper_path")]
        ts = _f(g.get("t_selection"), 2)
        w(f"| {g['h1']} | {g['h2']} | {g['n_filtered']:,} | {cov} | {pe} | {pp} | {ts} |")
    w("")
    ch = o["chosen"]
    any_path = any(g.get("paper_path") for g in o["grid"])
    if ch is None:
        w("No pair of the grid covers the path with an admissible plan.")
        return "\n".join(L) + "\n"
    w(f"**Chosen: h1 = {ch[0]}, h2 = {ch[1]}** — the largest `h1`, then the largest `h2`, of the "
      "grid for which the selection covers the path *and* a plan exists. With the paper's "
      "`h1 = 20, h2 = 0.25` the first and last points and the bottom legs of our reconstructed "
      "path are covered only by runs shorter than 20 points, which the cleaning (a) removes. "
      "A pair can cover the path and still admit no plan (e.g. `h1 = 10, h2 = 0.1`): two runs "
      "that meet end to end without a common point cannot hand over.")
    w("")
    w("### Step VII–VIII: selection and graph")
    w("")
    sp, s = o["paper_thresholds"]["selection"], o["selection"]
    gp, g = o["paper_thresholds"]["graph"], o["graph"]
    w(f"| | ours, h1 = 20, h2 = 0.25 | ours, h1 = {ch[0]}, h2 = {ch[1]} | paper (20, 0.25) |")
    w("|---|---:|---:|---:|")
    w(f"| filtered configurations n_C' | {sp['n_filtered']:,} | {s['n_filtered']:,} | "
      f"{P['n_filtered']:,} |")
    w(f"| dominant configurations n_d (classes of identical maps) | {sp['n_dominant']} "
      f"({sp['n_dominant_classes']}) | {s['n_dominant']} ({s['n_dominant_classes']}) | "
      f"{P['n_dominant']} |")
    w(f"| path covered by the dominant configurations | "
      f"{'yes' if sp['complete'] else 'no: ' + _ranges(sp['uncovered'], 4)} | "
      f"{'yes' if s['complete'] else 'no'} | yes |")
    w(f"| minimum number of configurations n_m | {sp['n_m']}"
      f"{'' if sp['complete'] else ' (of the coverable part)'} | {s['n_m']} | {P['n_m']} |")
    w(f"| covering combinations of n_m | {sp['n_covers']:,} | {s['n_covers']:,} | "
      f"{P['n_covers']:,} |")
    w(f"| configurations appearing in them (+ identical-map class members) | "
      f"{sp['n_cover_configs']} ({sp['n_graph_configs']}) | {s['n_cover_configs']} "
      f"({s['n_graph_configs']}) | {P['n_cover_configs']} |")
    w(f"| graph nodes / arcs (with N0, Ne) | {gp['n_nodes']:,} / {gp['n_arcs']:,} | "
      f"{g['n_nodes']:,} / {g['n_arcs']:,} | {P['n_nodes']:,} / {P['n_arcs']:,} |")
    w(f"| graph has an N0 → Ne path | no (path not covered) | "
      f"{'yes' if o['plans']['paper']['mu1'].get('error') is None else 'no'} | yes |")
    w("")
    if o["plans"]["paper"]["mu1"].get("error") is not None:
        ba = o["graph_blocked_at"]
        w(f"**Why the paper planner finds no plan (Corollary 2).** Step VII(e) keeps only the "
          f"configurations of the minimum covers ({s['n_covers']} cover(s) of "
          f"n_m = {s['n_m']}). A node `N_i,j,k` exists only where `C_j` and `C_k` are both "
          "feasible at `P_i`; the covers' runs below meet end to end, so at least one "
          "handover has no common point"
          + (f" — the first at i = {ba}" if ba is not None else "")
          + ". The covering configurations (first cover) and their cleaned runs:")
        w("")
        w("| configuration | design parameters | feasible runs (cleaned) |")
        w("|---|---|---|")
        for c, r in o["cover_runs"].items():
            w(f"| {c} | {_params(o['cover_params'][c])} | {_ranges(r)} |")
        w("")
        w(("In the grid above no pair gives the paper's graph an `N0 -> Ne` path"
           if not any_path else "The grid above shows which pairs do give the graph a path")
          + ("" if any_path else
           f" (searched: h1 in {sorted({x['h1'] for x in o['grid']}, reverse=True)}, h2 in "
           f"{sorted({x['h2'] for x in o['grid']}, reverse=True)}"
           + ("" if res["deep"] else "; `--deep` adds h1 = 6 … 2, where Step VII(e) can take "
                                    "minutes per pair") + ")")
          + ". A minimum cover needs each point covered once, not two configurations in "
          "common at every handover, and on our map the few runs that reach the path's ends "
          "and bottom legs meet end to end. The exact planner, which may use every filtered "
          "configuration, is not limited that way.")
        w("")
    # table 2
    w("### Optimal plans (Table 2)")
    w("")
    w(f"Thresholds h1 = {ch[0]}, h2 = {ch[1]}. `mu1` = exit-point changes (eq. 17), `mu2` = "
      "mean capacity margin (eq. 18, maximized), `mu3` = mean position error (eq. 22), `mu4` = "
      "mean tension norm (eq. 23), `mu5` = standard deviation of the tension norm over the "
      "path; `mu5 (24)` = the paper's eq. 24 summed over the plan's segments (what the paper "
      "planner minimizes and, we assume, what Table 2 lists). `n_r` = reconfigurations "
      "(switches that move at least one exit point). The optimized criterion is in bold.")
    w("")
    w("| planner | optimized | mu1 | mu2 [N] | mu3 [mm] | mu4 [N] | mu5 [N] | mu5 (24) [N] | "
      "n_r | time [s] |")
    w("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for mu in MUS:
        pt = P["table2"][mu]
        vals = list(pt[:3]) + [pt[3], None, pt[4]]
        cells = []
        for name, v, nd in zip(("mu1", "mu2", "mu3", "mu4", "mu5", "mu5p"), vals,
                               (0, 1, 3, 1, 1, 1)):
            t = "—" if v is None else (f"{v:,}" if nd == 0 else f"{v:,.{nd}f}")
            bold = name == mu or (mu == "mu5" and name == "mu5p")
            cells.append(f"**{t}**" if bold and v is not None else t)
        w(f"| paper (Table 2) | {mu} | " + " | ".join(cells)
          + f" | {P['n_reconfigurations'].get(mu, '—')} | 0.018 |")
        for pl in ("paper", "exact"):
            r = o["plans"][pl][mu]
            if "error" in r:
                w(f"| ours, paper planner | {mu} | no N0 → Ne path (Corollary 2) | | | | | | | |")
                continue
            vals = (r["mu1"], r["mu2"], r["mu3_mm"], r["mu4"], r["mu5"], r["mu5_paper"])
            cells = []
            for name, v, nd in zip(("mu1", "mu2", "mu3", "mu4", "mu5", "mu5p"), vals,
                                   (0, 1, 3, 1, 1, 1)):
                t = f"{v:,}" if nd == 0 else f"{v:,.{nd}f}"
                bold = name == mu or (pl == "paper" and mu == "mu5" and name == "mu5p")
                cells.append(f"**{t}**" if bold else t)
            w(f"| ours, {pl} planner | {mu} | " + " | ".join(cells)
              + f" | {r['n_r']} | {r['seconds']:.2f} |")
    w("")
    w("Improvement of the exact planner over the paper procedure (on the optimized criterion):")
    w("")
    w("| criterion | paper planner | exact planner | improvement |")
    w("|---|---:|---:|---|")
    for mu in MUS:
        e = o["plans"]["exact"][mu]
        p = o["plans"]["paper"][mu]
        unit = {"mu1": "", "mu2": " N", "mu3": " mm", "mu4": " N", "mu5": " N"}[mu]
        ev = _value(e, mu)
        es = f"{ev:,}" if mu == "mu1" else f"{ev:,.3f}{unit}"
        if "error" in p:
            w(f"| {mu} | no plan | {es} | the exact planner finds a plan where the paper's "
              "graph has none |")
        else:
            pv = _value(p, mu)
            imp = (ev - pv) / abs(pv) if mu == "mu2" else (pv - ev) / abs(pv) if pv else 0.0
            ps = f"{pv:,}" if mu == "mu1" else f"{pv:,.3f}{unit}"
            w(f"| {mu} | {ps} | {es} | {100 * imp:.1f} % |")
    w("")
    e1 = o["plans"]["exact"]
    w("Without a budget the exact planner reconfigures very often for `mu2 … mu5` "
      f"({', '.join(mu + ': ' + str(e1[mu]['n_r']) for mu in MUS[1:])} reconfigurations over "
      f"{o['n_points']} points): switching is free in the paper's costs `mu2 … mu5`, so the "
      "per-point best configuration wins wherever a handover is possible. A budget of `R` "
      "reconfigurations (`plan_exact(..., budget=R, budget_kind=\"reconfigurations\")`) gives "
      "the trade-off:")
    w("")
    for mu, tr in o["tradeoff"].items():
        unit = "N"
        w(f"**{mu}** (minimum feasible R = {tr['r_min']}; the probe run with budget "
          f"{tr['probe_budget']} took {tr['probe_seconds']:.1f} s"
          + (f"; {tr['note']}" if tr["note"] else "") + ")")
        w("")
        w(f"| R | {mu} [{unit}] | mu1 | n_r | mu2 [N] | mu3 [mm] | mu4 [N] | mu5 [N] | time [s] |")
        w("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        for r in tr["rows"] + [dict(tr["unbudgeted"], R="none")]:
            w(f"| {r['R']} | **{_value(r, mu):,.1f}** | {r['mu1']} | {r['n_r']} | "
              f"{r['mu2']:,.1f} | "
              f"{r['mu3_mm']:.3f} | {r['mu4']:,.1f} | {r['mu5']:,.1f} | {r['seconds']:.2f} |")
        w("")
    if res.get("image"):
        w("Plan of the exact planner for `mu1` (cleaned map of the configurations it uses; blue: "
          "the plan; red: reconfiguration points with the number of exit points moved):")
        w("")
        w(f"![mu1 plan]({res['image']})")
        w("")
    # timings
    w("### Computational time (Table 4)")
    w("")
    pe = o["plans"]["exact"]["mu1"]
    pp = o["plans"]["paper"]["mu1"]
    w("| step | ours | paper |")
    w("|---|---:|---:|")
    w(f"| Step VI (feasibility map, {o['n_configs']:,} × {o['n_points']}) | "
      f"{mo['cold_s']:.1f} s | "
      f"{P['time_s']['step_vi']:,.0f} s |")
    w(f"| Step VII (selection a–e), h1 = {ch[0]}, h2 = {ch[1]} | {o['t_selection']:.2f} s | "
      f"{P['time_s']['step_vii']} s |")
    w(f"| Step VII at h1 = 20, h2 = 0.25 | {o['paper_thresholds']['t_selection']:.2f} s | — |")
    if "error" in pp:
        w(f"| Step VIII (graph, {g['n_nodes']} nodes / {g['n_arcs']} arcs) | {o['t_graph']:.3f} s "
          f"| {P['time_s']['step_viii']} s |")
        w(f"| Steps VIII + IX + X (whole `plan_paper` call for mu1 with the selection given; "
          f"the search ends without an N0 → Ne path) | {pp['seconds']:.3f} s | "
          f"{P['time_s']['step_viii']} s + {P['time_s']['step_x']} s |")
    else:
        w(f"| Step VIII (graph) | {pp['t_graph']:.3f} s | {P['time_s']['step_viii']} s |")
        w(f"| Step IX (arc costs) | {pp['t_costs']:.3f} s | (in VIII) |")
        w(f"| Step X (shortest path) | {pp['t_search']:.4f} s | {P['time_s']['step_x']} s |")
    w(f"| exact planner, mu1 ({pe['n_states'] if 'n_states' in pe else '?'} states, search) | "
      f"{pe['t_search']:.2f} s | — |")
    w("")
    w(f"Paper: {P['machine']}. Ours: the machine above; the selection's cover enumeration "
      "(Step VII e) grows quickly for small `h1` (see the grid's times).")
    w("")
    # ---------------------------------------------------------------- inner
    w("## Inner faces (`tubular-inner`, §4.3)")
    w("")
    mi = res["map_inner"]
    si = inn["selection"]
    w("| | ours | paper |")
    w("|---|---:|---:|")
    w(f"| configurations × path points | {inn['n_configs']} × {inn['n_points']} | "
      f"{P['inner_n_configs']} × {P['n_points_inner']} |")
    w(f"| feasible poses | {100 * inn['feasible_fraction']:.2f} % | not given |")
    w(f"| Step VI time | {mi['cold_s']:.1f} s cold | not given |")
    w(f"| dominant configurations n_d (h1 = 20, h2 = 0.25) | {si['n_dominant']} "
      f"({si['n_dominant_classes']} classes) | {P['inner_n_dominant']} |")
    w(f"| dominant configurations covering the whole path alone | {len(inn['alone'])} | "
      f"{P['inner_n_dominant']} (all) |")
    w(f"| configurations feasible on the whole path, raw map | {inn['raw_full']} | — |")
    w("")
    w("Table 3 of the paper (one configuration, no reconfiguration):")
    w("")
    w("| configuration | mu2 [N] | mu3 [um] | mu4 [N] | mu5 [N] |")
    w("|---|---:|---:|---:|---:|")
    for (w1, w2, w3), (a, b, c, d) in P["table3"]:
        w(f"| paper: w1 = {w1} m, w2 = {w2} m, w3 = {w3} m | {a} | {b} | {c} | {d} |")
    if inn["alone"]:
        for mu, c in inn["best_per_mu"].items():
            w(f"| ours, best for {mu}: configuration {c} | | | | |")
    w("")
    if not inn["alone"]:
        w("In our reconstruction **no configuration covers the inner path alone**, not even in "
          f"the raw map ({inn['raw_full']} configurations are feasible at all "
          f"{inn['n_points']} points). The dominant configurations with the largest coverage "
          "(values averaged over their own feasible points only, so not comparable to "
          "Table 3):")
        w("")
        w("| configuration | design parameters | coverage | feasible runs | mu2 [N] | mu3 [um] | "
          "mu4 [N] | mu5 [N] |")
        w("|---|---|---:|---|---:|---:|---:|---:|")
        for r in inn["best_single"]:
            w(f"| {r['config']} | {_params(r['params'])} | {100 * r['coverage']:.1f} % | "
              f"{_ranges(r['runs'], 4)} | {r['mu2']:,.1f} | {r['mu3_um']:,.0f} | "
              f"{r['mu4']:,.1f} | {r['mu5']:,.1f} |")
        w("")
    if inn.get("chosen"):
        ci = inn["chosen"]
        w(f"With reconfigurations the inner path can be done: thresholds h1 = {ci[0]}, "
          f"h2 = {ci[1]} (same rule as the outer case), exact planner:")
        w("")
        w("| optimized | mu1 | n_r | mu2 [N] | mu3 [um] | mu4 [N] | mu5 [N] | time [s] |")
        w("|---|---:|---:|---:|---:|---:|---:|---:|")
        for mu, r in inn["plans"].items():
            w(f"| {mu} | {r['mu1']} | {r['n_r']} | {r['mu2']:,.1f} | {1e3 * r['mu3_mm']:,.0f} | "
              f"{r['mu4']:,.1f} | {r['mu5']:,.1f} | {r['seconds']:.2f} |")
        w("")
    else:
        w("No threshold pair of the grid admits a plan for the inner path.")
        w("")
    return "\n".join(L) + "\n"


# ------------------------------------------------------------------------------ main
def _map_info(fmap, seconds):
    meta = fmap.meta or {}
    return {"cache_hit": bool(meta.get("cache_hit")), "this_run_s": seconds,
            "cold_s": float(meta.get("seconds", seconds)), "workers": meta.get("workers"),
            "metrics": (meta.get("settings") or {}).get("metrics", "?")}


def _atomic_text(path: Path, text: str):
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def main(argv=None):
    from rcdpr.mapping.engine import compute_map
    from rcdpr.model import load_problem
    from rcdpr.plots.plot_plan import plot_plan
    from rcdpr.mapping.store import MapStore, default_root

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--store", default=None, help="map store directory")
    ap.add_argument("--out", default=str(ROOT / "docs" / "results.md"))
    ap.add_argument("--images", default=str(ROOT / "docs" / "images"))
    ap.add_argument("--deep", action="store_true", help="also h1 = 6 ... 2 in the grid (slow)")
    args = ap.parse_args(argv)
    t_all = time.perf_counter()
    machine = machine_info()
    store = MapStore(args.store if args.store else default_root())
    res = {"machine": machine, "deep": args.deep, "store": str(store.root),
           "date": _dt.datetime.now().strftime("%Y-%m-%d %H:%M"),
           "command": "scripts/rcdpr-env python bench/reproduce_section4.py"
           + (" --deep" if args.deep else "")}
    grid_h1 = GRID_H1 + (GRID_H1_DEEP if args.deep else ())
    outer = load_problem("tubular-outer")
    fo, t = _timed(compute_map, outer, store=store)
    res["map_outer"] = _map_info(fo, t)
    print(f"outer map {fo.n_configs} x {fo.n_points} in {t:.1f} s", flush=True)
    cs_o = outer.configurations()
    res["outer"] = outer_results(fo, cs_o, grid_h1=grid_h1)
    inner = load_problem("tubular-inner")
    fi, t = _timed(compute_map, inner, store=store)
    res["map_inner"] = _map_info(fi, t)
    print(f"inner map {fi.n_configs} x {fi.n_points} in {t:.1f} s", flush=True)
    res["inner"] = inner_results(fi, inner.configurations(), grid_h1=grid_h1)
    res["all_cached"] = res["map_outer"]["cache_hit"] and res["map_inner"]["cache_hit"]
    img_dir = Path(args.images)
    img_dir.mkdir(parents=True, exist_ok=True)
    out = Path(args.out)
    if res["outer"].get("plans"):
        p = res["outer"]["plan_objects"]["exact"]["mu1"]
        sel = res["outer"]["_selection"]
        img = img_dir / "results-outer-mu1.png"
        plot_plan(p, sel.feasible, img, title=f"tubular-outer, exact planner, objective mu1 "
                  f"(h1 = {sel.h1}, h2 = {sel.h2})")
        res["image"] = os.path.relpath(img, out.parent)
    res["total_s"] = time.perf_counter() - t_all
    text = render(res)
    _atomic_text(out, text)
    print(text)
    print(f"wrote {out} in {res['total_s']:.0f} s", file=sys.stderr)
    return res


if __name__ == "__main__":
    main()
