"""Benchmark of the statics and wrench-feasibility kernels on the paper's outer case.

Per-pose times of cable_geometry, wrench_matrix, capacity_margin (fast, 1 thread and all
threads), capacity_margin_reference, one LP per required-wrench vertex, pycapacity's
hyper_plane_shift_method, min_norm_tensions (fast) and min_norm_tensions_qp (OSQP), and the
scaling of the fast kernels with the batch size. Prints markdown tables.

    PYTHONPATH=src python bench/bench_wrench.py [--max-batch 1000000] [--repeat 3]

The numba JIT time is reported separately: "cold" = compile with an empty cache (measured in a
subprocess with a temporary NUMBA_CACHE_DIR), "first call" = load from the on-disk cache
(cache=True) in this process.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from rcdpr.constraints import statics, wrench

WP = LP = 0.20
HP = 0.25
C0 = 0.035
LS = 7.0
ANCHORS = np.array([  # eqs. 25-32
    [-WP / 2 - C0, -LP / 2, -HP / 2], [-WP / 2, -LP / 2 - C0, HP / 2],
    [-WP / 2 - C0, LP / 2, -HP / 2], [-WP / 2, LP / 2 + C0, HP / 2],
    [WP / 2 + C0, LP / 2, -HP / 2], [WP / 2, LP / 2 + C0, HP / 2],
    [WP / 2 + C0, -LP / 2, -HP / 2], [WP / 2, -LP / 2 - C0, HP / 2]])
V13 = np.array([-2.10, -1.85, -1.60, -1.35, -1.10, 1.10, 1.35, 1.60, 1.85, 2.10])
V24 = np.array([0.10, 0.35, 0.60, 0.85, 1.10, 1.90, 2.15, 2.40, 2.65, 2.90, 3.15, 3.40])
TAU_MIN = np.zeros(8)
TAU_MAX = np.full(8, 6000.0)
W_G = np.array([0.0, 0.0, -310.0, 0.0, 0.0, 0.0])
VERTICES = np.array([W_G + [fx, fy, 0, 0, 0, 0] for fx in (-30.0, 30.0) for fy in (-30.0, 30.0)])
R_G = float(np.sqrt(np.mean(np.sum(ANCHORS ** 2, axis=1))))


def outer_batch(n: int, seed: int = 0):
    """Exit points (n, 8, 3) of random outer-case configurations (eqs. 33-40) and positions (n, 3)."""
    rng = np.random.default_rng(seed)
    v1, v2, v3, v4 = rng.choice(V13, n), rng.choice(V24, n), rng.choice(V13, n), rng.choice(V24, n)
    y = np.full(n, LS / 2)
    pts = [(v1, -y, v4), (v1, -y, v2), (v1, y, v4), (v1, y, v2), (v3, y, v4), (v3, y, v2), (v3, -y, v4), (v3, -y, v2)]
    A = np.stack([np.stack(p, axis=-1) for p in pts], axis=-2)
    t = np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-3, 3, n), rng.uniform(0.3, 3.3, n)])
    return A, t


def timeit(f, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


COLD_SNIPPET = r"""
import time, numpy as np, sys
sys.path.insert(0, {bench!r})
from bench_wrench import *
A, t = outer_batch(4096)  # above the serial threshold, so the parallel kernels run
g = statics.cable_geometry(A, t, np.eye(3), ANCHORS)
W = statics.wrench_matrix(g.unit, g.r)
for name, f in [("capacity_margin serial",
                 lambda: wrench.capacity_margin(W, TAU_MIN, TAU_MAX, VERTICES, R_G, threads=1)),
                ("capacity_margin parallel",
                 lambda: wrench.capacity_margin(W, TAU_MIN, TAU_MAX, VERTICES, R_G, threads=2)),
                ("min_norm_tensions serial", lambda: wrench.min_norm_tensions(W, W_G, TAU_MIN, TAU_MAX, threads=1)),
                ("min_norm_tensions parallel", lambda: wrench.min_norm_tensions(W, W_G, TAU_MIN, TAU_MAX, threads=2))]:
    t0 = time.perf_counter(); f(); print(name, time.perf_counter() - t0)
