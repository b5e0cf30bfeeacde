"""Calibrate the reconstruction of the paper's tubular structure against its published facts.

the bundled case study (paper §4) is a reconstruction -- the structure's heights,
its tubes, the paths' offsets and routes and the pose-error thresholds are not published. This
script treats them as an inverse problem: it evaluates members of the family
:class:`casestudy.tubular.Reconstruction` (feasibility maps in memory, no store), measures on
each what the paper reports (:func:`measure_inner`, :func:`measure_outer`), scores them with
:func:`casestudy.score.score` (fitted facts rank, validation facts are only reported) and
writes ``docs/reconstruction.md``. Run from the repository root:

    python bench/calibrate_reconstruction.py [--seed 0] [--results FILE] [--tiny] [--write]

* coarse-to-fine, in rounds (``--rounds``; each designed after looking at the fitted facts of
  the rounds before, never at the validation facts): round 1 scores the inner case (810
  configurations x 500 points) on a grid of what it depends on, then both cases on the outer
  parameters of the best inner candidates, then seeded random neighbours; round 2 a grid of the
  outer parameters on low frames; round 3 one field at a time around the best; round 4 P_out
  without the bottom chords; round 5 round 3's variations around round 4's best;
* resumable: every scored candidate is appended to ``--results`` (JSON lines, default
  ``bench/results/calibration.jsonl``) and skipped when found there again;
* ``--tiny``: 3 candidates on the inner case only (CI);
* ``--write``: only regenerate the bundled case files from ``CHOSEN`` (``casestudy.tubular``);
* ``--report``: only write ``docs/reconstruction.md`` from the results file.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import itertools
import json
import sys
import time
from pathlib import Path

import numpy as np

from casestudy import tubular as T
from casestudy.score import FACTS, TABLE1, TABLE3, score
from rcdpr.errors import PlanningError, ProblemError
from rcdpr.mapping.engine import MapSettings, compute_map
from rcdpr.model import parse_problem
from rcdpr.path import build_path, load_path_spec
from rcdpr.planning import plan_paper
from rcdpr.planning.costs import COST_NAMES, plan_costs
from rcdpr.planning.graph import build_graph
from rcdpr.planning.selection import select_configurations

ROOT = Path(__file__).resolve().parents[1]
H1, H2 = 20, 0.25


# ------------------------------------------------------------------------------ measuring
def _index(cs, names, values):
    try:
        return int(cs.index_of(dict(zip(names, values))))
    except (ProblemError, KeyError):    # a value outside the grid: the fact cannot be measured
        return None


def measure_inner(fmap, cs) -> dict:
    """The inner facts of :data:`casestudy.score.FACTS` measured on a map of P_in.

    ``fmap``: FeasibilityMap (n_configs, n_points); ``cs``: its configuration set
    (``index_of``, ``parameter_names``).
    """
    sel = select_configurations(fmap, H1, H2)
    cleaned = sel.feasible
    dom = np.asarray(sel.dominant, dtype=int)
    alone = [int(j) for j in dom if cleaned[j].all()]
    out = {"inner.n_dominant": len(dom), "inner.n_alone": len(alone),
           "inner.alone_fraction": (len(alone) / len(dom)) if len(dom) else 0.0}
    try:
        plan_paper(fmap, "mu4", cs, selection=sel)
        out["inner.paper_plan"] = True
    except PlanningError:
        out["inner.paper_plan"] = False
    names = list(cs.parameter_names)
    full = np.asarray(fmap.feasible, bool).all(axis=1)
    for w, params in TABLE3.items():
        j = _index(cs, names, params)
        ok = j is not None and bool(full[j])
        out[f"inner.table3.{w}_alone"] = ok
        if ok:
            c = plan_costs(fmap, np.full(fmap.n_points, j))
            out.update({f"inner.table3.{w}.mu2": c["mu2"], f"inner.table3.{w}.mu3": c["mu3"] * 1e6,
                        f"inner.table3.{w}.mu4": c["mu4"], f"inner.table3.{w}.mu5": c["mu5"]})
    return out


def measure_outer(fmap, cs, plans: bool = True) -> dict:
    """The outer facts of :data:`casestudy.score.FACTS` measured on a map of P_out.

    ``plans``: also run the paper's planner for mu1..mu5 (Table 2, validation).
    """
    sel = select_configurations(fmap, H1, H2)
    s = sel.summary()
    out = {"outer.n_filtered": s["n_filtered"], "outer.n_dominant": s["n_dominant"],
           "outer.n_m": s["n_m"] if sel.complete else None,
           "outer.n_covers": s["n_covers"] if sel.complete else 0,
           "outer.n_cover_configs": s["n_cover_configs"] if sel.complete else 0,
           # reported, not scored: the same counts per class of identical maps
           "info.n_covers_per_class": s["n_covers_per_class"] if sel.complete else 0,
           "info.n_cover_classes": s["n_cover_classes"] if sel.complete else 0}
    names = list(cs.parameter_names)
    t1 = [_index(cs, names, v) for v in TABLE1]
    dom = {int(j) for j in sel.dominant}
    out["outer.table1_dominant"] = sum(1 for j in t1 if j is not None and j in dom)
    cl = sel.feasible

    def shared(ids):
        ids = [j for j in ids if j is not None]
        return bool(len(ids) and cl[ids[0]].any() and all((cl[j] == cl[ids[0]]).all() for j in ids))
    out["outer.shared_c1_c4"] = shared(t1[0:4])
    out["outer.shared_c6_c10"] = shared(t1[5:10])
    if sel.complete:
        g = build_graph(sel.feasible[sel.graph_configs], sel.graph_configs).counts()
        out["outer.n_nodes"], out["outer.n_arcs"] = g["n_nodes"], g["n_arcs"]
    else:
        out["outer.n_nodes"] = out["outer.n_arcs"] = 0
    try:
        p1 = plan_paper(fmap, "mu1", cs, selection=sel)
        out["outer.paper_plan"] = True
    except PlanningError:
        out["outer.paper_plan"] = False
        out["outer.mu1_plan.within_8"] = False
        return out
    out["outer.mu1_plan.within_8"] = p1.costs["n_reconfigurations"] <= 8
    if not plans:
        return out
    c10 = t1[9]
    start = int(p1.assignment[0])
    out["outer.mu1_plan.n_reconfigurations"] = p1.costs["n_reconfigurations"]
    out["outer.mu1_plan.starts_c10"] = bool(c10 is not None and (cl[start] == cl[c10]).all())
    for opt in COST_NAMES:
        p = p1 if opt == "mu1" else plan_paper(fmap, opt, cs, selection=sel)
        c = p.costs
        vals = {"mu1": c["mu1"], "mu2": c["mu2"], "mu3": c["mu3"] * 1e3, "mu4": c["mu4"],
                "mu5": c["mu5"]}
        for mu in COST_NAMES:
            out[f"outer.table2.{opt}.{mu}"] = float(vals[mu])
    return out


def plan_summary(fmap, cs, objective="mu1") -> dict:
    """The paper planner's plan at h1 = 20, h2 = 0.25: reconfigurations, switch points (paper's
    1-based P_i) and configurations (for the report)."""
    sel = select_configurations(fmap, H1, H2)
    p = plan_paper(fmap, objective, cs, selection=sel)
    a = np.asarray(p.assignment)
    sw = np.flatnonzero(a[1:] != a[:-1]) + 1
    return {"objective": objective, "costs": {k: p.costs[k] for k in ("mu1", "mu2", "mu3", "mu4",
                                                                        "mu5", "n_reconfigurations")},
            "switch_points_P": [int(i) + 1 for i in sw],
            "configs": [cs.parameters(int(j)) for j in dict.fromkeys(a.tolist())],
            "n_m": sel.n_m, "selection": sel.summary()}


# ------------------------------------------------------------------------------ evaluating
def build_case(rec: T.Reconstruction, case: str, n_points: int | None = None):
    """(problem, path) of ``rec``; ``n_points`` overrides the discretization (tiny runs)."""
    data = T.problem_data(rec, case)
    if n_points is not None:
        data["path"]["n_points"] = n_points
    problem = parse_problem(data)
    path = build_path(load_path_spec(problem.path), problem.task.rotation)
    return problem, path


def evaluate(rec: T.Reconstruction, cases=("inner", "outer"), workers: int = 2,
             plans: bool = True, n_points: int | None = None) -> dict:
    """Measured facts of ``rec`` (a dict for :func:`score`), with timings and consistency."""
    measured, info = {}, {"seconds": {}}
    positions, paths = {}, {}
    for case in ("outer", "inner"):
        problem, path = build_case(rec, case, n_points)
        positions[case], paths[case] = path.positions, path
        if case not in cases:
            continue
        t = time.perf_counter()
        fm = compute_map(problem, path, workers=workers, settings=MapSettings())
        cs = problem.configurations()
        m = measure_inner(fm, cs) if case == "inner" else measure_outer(fm, cs, plans)
        info.update({k[5:]: m.pop(k) for k in list(m) if k.startswith("info.")})
        measured.update(m)
        info["seconds"][case] = time.perf_counter() - t
        info[f"{case}_visits"] = int(path.is_via.sum())
        info[f"{case}_feasible"] = float(np.mean(fm.feasible))
    if n_points is None:
        info["text_violations"] = T.check_text_constraints(rec, positions)
        info["text_violations"] += T.outer_text_violations(rec, paths["outer"])
    info["outer_route"] = paths["outer"].route
    return {"measured": measured, "info": info}


# ------------------------------------------------------------------------------ search space
#: Stage 1 (inner case): the parameters the inner map depends on.
INNER_GRID = {
    "offset_mode": ("planes", "axis"),   # round 1: outer_offset_mode = inner_offset_mode
    "centre_frame": (True, False),
    "end_height": (1.25, 1.5, 2.0),
    "centre_height": (1.0, 1.25, 1.5),
    "inner_offset": (0.45, 0.5, 0.55, 0.6),
    "position_error_max": (0.001, 0.002),
}
#: Stage 2 (outer case): the outer parameters, on top of the best inner candidates of distinct
#: structure (offset mode, heights, centre frame).
OUTER_GRID = {
    "outer_lift_deg": (15.0, 30.0, 45.0),
    "outer_end_frames": (True, False),
    "outer_closed": (False, True),
}
#: Fields that define the structure (stage 2 takes the best inner candidate of each).
STRUCTURE = ("outer_offset_mode", "centre_frame", "end_height", "centre_height")
TINY = [T.PREVIOUS, T.PREVIOUS.replace(centre_frame=False),
        T.PREVIOUS.replace(inner_offset=0.5, inner_end_inset=0.3)]


def _grid(base: T.Reconstruction, grid: dict):
    keys = list(grid)
    for vals in itertools.product(*(grid[k] for k in keys)):
        kw = dict(zip(keys, vals))
        if "offset_mode" in kw:
            kw["outer_offset_mode"] = kw["inner_offset_mode"] = kw.pop("offset_mode")
        if "heights" in kw:
            kw["end_height"], kw["centre_height"] = kw.pop("heights")
        yield base.replace(**kw)


#: Round 2 (after round 1 showed: the inner case is matched with the planes offset, the outer
#: one needs low frames -- C5* is suspended over the top face -- and only the outer offset mode
#: "axis" keeps the lateral path between v1 = -1.85 and v3 = -1.1 of C2*-C4*): the outer
#: parameters on frames (end, centre height) of 1.0-1.5 m, the inner path fixed at the best
#: inner offset of round 1.
ROUND2_BASE = T.PREVIOUS.replace(inner_offset=0.55, position_error_max=0.0015)
ROUND2_GRID = {
    "outer_offset_mode": ("planes", "axis"),
    "heights": ((1.0, 1.0), (1.25, 1.0), (1.25, 1.25), (1.5, 1.25), (1.5, 1.5)),
    "centre_frame": (True, False),
    "outer_end_frames": (True, False),
    "outer_lift_deg": (30.0, 45.0),
}
#: Round 3: one field at a time around the best full candidate so far.
ROUND3_VARIATIONS = {
    "position_error_max": (0.001, 0.002, 0.003),
    "outer_lift_deg": (20.0, 40.0),
    "outer_closed": (True,),
    "inner_end_inset": (0.3,),
    "floor_tubes": (False,),
    "orientation_error_max": (0.02,),
}
#: Round 4 (after round 3 showed the floor-level legs of P_out -- the bottom chords at z = 0.45 m --
#: covered by one class of configurations only, v2 = 0.1, while the paper's C1*-C4* share a map
#: with v2 up to 0.85): P_out without the bottom chords, around the round-2 structure.
ROUND4_GRID = {
    "outer_floor_chords": (False,),
    "outer_end_frames": (True, False),
    "outer_lift_deg": (30.0, 45.0, 60.0),
    "heights": ((1.5, 1.5), (1.25, 1.25), (1.5, 1.25)),
}
ROUND4_BASE = T.Reconstruction(end_height=1.5, centre_height=1.5, outer_end_frames=False,
                               outer_offset_mode="axis", inner_offset=0.55,
                               position_error_max=0.0015)   # the best of rounds 1-3
#: Round 6 (issue 25): the route and the counting convention fixed by the paper's text before
#: the round -- P_out follows the whole frame at d_t from every tube axis (``tubes``), closed,
#: along the Fig. 15 route (23 visits, P1 = P5 = P11 = P23; ``with_text_route``); covers counted
#: per configuration. The offset holds within 5 cm only for equal end / centre heights (the
#: chords level), so the heights move together. The fitted / validation split is unchanged.
ROUND6_BASE = T.Reconstruction(centre_frame=True, floor_tubes=True, outer_end_frames=True,
                               outer_floor_chords=True, outer_offset_mode="tubes",
                               outer_closed=True, outer_text_route=True,
                               inner_offset_mode="planes", inner_offset=0.55,
                               position_error_max=0.0015)
#: Sized to the compute budget: one member took 207 s (outer map 177 s) on the shared machine.
ROUND6_GRID = {
    "heights": ((1.25, 1.25), (1.5, 1.5), (2.0, 2.0)),
    "position_error_max": (0.0015, 0.003),
}


#: Round 7 (designed after round 6's fitted facts: the lowest frames, 1.25 m, and delta t_c =
#: 1.5 mm scored best): one field at a time around round 6's best member.
ROUND7_VARIATIONS = {
    "position_error_max": (0.001, 0.002),
    "floor_tubes": (False,),
    "inner_offset": (0.5, 0.6),
}


def with_text_route(rec: T.Reconstruction) -> T.Reconstruction:
    """``rec`` with ``outer_route`` the first optimal route of P_out from TL_0 whose 1st, 5th,
    11th and 23rd via-point visits are TL_0 (unchanged when ``outer_text_route`` is off or no
    route among the first 20,000 has it)."""
    if not rec.outer_text_route:
        return rec
    from rcdpr.path.route import _Graph, _iter_routes, postman_augmentations
    spec = load_path_spec(T.path_spec(rec, "outer"))
    g = _Graph(spec)
    closed, _, augs = postman_augmentations(spec, g)
    for k, (_, trail) in enumerate(_iter_routes(spec, g, closed, augs)):
        if k >= 20_000:
            break
        if not T.text_route_violations([g.names[v] for v in trail]):
            return rec.replace(outer_route=k)
    return rec


#: Random refinement: step of each perturbed field.
STEPS = {"end_height": 0.25, "centre_height": 0.25, "outer_lift_deg": 10.0,
         "inner_offset": 0.05, "position_error_max": 0.0005}


def _key(rec, cases, tag=None):
    d = {"rec": rec.as_dict(), "cases": sorted(cases)}
    if tag:
        d["tag"] = tag      # a re-evaluation of a member under a later convention
    return json.dumps(d, sort_keys=True)


class Results:
    """Scored candidates, appended to a JSON-lines file as they finish (resume = skip)."""

    def __init__(self, file: Path | None):
        self.file = file
        self.rows: dict[str, dict] = {}
        if file is not None and file.exists():
            for line in file.read_text().splitlines():
                if line.strip():
                    r = json.loads(line)
                    if "offset_mode" in r["rec"]:      # rows of the first round: one mode for both
                        mode = r["rec"].pop("offset_mode")
                        r["rec"]["outer_offset_mode"] = r["rec"]["inner_offset_mode"] = mode
                    # fields added later take their default (the behaviour before they existed)
                    r["rec"] = {**T.Reconstruction().as_dict(), **r["rec"]}
                    r["key"] = _key(T.Reconstruction(**r["rec"]), r["cases"], r.get("tag"))
                    bad = T.domain_violations(T.Reconstruction(**r["rec"]))
                    if bad and "error" not in r:       # scored before the domain check existed
                        r.update(error=f"not a member: {bad}", fit=float("inf"), gates=False)
                    self.rows[r["key"]] = r

    def get_or_eval(self, rec, cases, log, round=None, tag=None, **kw):
        k = _key(rec, cases, tag)
        if k in self.rows:
            return self.rows[k]
        t = time.perf_counter()
        try:
            bad = T.domain_violations(rec)
            if bad:
                raise ValueError(f"not a member: {bad}")
            ev = evaluate(rec, cases, **kw)
            sc = score(ev["measured"])
            row = {"key": k, "rec": rec.as_dict(), "cases": sorted(cases),
                   "measured": ev["measured"], "info": ev["info"], "fit": sc.fit,
                   "validation": sc.validation, "gates": sc.gates_passed}
        except (ValueError, PlanningError) as e:   # an invalid member is recorded, not fatal
            row = {"key": k, "rec": rec.as_dict(), "cases": sorted(cases), "error": repr(e),
                   "fit": float("inf"), "validation": float("inf"), "gates": False}
        row["seconds"] = time.perf_counter() - t
        if round is not None:
            row["round"] = round
        if tag is not None:
            row["tag"] = tag
        if "error" not in row and row["info"].get("text_violations"):
            row.update(error=f"breaks the text: {row['info']['text_violations']}",
                       fit=float("inf"), gates=False)
        self.rows[k] = row
        if self.file is not None:
            self.file.parent.mkdir(parents=True, exist_ok=True)
            with self.file.open("a") as fh:
                fh.write(json.dumps(row, default=float) + "\n")
        log(f"[{len(self.rows)}] {row['seconds']:.1f} s fit={row['fit']:.3f} "
            f"gates={row['gates']} {rec.label() if 'error' not in row else row['error']}")
        return row

    def best(self, cases, n=1):
        rows = [r for r in self.rows.values() if r["cases"] == sorted(cases) and not r.get("tag")]
        return sorted(rows, key=lambda r: r["fit"])[:n]


def _refine(results, pool, rng, n, log, workers):
    """``n`` seeded random neighbours (one field one step) of the 3 best rows of ``pool``."""
    for _ in range(n):
        top = sorted((r for r in pool if np.isfinite(r["fit"])), key=lambda r: r["fit"])[:3]
        if not top:
            return
        rec = T.Reconstruction(**top[int(rng.integers(len(top)))]["rec"])
        k = str(rng.choice(list(STEPS)))
        v = round(getattr(rec, k) + float(rng.choice([-1, 1])) * STEPS[k], 6)
        lo, hi = T.DOMAIN[k]
        rec = rec.replace(**{k: min(max(v, lo), hi)})
        pool.append(results.get_or_eval(rec, ("inner", "outer"), log, workers=workers))


def search(results: Results, seed: int, log=print, n_inner_best=6, n_random=12, workers=2,
           rounds=(1, 2, 3, 4, 5, 6, 7)):
    """Coarse-to-fine search (see the module docstring); every row lands in ``results``.

    Each round draws its random neighbours from a fresh ``default_rng(seed)`` and sees the
    results of the rounds before it, so running the rounds one by one (as they were designed,
    ``--rounds K``) or all at once gives the same candidates."""
    full = ("inner", "outer")
    if 1 in rounds:
        rng = np.random.default_rng(seed)
        # stage 1: inner case only, on the grid of what it depends on
        for rec in _grid(T.PREVIOUS, INNER_GRID):
            results.get_or_eval(rec, ("inner",), log, workers=workers)
        # stage 2: outer parameters on the best inner candidate of each distinct structure
        inner_best, seen = [], set()
        for r in results.best(("inner",), 10 ** 6):
            sk = tuple(r["rec"][k] for k in STRUCTURE)
            if r["gates"] and sk not in seen and len(inner_best) < n_inner_best:
                seen.add(sk)
                inner_best.append(T.Reconstruction(**r["rec"]))
        pool = [results.get_or_eval(rec, full, log, workers=workers)
                for ib in inner_best for rec in _grid(ib, OUTER_GRID)]
        _refine(results, pool, rng, n_random, log, workers)
    if 2 in rounds:
        rng = np.random.default_rng(seed)
        pool = [results.get_or_eval(rec, full, log, workers=workers)
                for rec in _grid(ROUND2_BASE, ROUND2_GRID)
                if not T.domain_violations(rec)]
        _refine(results, pool, rng, n_random, log, workers)
    if 3 in rounds:
        best = T.Reconstruction(**results.best(full, 1)[0]["rec"])
        for k, vals in ROUND3_VARIATIONS.items():
            for v in vals:
                if getattr(best, k) != v:
                    results.get_or_eval(best.replace(**{k: v}), full, log, workers=workers)
    if 4 in rounds:
        rng = np.random.default_rng(seed)
        pool = [results.get_or_eval(rec, full, log, workers=workers)
                for rec in _grid(ROUND4_BASE, ROUND4_GRID) if not T.domain_violations(rec)]
        _refine(results, pool, rng, 6, log, workers)
    if 6 in rounds:
        for rec in _grid(ROUND6_BASE, ROUND6_GRID):
            if not T.domain_violations(rec):
                results.get_or_eval(with_text_route(rec), full, log, workers=workers, round=6)
    if 7 in rounds:
        r6 = [r for r in results.best(full, 10 ** 6) if r.get("round") == 6]
        best = T.Reconstruction(**r6[0]["rec"])
        for k, vals in ROUND7_VARIATIONS.items():
            for v in vals:
                rec = best.replace(**{k: v})
                if getattr(best, k) != v and not T.domain_violations(rec):
                    results.get_or_eval(with_text_route(rec), full, log, workers=workers,
                                        round=7)
    if 5 in rounds:
        # round 5: round 3's one-field variations around the best member without bottom chords
        nfc = [r for r in results.best(full, 10 ** 6) if not r["rec"]["outer_floor_chords"]]
        best = T.Reconstruction(**nfc[0]["rec"])
        for k, vals in {**ROUND3_VARIATIONS, "inner_offset": (0.5, 0.6)}.items():
            for v in vals:
                if getattr(best, k) != v:
                    results.get_or_eval(best.replace(**{k: v}), full, log, workers=workers)


# ------------------------------------------------------------------------------ report
def _v(x):
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        if not np.isfinite(x):
            return "—"
        return f"{x:,.3g}" if abs(x) < 1000 else f"{x:,.0f}"
    if isinstance(x, int):
        return f"{x:,}"
    return str(x)


def _rec_cells(rec):
    return (f"{rec['outer_offset_mode']}/{rec['inner_offset_mode']} | {rec['end_height']:g}/"
            f"{rec['centre_height']:g} | {_v(rec['centre_frame'])} | {_v(rec['outer_end_frames'])} | "
            f"{rec['outer_lift_deg']:g} | {_v(rec['outer_closed'])} | {rec['inner_offset']:g} | "
            f"{_v(rec['inner_end_inset'])} | {rec['position_error_max'] * 1e3:g}")


#: Fitted per-configuration count -> the per-class count reported next to it (``info``).
PER_CLASS = {"outer.n_covers": "n_covers_per_class", "outer.n_cover_configs": "n_cover_classes"}


def render(results: Results, previous: dict, chosen: dict, extra: dict) -> str:
    """Markdown of docs/reconstruction.md (every row of ``results``)."""
    L = ["# Calibration of the reconstructed case study (issue 12)", "",
         ("Generated by `bench/calibrate_reconstruction.py --report` — do not edit by hand. "
         f"Results file: `{extra['results_file']}` ({len(results.rows)} candidates), seed "
         f"{extra['seed']}; written {extra['date']}."), "",
         ("The paper does not publish the tubular structure's geometry, its two paths point by "
         "point nor the pose-error thresholds (eqs. 8–9). The family "
         "`casestudy.tubular.Reconstruction` exposes these unknowns; every member keeps the "
         "paper's text (5 m long, 2 m / 1.5 m wide, on the ground, tubes Ø 10 cm, d_t = 0.8 m "
         "for P_out, 450 / 500 points; tested with hypothesis in `tests/test_reconstruction.py`). "
         "A candidate is scored by computing its two feasibility maps (in memory) and running "
         "the paper's Steps VII–X at h1 = 20, h2 = 0.25."), "",
         "## Fitted and validation facts (fixed before the search)", "",
         ("The split and the residuals are defined in `bench/casestudy/score.py` (committed "
         "as `src/rcdpr/cases/score.py`, a1f2f7c, before the first search round). One gate was "
         "added after five hand-picked exploratory candidates and before round 1: *the μ1 plan needs at most 8 "
         "reconfigurations* — the acceptance criterion of issue 12, not the paper's count (5), "
         "which stays validation. Residuals: count |ln((ours+1)/(paper+1))|, fraction |ours − "
         "paper|, flag 0/1, cost |ln(ours/paper)|; a failed gate weighs "
         f"{extra['gate_weight']:g}. Candidates are ranked by the weighted sum of the fitted "
         "residuals only."), "",
         "| fact | role | weight | paper |", "|---|---|---:|---:|"]
    for f in FACTS:
        L.append(f"| {f.text} (`{f.name}`) | {f.role} | {f.weight:g} | {_v(f.paper)} |")
    L += ["", "## Search space", "",
          ("Continuous ranges of the family (`casestudy.tubular.DOMAIN`; members outside them, "
          "with a disconnected P_out or an inner path turned upside down are rejected):"), "",
          "| parameter | range |", "|---|---|"]
    for k, (lo, hi) in T.DOMAIN.items():
        L.append(f"| `{k}` | {lo:g} … {hi:g} |")
    L += ["", ("Discrete: `centre_frame`, `floor_tubes`, `outer_end_frames`, `outer_closed`, "
          "`outer_offset_mode` / `inner_offset_mode` ∈ {planes, axis}, routes."), "",
          "* **Round 1, stage 1** (inner case only, 810 × 500): grid "
          + ", ".join(f"`{k}` ∈ {list(v)}" for k, v in INNER_GRID.items()) + ".",
          "* **Round 1, stage 2** (both cases): the best inner candidate of each of the 6 best "
          "distinct structures × " + ", ".join(f"`{k}` ∈ {list(v)}" for k, v in OUTER_GRID.items())
          + "; then 12 seeded random one-step neighbours of the 3 best.",
          "* **Round 2** (both cases; designed after round 1, see `ROUND2_GRID`): base "
          f"{ROUND2_BASE.label()} × " + ", ".join(f"`{k}` ∈ {list(v)}" for k, v in ROUND2_GRID.items())
          + "; then 12 random neighbours.",
          "* **Round 3**: one field at a time around the best so far: "
          + ", ".join(f"`{k}` ∈ {list(v)}" for k, v in ROUND3_VARIATIONS.items()) + ".",
          "* **Round 4** (designed after round 3; see `ROUND4_GRID`): base "
          f"{ROUND4_BASE.label()} × " + ", ".join(f"`{k}` ∈ {list(v)}" for k, v in ROUND4_GRID.items())
          + "; then 6 random neighbours.",
          "* **Round 5**: round 3's variations and `inner_offset` ∈ [0.5, 0.6] around the best "
          "member without bottom chords. Steps of the neighbours: "
          + ", ".join(f"`{k}` ± {v:g}" for k, v in STEPS.items()) + ".",
          ("* Rounds 1–5 counted the covering combinations per class of identical maps (1 "
           "triplet for the round-5 choice); from round 6 on they count per configuration, "
           "as the paper's 784 / 57 (the split fitted / validation is unchanged; the setup of "
           "each round was committed before it ran)."),
          "* **Round 6** (the route and offset fixed by the text: P_out along the whole frame "
          "at d_t from every tube axis, closed, the Fig. 15 route with P1 = P5 = P11 = P23; "
          "sized to the compute budget from one member's time, 207 s): base "
          f"{ROUND6_BASE.label()} × "
          + ", ".join(f"`{k}` ∈ {list(v)}" for k, v in ROUND6_GRID.items()) + ".",
          "* **Round 7** (designed after round 6's fitted facts): one field at a time around "
          "round 6's best: " + ", ".join(f"`{k}` ∈ {list(v)}" for k, v in ROUND7_VARIATIONS.items())
          + ".", "",
          (f"Time per candidate on this machine (2 shared cores): inner only "
          f"{extra['t_inner']:.1f} s median, both cases with the five paper plans "
          f"{extra['t_full']:.1f} s median."), ""]
    # chosen
    L += ["## Chosen reconstruction", "",
          "| parameter | previous | chosen |", "|---|---|---|"]
    for k in T.PREVIOUS.as_dict():
        L.append(f"| `{k}` | {_v(previous['rec'][k])} | {_v(chosen['rec'][k])} |")
    L += ["", (f"Fitted score: previous **{previous['fit']:.3f}**, chosen **{chosen['fit']:.3f}** "
          f"(validation, over the facts that could be measured: previous {previous['validation']:.3f} "
          f"with {score(previous['measured']).n_missing} facts not measurable, "
          f"chosen {chosen['validation']:.3f} with {score(chosen['measured']).n_missing})."),
          ""]
    for title, txt in extra.get("notes", []):
        L += [f"### {title}", "", txt, ""]
    # per fact
    L += ["## Facts: paper | previous | chosen", "",
          ("Residuals in parentheses; **fit** facts ranked the candidates, *validation* facts "
          "are reported only."), ""]
    sp, sc = score(previous["measured"]), score(chosen["measured"])
    groups = {}
    for (f, o1, r1), (_, o2, r2) in zip(sp.rows, sc.rows):
        groups.setdefault(f.name.split(".")[0] + (" " + f.name.split(".")[1]
                          if f.name.split(".")[1] in ("table2", "table3") else ""), []).append(
            (f, o1, r1, o2, r2))
    for g, rows in groups.items():
        L += [f"### {g}", "", "| fact | role | paper | previous | chosen |", "|---|---|---:|---:|---:|"]
        for f, o1, r1, o2, r2 in rows:
            role = "**fit**" if f.role == "fit" else "*validation*"
            c1 = _v(o1) + (f" ({r1:.2f})" if r1 is not None else "")
            c2 = _v(o2) + (f" ({r2:.2f})" if r2 is not None else "")
            L.append(f"| {f.text} | {role} | {_v(f.paper)} | {c1} | {c2} |")
            if f.name in PER_CLASS:            # the other count, reported only
                k = PER_CLASS[f.name]
                text = f.text.replace(" (the paper's count)", "")
                L.append(f"| {text.replace('per configuration', 'per class of identical maps')}"
                         f" | reported | — | {_v(previous['info'].get(k))} | "
                         f"{_v(chosen['info'].get(k))} |")
        L.append("")
    if extra.get("plans"):
        L += ["## The paper's procedure on the chosen reconstruction", ""]
        for line in extra["plans"]:
            L.append(line)
        L.append("")
    # all candidates
    L += ["## Every candidate", "",
          ("Sorted by fitted score. Columns: offset mode outer/inner, end/centre height [m], "
          "centre frame, P_out follows the end frames, outer lift [deg], P_out closed, inner "
          "offset [m], inner end inset [m], δt_c [mm]; inner n_d / alone; outer n_C' / n_d / "
          "n_m / μ1-plan reconfigurations. `invalid`: not a member of the family or the case "
          "could not be built (reason in the results file)."), "",
          ("| # | fit | validation | gates | cases | modes | heights | centre | end fr. | lift | "
          "closed | d_in | inset | δt_c | inner n_d/alone | outer n_C'/n_d/n_m/n_r | s |"),
          "|---:|---:|---:|---|---|---|---|---|---|---:|---|---:|---|---:|---|---|---:|"]
    rows = sorted(results.rows.values(), key=lambda r: (r["fit"], r["key"]))
    for k, r in enumerate(rows, 1):
        m = r.get("measured", {})
        inner = f"{_v(m.get('inner.n_dominant'))}/{_v(m.get('inner.n_alone'))}"
        outer = "/".join(_v(m.get(x)) for x in ("outer.n_filtered", "outer.n_dominant", "outer.n_m",
                                                   "outer.mu1_plan.n_reconfigurations"))
        fit = "invalid" if "error" in r else f"{r['fit']:.3f}"
        val = "—" if "error" in r else f"{r['validation']:.3f}"
        L.append(f"| {k} | {fit} | {val} | {_v(r['gates'])} | {'+'.join(r['cases'])} | "
                 f"{_rec_cells(r['rec'])} | {inner} | {outer} | {r.get('seconds', 0):.0f} |")
    return "\n".join(L) + "\n"


# ------------------------------------------------------------------------------ main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--results", type=Path, default=ROOT / "bench" / "results" / "calibration.jsonl")
    ap.add_argument("--tiny", action="store_true", help="3 candidates, inner case, 100 points")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rounds", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6, 7])
    ap.add_argument("--write", action="store_true", help="regenerate the bundled case files")
    ap.add_argument("--report", action="store_true",
                    help="only write docs/reconstruction.md from the results file")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "reconstruction.md")
    args = ap.parse_args(argv)
    if args.write:
        write_cases(T.CHOSEN)
        return 0
    if args.report:
        res = Results(args.results)
        write_report(res, args.seed, args.results, args.out)
        return 0
    if args.tiny:
        res = Results(None)
        for rec in TINY:
            res.get_or_eval(rec, ("inner",), print, workers=1, n_points=100)
        return 0
    res = Results(args.results)
    search(res, args.seed, workers=args.workers, rounds=tuple(args.rounds))
    return 0


def _plan_lines(rec) -> list:
    """The must-show plans of issue 12 on ``rec`` (paper planner, h1 = 20, h2 = 0.25)."""
    lines = []
    for case, mu in (("outer", "mu1"), ("inner", "mu4")):
        problem, path = build_case(rec, case)
        fm = compute_map(problem, path, workers=2)
        cs = problem.configurations()
        try:
            s = plan_summary(fm, cs, mu)
        except PlanningError as e:
            lines.append(f"* `rcdpr plan tubular-{case} --planner paper --cost {mu} --h1 20 --h2 0.25`: "
                         f"**no plan** ({e})")
            continue
        c, sel = s["costs"], s["selection"]
        cfgs = "; ".join("(" + ", ".join(f"{v:g}" for v in p.values()) + ")" for p in s["configs"])
        lines.append(
            f"* `rcdpr plan tubular-{case} --planner paper --cost {mu} --h1 20 --h2 0.25`: n_C' = "
            f"{sel['n_filtered']:,}, n_d = {sel['n_dominant']}, n_m = {sel['n_m']}, "
            f"{sel['n_covers']} covering combinations from {sel['n_cover_configs']} "
            f"configurations; plan: {c['n_reconfigurations']} reconfigurations, μ1 = {c['mu1']}, "
            f"μ2 = {c['mu2']:.1f} N, μ3 = {c['mu3'] * 1e3:.3f} mm, μ4 = {c['mu4']:.1f} N, "
            f"μ5 = {c['mu5']:.1f} N; switches at P{', P'.join(map(str, s['switch_points_P'])) or ' —'}; "
            f"configurations in order {cfgs}.")
    return lines


#: Findings written by hand from the result tables (the numbers are in the tables below).
NOTES = [
    ("Rounds 1-5 (covers counted per class; P_out along the chords and the centre frame)", (
        "* **Inner case.** With the previous inner offset (0.4 m) the inner path runs 0.6 m "
        "from the symmetry plane at the end frames, 0.15 m inside the exit-point planes "
        "|x| = w1 = 0.75 m of Table 3's optima, where f_x = ±30 N cannot be balanced. An inner "
        "offset of 0.5–0.6 m makes every dominant configuration cover P_in alone, as in the "
        "paper.\n"
        "* **Outer case.** Table 1 serves the lateral faces from the planes v1 ∈ {−2.1, −1.85}, "
        "v3 = −1.1 and v1 = 1.1, v3 ∈ {1.85, 2.1}; C5* (−1.85, 2.4, 1.85, 3.4) is suspended over "
        "the upper face, so the frames are about 1–1.5 m high, not 2 m.\n"
        "* Their choice (`ROUND5`) scored 7.36, of which 5.97 was one fact: 1 covering triplet "
        "against 784 — counted per class of identical maps. Counted per configuration (the "
        "paper's way) the same member has the numbers in the column *previous* below and "
        "scores 3.41, better than the chosen 4.21 — but it breaks the text: 18 visits, open, "
        "the offset down to 0.56 m along the centre frame. From round 6 on the route and the "
        "offset are fixed constraints, so it is no longer a candidate.")),
    ("Rounds 6-7 (the text's route and offset; covers counted per configuration)", (
        "* **Route.** P_out now follows all 17 tubes of the outer faces, closed, along the "
        "first optimal route from TL_0 with P1 = P5 = P11 = P23 (23 visits; "
        "`src/rcdpr/cases/README.md` gives the reading and its assumptions). The via points "
        "are d_t from the axis of every tube at the corner: the end via points lie 0.54 m "
        "beyond the end frames (|y| = 3.04 m, 0.46 m from the exit-point planes) and the "
        "bottom ones 0.64 m high.\n"
        "* **Fit.** Round 6's lowest frames (1.25 m) with δt_c = 1.5 mm score best (4.21); "
        "round 7's variations do not improve it (δt_c = 1 mm fails the μ1 gate, 2 mm loses the "
        "redundancy; without floor tubes the score is the same, a tie kept as first found). "
        "n_m = 3; 882 triplets of configurations cover P_out (paper 784), from 44 "
        "configurations (57), which are still one triplet of classes of identical maps: "
        "the sizes of the three classes multiply to 882 and add up to 44.\n"
        "* **Validation, as it came out** (not used to choose): the μ1 plan needs 7 "
        "reconfigurations (paper 5, round 5: 2), μ1 = 42 (30); it does not start in C10*. The "
        "μ3 / μ4 plans' μ1 (56, 42) equal the paper's. Pose errors stay 2–3 times the paper's "
        "on P_out (μ3 0.37–0.59 mm against 0.13–0.23 mm); at Table 3's configurations on P_in "
        "they are 0.9–2.3 times (docs/elastostatics.md §4), and Table 3's two configurations "
        "still do not cover P_in alone (cables meet the end frames' top tubes).")),
    ("What the chosen reconstruction does not match", (
        "* Table 1's configurations are only partly dominant (2 of 10) and neither C1*–C4* nor "
        "C6*–C10* share one map; the filtered set is smaller than the paper's (466 against "
        "1,186) and the graph larger (676 nodes, 13,610 arcs against 452, 10,752).\n"
        "* The Fig. 15 route order is a reading (any of the loop orders with the same "
        "coincidences is as consistent with the text).")),
]


def write_report(res: Results, seed: int, results_file: Path, out: Path) -> None:
    full = ("inner", "outer")
    # the chosen member of rounds 1-5, re-measured with the covers counted per configuration
    previous = res.get_or_eval(T.ROUND5, full, print, tag="recount")
    chosen = res.get_or_eval(T.ROUND6, full, print)
    ti = [r["seconds"] for r in res.rows.values() if r["cases"] == ["inner"] and "error" not in r]
    tf = [r["seconds"] for r in res.rows.values() if r["cases"] == list(full) and "error" not in r]
    from casestudy.score import GATE_WEIGHT
    extra = {"results_file": str(results_file.relative_to(ROOT)) if results_file.is_relative_to(ROOT)
             else str(results_file), "seed": seed,
             "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
             "gate_weight": GATE_WEIGHT, "t_inner": float(np.median(ti)) if ti else float("nan"),
             "t_full": float(np.median(tf)) if tf else float("nan"), "notes": NOTES,
             "plans": _plan_lines(T.ROUND6)}
    from rcdpr.atomic import atomic_write_text
    atomic_write_text(out, render(res, previous, chosen, extra))
    print(f"wrote {out}")


def write_cases(rec) -> None:
    from rcdpr.atomic import atomic_write_text
    cases_dir = ROOT / "src" / "rcdpr" / "cases"
    for name, text in T.bundled_texts(rec).items():
        atomic_write_text(cases_dir / name, text)


if __name__ == "__main__":
    sys.exit(main())
