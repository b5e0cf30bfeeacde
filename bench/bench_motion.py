"""Benchmark of the time parameterization (rcdpr.execution.motion) on the 450-point outer plan.

The plan: the steps of ``rcdpr plan tubular-outer --planner exact --h1 10 --h2 0.05`` (objective
mu1, the demo's settings; 15 steps, 14 reconfigurations), embedded below so the benchmark does
not need the 14,400 x 450 feasibility map; ``--plan PLAN.json`` uses another plan of the case.
Motion does not depend on feasibility, only on the path, the step boundaries and the exit points.

Reports: importing toppra (once per process), :func:`plan_motion` on the first call (includes
the per-point layout and its tension kernels' numba cache load) and warm (best of ``--repeat``),
the number of rest-to-rest runs, and sampling the whole task at 100 Hz and 1 kHz. Target
: parameterizing the plan <= 1 s.

    PYTHONPATH=src python bench/bench_motion.py [--repeat 5] [--plan PLAN.json]
"""

from __future__ import annotations

import argparse
import json
import time

#: (first, last, config) of the demo plan of tubular-outer (exact planner, mu1, h1 10, h2 0.05).
OUTER_STEPS = [(0, 6, 62), (7, 12, 50), (13, 41, 56), (42, 77, 1316), (78, 95, 7316),
               (96, 110, 7310), (111, 130, 4433), (131, 216, 957), (217, 234, 65),
               (235, 240, 50), (241, 269, 56), (270, 407, 1316), (408, 422, 7316),
               (423, 439, 7311), (440, 449, 4431)]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--plan", default=None, help="plan JSON of tubular-outer (rcdpr plan --out)")
    args = ap.parse_args()

    t0 = time.perf_counter()
    import toppra  # noqa: F401
    t_import = time.perf_counter() - t0

    from rcdpr.execution import motion as M
    from rcdpr.model import load_problem
    from rcdpr.path import build_path

    problem = load_problem("tubular-outer")
    path = build_path(problem.path, problem.task.rotation)
    if args.plan:
        with open(args.plan) as fh:
            plan = json.load(fh)
        source = args.plan
    else:
        plan = {"steps": [{"first": a, "last": b, "config": c} for a, b, c in OUTER_STEPS]}
        source = "embedded demo plan"
    lim = M.MotionLimits.from_problem(problem)

    t0 = time.perf_counter()
    mo = M.plan_motion(problem, plan, path, lim)
    t_first = time.perf_counter() - t0
    warm = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        mo = M.plan_motion(problem, plan, path, lim)
        warm.append(time.perf_counter() - t0)
    rows = [("import toppra (once per process)", t_import, ""),
            ("plan_motion, first call", t_first, ""),
            (f"plan_motion, warm (best of {args.repeat})", min(warm),
             f"{len(mo.runs)} runs, motion {mo.motion_time:.1f} s")]
    for rate in (100.0, 1000.0):
        t0 = time.perf_counter()
        samples = M.sample_plan(mo, 1.0 / rate)
        rows.append((f"sample_plan at {rate:g} Hz", time.perf_counter() - t0,
                     f"{sum(len(s) for s in samples)} samples"))

    print(f"tubular-outer, {path.n_points} path points, {len(plan['steps'])} steps "
          f"({source}); limits: platform {lim.platform_speed} m/s, {lim.platform_accel} m/s^2; "
          f"cables {lim.cable_speed:.3f} m/s, {lim.cable_accel} m/s^2\n")
    print("| step | wall [s] | result |\n|---|---:|---|")
    for lab, tt, res in rows:
        print(f"| {lab} | {tt:.3f} | {res} |")
    print(f"\ntarget: parameterizing the 450-point outer plan <= 1 s: "
          f"{'met' if min(warm) <= 1.0 and t_first <= 1.0 else 'NOT met'} "
          f"(first {t_first:.3f} s, warm {min(warm):.3f} s)")


if __name__ == "__main__":
    main()