"""


def jit_times():
    """First-call times in a fresh interpreter with an empty cache (cold) and with the cache (warm)."""
    out = {}
    bench_dir = os.path.dirname(os.path.abspath(__file__))
    env = dict(os.environ)
    with tempfile.TemporaryDirectory() as tmp:
        for label, cache_dir in (("cold", tmp), ("warm", tmp)):  # second run reuses the first's cache
            env["NUMBA_CACHE_DIR"] = cache_dir
            res = subprocess.run([sys.executable, "-c", COLD_SNIPPET.format(bench=bench_dir)], env=env,
                                 capture_output=True, text=True, check=True)
            for line in res.stdout.strip().splitlines():
                name, value = line.rsplit(" ", 1)
                out.setdefault(name, {})[label] = float(value)
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-batch", type=int, default=1_000_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-jit", action="store_true", help="skip the cold-compile subprocesses")
    args = parser.parse_args()
    import numba

    nthreads = numba.get_num_threads()
    print(f"# bench_wrench: outer case, 8 cables, 4 required vertices; numba {numba.__version__}, "
          f"{nthreads} threads; load average at start {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores\n")

    if not args.no_jit:
        jt = jit_times()
        print("## numba JIT (first call, 4096 poses)\n")
        print("| kernel | cold compile [s] | load from cache [s] |")
        print("| --- | ---: | ---: |")
        for name, d in jt.items():
            print(f"| {name} | {d.get('cold', np.nan):.2f} | {d.get('warm', np.nan):.3f} |")
        print()

    n = 100_000
    A, t = outer_batch(n)
    R = np.eye(3)
    g = statics.cable_geometry(A, t, R, ANCHORS)
    W = statics.wrench_matrix(g.unit, g.r)
    # warm up every compiled path
    wrench.capacity_margin(W[:1000], TAU_MIN, TAU_MAX, VERTICES, R_G, threads=1)
    wrench.capacity_margin(W[:1000], TAU_MIN, TAU_MAX, VERTICES, R_G)
    wrench.min_norm_tensions(W[:1000], W_G, TAU_MIN, TAU_MAX, threads=1)
    wrench.min_norm_tensions(W[:1000], W_G, TAU_MIN, TAU_MAX)

    rows = []

    def row(name, n_poses, seconds, note=""):
        rows.append((name, n_poses, seconds / n_poses * 1e6, note))

    rep = args.repeat
    row("cable_geometry (numpy)", n, timeit(lambda: statics.cable_geometry(A, t, R, ANCHORS), rep))
    row("wrench_matrix (numpy)", n, timeit(lambda: statics.wrench_matrix(g.unit, g.r), rep))
    row("capacity_margin fast, 1 thread", n,
        timeit(lambda: wrench.capacity_margin(W, TAU_MIN, TAU_MAX, VERTICES, R_G, threads=1), rep))
    row(f"capacity_margin fast, {nthreads} threads", n,
        timeit(lambda: wrench.capacity_margin(W, TAU_MIN, TAU_MAX, VERTICES, R_G), rep))
    nr = 2000
    row("capacity_margin_reference (numpy, batched)", nr,
        timeit(lambda: wrench.capacity_margin_reference(W[:nr], TAU_MIN, TAU_MAX, VERTICES, R_G), 1))
    nl = 200
    row("LP per vertex (scipy HiGHS)", nl,
        timeit(lambda: wrench.wrench_feasible_lp(W[:nl], TAU_MIN, TAU_MAX, VERTICES), 1),
        "stops at the first infeasible vertex")
    try:
        from pycapacity.algorithms import hyper_plane_shift_method

        Wn = wrench.normalize_wrench_matrix(W[:100], R_G)
        X = -wrench.normalize_wrench(VERTICES, R_G)

        def pyc():
            for p in range(len(Wn)):
                H, d = hyper_plane_shift_method(Wn[p], TAU_MIN, TAU_MAX)
                H, d = np.asarray(H), np.asarray(d).ravel()
                np.min((d[:, None] - H @ X.T) / np.linalg.norm(H, axis=1)[:, None])

        row("pycapacity hyper_plane_shift_method + margin", 100, timeit(pyc, 1))
    except ImportError:
        pass
    row("min_norm_tensions fast, 1 thread", n,
        timeit(lambda: wrench.min_norm_tensions(W, W_G, TAU_MIN, TAU_MAX, threads=1), rep))
    row(f"min_norm_tensions fast, {nthreads} threads", n,
        timeit(lambda: wrench.min_norm_tensions(W, W_G, TAU_MIN, TAU_MAX), rep))
    nq = 200
    row("min_norm_tensions_qp (OSQP via qpsolvers)", nq,
        timeit(lambda: wrench.min_norm_tensions_qp(W[:nq], W_G, TAU_MIN, TAU_MAX), 1))

    print(f"## per pose (best of {rep} for batched kernels)\n")
    print("| function | poses | time per pose [µs] | note |")
    print("| --- | ---: | ---: | --- |")
    for name, npose, us, note in rows:
        print(f"| {name} | {npose} | {us:.3g} | {note} |")
    print()

    print("## scaling of the fast kernels with batch size (time per pose [µs], includes input checks)\n")
    sizes = [s for s in (1_000, 10_000, 100_000, 1_000_000) if s <= args.max_batch]
    print("| poses | margin 1 thr | margin all thr | tensions 1 thr | tensions all thr | total [s] margin all thr |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: |")
    for s in sizes:
        reps = int(np.ceil(s / n))
        Ws = np.concatenate([W] * reps)[:s] if reps > 1 else W[:s]
        r = max(1, rep if s <= 100_000 else 1)
        m1 = timeit(lambda: wrench.capacity_margin(Ws, TAU_MIN, TAU_MAX, VERTICES, R_G, threads=1), r)
        mp = timeit(lambda: wrench.capacity_margin(Ws, TAU_MIN, TAU_MAX, VERTICES, R_G), r)
        t1 = timeit(lambda: wrench.min_norm_tensions(Ws, W_G, TAU_MIN, TAU_MAX, threads=1), r)
        tp = timeit(lambda: wrench.min_norm_tensions(Ws, W_G, TAU_MIN, TAU_MAX), r)
        print(f"| {s} | {m1 / s * 1e6:.3g} | {mp / s * 1e6:.3g} | {t1 / s * 1e6:.3g} | {tp / s * 1e6:.3g} | {mp:.3g} |")
        Ws = None  # free the batch before the next size
    print(f"\nload average at end: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores "
          "(other processes compete for the cores: compare the 1-thread rows)")


if __name__ == "__main__":
    main()
