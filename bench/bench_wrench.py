"""Benchmark of the statics and wrench-feasibility kernels on the paper's outer case.

Per-pose times of cable_geometry, wrench_matrix, capacity_margin (fast, 1 thread and all
threads), capacity_margin_reference, one LP per required-wrench vertex, pycapacity's
hyper_plane_shift_method, min_norm_tensions (fast) and min_norm_tensions_qp (OSQP), and the
scaling of the fast kernels with the batch size. Prints markdown tables.

    PYTHONPATH=src python bench/bench_wrench.py [--max-batch 1000000] [--repeat 3] [--only-m]

Then a per-m table (m = 6, 8, 10, 12, 16, 20 cables, a generic suspended robot): capacity margin
and minimum-norm tensions, fast kernels against the references (numpy per-subset SVD, OSQP per
pose -- the code paths every m > 8 pose took before the any-m kernels) and pycapacity, with the
C(m, 5) work ratio. Times: "CPU" is the thread CPU time of the 1-thread kernel (insensitive to
other jobs on a shared machine), "wall" the wall time with all threads.

The numba JIT time is reported separately: "cold" = compile with an empty cache (measured in a
subprocess with a temporary NUMBA_CACHE_DIR), "first call" = load from the on-disk cache
(cache=True) in this process.
"""

from __future__ import annotations

import argparse
import math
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


def ring_robot(m: int, n: int, seed: int = 0):
    """A generic suspended robot with m cables and n random poses: W (n, 6, m), bounds, vertices, r_g.

    Exit points alternate between a ring at 4 m and one at 0.3 m (radius 2 m, 0.2 m noise per
    pose); anchors on a 0.2 m platform ring, twisted +-25 deg; 80 kg; 4 required vertices
    (fx, fy = +-30 N); bounds 10..(20..2000 N scaled with 8 / m so every m has both outcomes).
    """
    rng = np.random.default_rng(seed)
    ang = np.deg2rad(np.arange(m) * 360 / m)
    high = np.arange(m) % 3 != 1
    A0 = np.column_stack([2.0 * np.cos(ang), 2.0 * np.sin(ang), np.where(high, 4.0, 0.3)])
    angb = ang + np.deg2rad(25) * (-1.0) ** np.arange(m)
    b = np.column_stack([0.2 * np.cos(angb), 0.2 * np.sin(angb), np.where(high, 0.1, -0.1)])
    A = A0 + rng.normal(0, 0.2, (n, m, 3))
    t = np.column_stack([rng.uniform(-1.2, 1.2, n), rng.uniform(-1.2, 1.2, n), rng.uniform(1.2, 2.8, n)])
    g = statics.cable_geometry(A, t, np.eye(3), b)
    lo = np.full(m, 10.0)
    hi = lo + 2000.0 * (8.0 / m) ** 1.5
    wg = np.array([0.0, 0.0, -80 * 9.81, 0.0, 0.0, 0.0])
    verts = np.array([wg + [fx, fy, 0, 0, 0, 0] for fx in (-30.0, 30.0) for fy in (-30.0, 30.0)])
    rg = float(np.sqrt(np.mean(np.sum(b ** 2, axis=1))))
    return statics.wrench_matrix(g.unit, g.r), lo, hi, verts, wg, rg


