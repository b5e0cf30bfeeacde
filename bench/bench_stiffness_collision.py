"""Per-pose cost of the elasto-static and interference checks (paper §2.3, §3.5.2-3.5.4).

Prints a markdown table: for batches of poses of the paper's outer case (8 cables, eqs. 25-40),
the time per pose of

* K + pose errors over the 4 process vertices (eqs. 4, 8, 9),
* the cable-cable minimum distance over the 28 pairs (eq. 7),
* the cable-environment distance of the 8 cables against 20 capsules (§3.5.3),

for the numpy reference and the numba kernels (serial = calling thread only; parallel = all
numba threads). Usage::

    PYTHONPATH=src python bench/bench_stiffness_collision.py [--sizes 1e3,1e4,1e5,1e6]
        [--numpy-max 1e5] [--threads N]
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np
from scipy.spatial.transform import Rotation

from rcdpr.constraints.collision import cable_cable_min_distance, segments_capsules_min_distance
from rcdpr.constraints.stiffness import stiffness_pose_errors

LS = 7.0
ANCHORS = np.array([[-0.135, -0.1, -0.125], [-0.1, -0.135, 0.125], [-0.135, 0.1, -0.125], [-0.1, 0.135, 0.125],
                    [0.135, 0.1, -0.125], [0.1, 0.135, 0.125], [0.135, -0.1, -0.125], [0.1, -0.135, 0.125]])
V13 = [-2.10, -1.85, -1.60, -1.35, -1.10, 1.10, 1.35, 1.60, 1.85, 2.10]
V24 = [0.10, 0.35, 0.60, 0.85, 1.10, 1.90, 2.15, 2.40, 2.65, 2.90, 3.15, 3.40]
VERTICES = np.array([[fx, fy, 0, 0, 0, 0] for fx in (-30.0, 30.0) for fy in (-30.0, 30.0)])


def poses(n, seed=0):
    rng = np.random.default_rng(seed)
    v1, v2, v3, v4 = rng.choice(V13, n), rng.choice(V24, n), rng.choice(V13, n), rng.choice(V24, n)
    h = np.full(n, LS / 2)
    A = np.stack([np.stack(c, -1) for c in [(v1, -h, v4), (v1, -h, v2), (v1, h, v4), (v1, h, v2),
                                            (v3, h, v4), (v3, h, v2), (v3, -h, v4), (v3, -h, v2)]], 1)
    t = rng.uniform([-1.5, -2.5, 0.3], [1.5, 2.5, 3.0], (n, 3))
    R = Rotation.from_rotvec(rng.normal(size=(n, 3)) * 0.1).as_matrix()
    r = np.einsum("nij,mj->nmi", R, ANCHORS)
    B = t[:, None] + r
    vec = A - B
    length = np.linalg.norm(vec, axis=-1)
    tau = rng.uniform(10, 3000, (n, 8))
    return A, B, (r, vec / length[..., None], length), tau


def timed(fn, n, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best / n * 1e6  # us per pose


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1e3,1e4,1e5,1e6")
    ap.add_argument("--numpy-max", type=float, default=1e5, help="largest batch for the numpy reference")
    ap.add_argument("--threads", type=int, default=None, help="numba threads for the parallel runs")
    args = ap.parse_args()
    if args.threads:
        numba.set_num_threads(args.threads)
    sizes = [int(float(s)) for s in args.sizes.split(",")]
    rng = np.random.default_rng(1)
    caps = (rng.uniform([-3, -3, 0], [3, 3, 3], (20, 3)), rng.uniform([-3, -3, 0], [3, 3, 3], (20, 3)),
            rng.uniform(0.05, 0.3, 20))
    # JIT warm-up (compilation is cached on disk, but not timed either way)
    A, B, geo, tau = poses(64)
    for par in (True, False):
        stiffness_pose_errors(geo, tau, 252e3, VERTICES, parallel=par)
        cable_cable_min_distance(A, B, parallel=par)
        segments_capsules_min_distance(A, B, *caps, parallel=par)

    rows = []
    for n in sizes:
        A, B, geo, tau = poses(n)
        repeat = 20 if n <= 10_000 else (3 if n <= 100_000 else 1)  # best-of: the machine is shared
        tasks = {
            "K + pose errors (4 vertices)": lambda backend, par: stiffness_pose_errors(
                geo, tau, 252e3, VERTICES, backend=backend, parallel=par),
            "cable-cable min (28 pairs)": lambda backend, par: cable_cable_min_distance(
                A, B, backend=backend, parallel=par),
            "cables vs 20 capsules (160 pairs)": lambda backend, par: segments_capsules_min_distance(
                A, B, *caps, backend=backend, parallel=par),
        }
        for name, fn in tasks.items():
            t_np = (timed(lambda: fn("numpy", False), n, repeat) if n <= args.numpy_max else float("nan"))
            t_ser = timed(lambda: fn("numba", False), n, repeat)
            t_par = timed(lambda: fn("numba", True), n, repeat)
            rows.append((name, n, t_np, t_ser, t_par))

    print(f"numba threads (parallel column): {numba.get_num_threads()}\n")
    print("| check | poses | numpy [us/pose] | numba serial [us/pose] | numba parallel [us/pose] | numpy / serial |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, n, t_np, t_ser, t_par in rows:
        np_cell, ratio = (f"{t_np:.2f}", f"{t_np / t_ser:.0f}x") if np.isfinite(t_np) else ("-", "-")
        print(f"| {name} | {n:.0e} | {np_cell} | {t_ser:.3f} | {t_par:.3f} | {ratio} |")


if __name__ == "__main__":
    main()
