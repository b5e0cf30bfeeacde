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

The analysis is :mod:`casestudy.analysis` and the page :mod:`casestudy.page` (both
tested in ``tests/test_reproduce.py``); this script computes or loads the two maps, runs the
analysis, draws the outer plan and writes the page.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import sys
import time
from pathlib import Path

from casestudy.analysis import GRID_H1, GRID_H1_DEEP, inner_results, outer_results
from casestudy.page import machine_info, render
from rcdpr.atomic import atomic_write_text

ROOT = Path(__file__).resolve().parents[1]


def _map_info(fmap, seconds):
    meta = fmap.meta or {}
    return {"cache_hit": bool(meta.get("cache_hit")), "this_run_s": seconds,
            "cold_s": float(meta.get("seconds", seconds)), "workers": meta.get("workers"),
            "metrics": (meta.get("settings") or {}).get("metrics", "?")}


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
    t = time.perf_counter()
    fo = compute_map(outer, store=store)
    t = time.perf_counter() - t
    res["map_outer"] = _map_info(fo, t)
    print(f"outer map {fo.n_configs} x {fo.n_points} in {t:.1f} s", flush=True)
    cs_o = outer.configurations()
    res["outer"] = outer_results(fo, cs_o, grid_h1=grid_h1)
    inner = load_problem("tubular-inner")
    t = time.perf_counter()
    fi = compute_map(inner, store=store)
    t = time.perf_counter() - t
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
                  f"(h1 = {sel.h1}, h2 = {sel.h2})", problem=outer)
        res["image"] = os.path.relpath(img, out.parent)
    res["total_s"] = time.perf_counter() - t_all
    text = render(res)
    if out.exists():                 # the section bench/bench_scale.py wrote stays
        from bench_scale import BEGIN, END, splice_section

        old = out.read_text()
        i, j = old.find(BEGIN), old.find(END)
        if 0 <= i < j:
            text = splice_section(text, old[i + len(BEGIN):j])
    atomic_write_text(out, text)
    print(text)
    print(f"wrote {out} in {res['total_s']:.0f} s", file=sys.stderr)
    return res


if __name__ == "__main__":
    main()