def cpu_time(f, repeat):
    """Best thread CPU time of ``f()`` over ``repeat`` runs [s] (1-thread kernels)."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.thread_time()
        f()
        best = min(best, time.thread_time() - t0)
    return best


def per_m_table(repeat: int, ms=(6, 8, 10, 12, 16, 20)):
    """Per-m markdown table of the capacity margin and tension kernels (see the module docstring)."""
    import warnings

    try:
        from pycapacity.algorithms import hyper_plane_shift_method
    except ImportError:  # pragma: no cover
        hyper_plane_shift_method = None
    print("## any cable count m: µs per pose, fast kernels vs references\n")
    print(f"Generic suspended robot (`ring_robot`), 4 required vertices; load average at start "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores. Margin reference = numpy SVD per "
          "5-column subset, tensions reference = one OSQP problem per pose: before the any-m "
          "kernels every m > 8 pose took these two paths. pycapacity = "
          "`hyper_plane_shift_method` + the margin over the vertices, one pose at a time.\n")
    print("| m | C(m, 5) | ratio to m = 8 | margin fast CPU 1 thr | margin fast wall all thr | "
          "margin sign-only wall | margin reference | pycapacity | tensions fast CPU 1 thr | "
          "tensions fast wall all thr | tensions OSQP | feasible | max abs diff margin / tensions |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
    for m in ms:
        facets = math.comb(m, 5)
        n = int(min(20_000, max(100, 3e6 / facets)))
        W, lo, hi, verts, wg, rg = ring_robot(m, n, seed=m)
        margin = lambda Wb, **kw: wrench.capacity_margin(Wb, lo, hi, verts, rg, **kw)  # noqa: E731
        tens = lambda Wb, **kw: wrench.min_norm_tensions(Wb, wg, lo, hi, **kw)  # noqa: E731
        margin(W[:8], threads=1)
        margin(W[:8], sign_only=True)
        margin(W)  # compile / load every path first
        tens(W[:8], threads=1)
        tens(W)
        m1 = cpu_time(lambda: margin(W, threads=1), repeat) / n
        mp = timeit(lambda: margin(W), repeat) / n
        ms_ = timeit(lambda: margin(W, sign_only=True), repeat) / n
        n_ref = int(max(2, min(500, 3e4 / facets)))
        S = margin(W[:n_ref])
        t0 = time.perf_counter()
        Sr = wrench.capacity_margin_reference(W[:n_ref], lo, hi, verts, rg)
        mref = (time.perf_counter() - t0) / n_ref
        fin = np.isfinite(Sr)
        dm = float(np.max(np.abs(S[fin] - Sr[fin]))) if fin.any() else float("nan")
        pyc = float("nan")
        if hyper_plane_shift_method is not None:
            n_pyc = int(max(1, min(50, 2000 / facets)))
            Wn = wrench.normalize_wrench_matrix(W[:n_pyc], rg)
            X = -wrench.normalize_wrench(verts, rg)
            t0 = time.perf_counter()
            for p in range(n_pyc):
                H, d = hyper_plane_shift_method(Wn[p], lo, hi)
                H, d = np.asarray(H), np.asarray(d).ravel()
                np.min((d[:, None] - H @ X.T) / np.linalg.norm(H, axis=1)[:, None])
            pyc = (time.perf_counter() - t0) / n_pyc
        nt = max(n, 20_000)
        Wt = np.concatenate([W] * int(np.ceil(nt / n)))[:nt]
        t1 = cpu_time(lambda: tens(Wt, threads=1), repeat) / nt
        tp = timeit(lambda: tens(Wt), repeat) / nt
        nq = 100
        tau, ok = tens(W[:nq])
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            tq, okq = wrench.min_norm_tensions_qp(W[:nq], wg, lo, hi)
        tqp = (time.perf_counter() - t0) / nq
        both = ok & okq
        dt = float(np.max(np.abs(tau[both] - tq[both]))) if both.any() else float("nan")
        feas = float(np.mean(S > 0))
        print(f"| {m} | {facets:,} | {facets / 56:.3g} | {m1 * 1e6:.3g} | {mp * 1e6:.3g} | {ms_ * 1e6:.3g} | "
              f"{mref * 1e6:,.0f} | {pyc * 1e6:,.0f} | {t1 * 1e6:.3g} | {tp * 1e6:.3g} | {tqp * 1e6:,.0f} | "
              f"{100 * feas:.0f} % | {dm:.1e} N / {dt:.1e} N |")
    print(f"\nload average at end: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores. The margin "
          "difference is against the numpy reference (N, normalized units of eq. 21), the tension "
          "difference against OSQP (its tolerance 1e-10 relative, polished).\n")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-batch", type=int, default=1_000_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-jit", action="store_true", help="skip the cold-compile subprocesses")
    parser.add_argument("--only-m", action="store_true", help="only the per-m table")
    args = parser.parse_args()
    if args.only_m:
        return per_m_table(args.repeat)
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
          "(other processes compete for the cores: compare the 1-thread rows)\n")
    per_m_table(args.repeat)


if __name__ == "__main__":
    main()
