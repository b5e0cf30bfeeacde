"""Benchmark of the plan checks: verification between path points (10x) and the
statically safe reconfiguration sequencing, on the bundled outer plan.

The plan is the one of ``rcdpr plan tubular-outer --cost mu1 --planner exact --h1 10 --h2 0.05``
(450 points; the map comes from the map store, ``$RCDPR_CACHE`` or ``~/.cache/rcdpr/maps``, and
is computed once if missing, ~30 s, not timed). Run:

    scripts/rcdpr-env python bench/bench_verify.py [--plan plan.json] [--repeat 5]

Prints markdown: the first call in the process (numba kernels loaded from their cache) and the
best of ``--repeat`` later calls, wall and CPU time.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from rcdpr.execution.sequencing import sequence_plan
from rcdpr.model import load_problem
from rcdpr.execution.check import check_plan
from rcdpr.planning.verify import verify_between_points


def outer_plan(problem):
    from rcdpr.mapping.engine import compute_map
    from rcdpr.mapping.store import MapStore
    from rcdpr.planning import plan as make_plan
    from rcdpr.planning.settings import PlanSettings

    fm = compute_map(problem, store=MapStore())
    plan = make_plan(fm, problem.configurations(),
                     PlanSettings(objective="mu1", planner="exact", h1=10, h2=0.05))
    return plan, fm.meta.get("cache_hit", False)


def timed(fn, repeat):
    """(result, first wall, first CPU, best wall, CPU of the best) [s]."""
    t, c = time.perf_counter(), time.process_time()
    out = fn()
    first = (time.perf_counter() - t, time.process_time() - c)
    best = (np.inf, np.inf)
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        fn()
        w = (time.perf_counter() - t, time.process_time() - c)
        best = min(best, w)
    return out, first, best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--plan", default=None, help="plan JSON/YAML of the outer case (default: "
                    "plan it, map from the store)")
    ap.add_argument("--refine", type=int, default=10)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    problem = load_problem("tubular-outer")
    if a.plan:
        from rcdpr.io.plan_io import load_plan

        plan, src = load_plan(a.plan), a.plan
    else:
        plan, hit = outer_plan(problem)
        src = f"exact mu1, h1 = 10, h2 = 0.05 (map {'from the store' if hit else 'computed'})"
    n_rec = len(plan.steps) - 1
    rows = []
    v, first, best = timed(lambda: verify_between_points(problem, plan, refine=a.refine), a.repeat)
    rows.append((f"verification between the points, {a.refine}x ({v.n_samples} samples)",
                 first, best, f"worst margin {v.worst_margin:.2f} N at {v.worst_margin_at}; "
                 f"{len(v.violations)} violations"))
    seqs, first, best = timed(lambda: sequence_plan(problem, plan), a.repeat)
    moves = [len(s.order) for s in seqs]
    rows.append((f"sequencing of all {n_rec} reconfigurations ({sum(moves)} moves, up to "
                 f"{max(moves, default=0)} per reconfiguration)", first, best,
                 f"{sum(s.supported for s in seqs)} must be supported; wrench held: "
                 + ", ".join(f"{w} {sum(s.wrench == w for s in seqs)}"
                             for w in ("task", "weight", "none"))))
    c, first, best = timed(lambda: check_plan(problem, plan, refine=a.refine), a.repeat)
    rows.append(("check_plan (both, what `rcdpr plan` calls)", first, best,
                 "ok" if c.ok else "violations"))
    print(f"## Plan checks on the outer plan ({len(plan['assignment'])} points, {n_rec} "
          f"reconfigurations; {src})\n")
    print("| step | first call wall / CPU [s] | best of "
          f"{a.repeat} wall / CPU [s] | result |\n|---|---:|---:|---|")
    for lab, f, b, res in rows:
        print(f"| {lab} | {f[0]:.3f} / {f[1]:.3f} | {b[0]:.3f} / {b[1]:.3f} | {res} |")
    print("\nTarget: the 10x verification of the 450-point outer plan <= 2 s. The first "
          "call loads the compiled kernels from the numba cache (a cold compile after a kernel "
          "change takes longer, once).")


if __name__ == "__main__":
    main()
