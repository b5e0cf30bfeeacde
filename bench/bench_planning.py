"""Benchmark of Steps VII-X and of the exact planner on an outer-case-sized synthetic map.

14,400 configurations (4 design parameters, 8 x 10 x 10 x 18 values, 8 cables whose exit
points each depend on one or two parameters, as in §4.1.2) x 450 path points. Every
configuration is feasible on one or two long runs whose position and length vary smoothly
with the parameters, plus noise: isolated feasible poses and short clusters (removed by
h1 = 20). Metrics vary smoothly along the path. Run:

    PYTHONPATH=src python bench/bench_planning.py [--seed 0]

Prints a markdown table of wall-clock times.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from rcdpr.fmap import FeasibilityMap
from rcdpr.planning import plan_exact, plan_paper
from rcdpr.plan_io import ArrayConfigurationSet
from rcdpr.selection import select_configurations

SHAPE = (8, 10, 10, 18)
N_P = 450
M = 8


def synthetic(seed=0):
    rng = np.random.default_rng(seed)
    n_c = int(np.prod(SHAPE))
    a, b, c, d = np.unravel_index(np.arange(n_c), SHAPE)
    # exit points: cable l depends on parameter l % 4 (and cables 4-7 also on the next one)
    par = np.stack([a, b, c, d], axis=1).astype(float)
    ep = np.zeros((n_c, M, 3))
    for l in range(M):
        p1 = par[:, l % 4]
        p2 = par[:, (l + 1) % 4] if l >= 4 else np.zeros(n_c)
        ep[:, l] = np.stack([np.cos(l) * 3 + 0.25 * p1, np.sin(l) * 2 + 0.25 * p2,
                             np.full(n_c, 3.4)], axis=1)
    i = np.arange(N_P)[None, :]
    start = ((a * 57 + b * 23 + c * 7) % N_P)[:, None]
    length = (30 + 6 * d + 5 * c)[:, None]
    f = ((i - start) % N_P) < length
    second = (d % 3 == 0)[:, None] & (((i - (start + 225)) % N_P) < length // 3)
    f |= second
    edge = np.abs(np.diff(f.astype(np.int8), axis=1, prepend=0)) > 0
    flip = rng.random(f.shape) < 0.002
    f ^= flip                                                  # isolated poses and holes
    for _ in range(3000):                                      # short clusters
        j, s = rng.integers(n_c), rng.integers(N_P - 15)
        f[j, s: s + rng.integers(2, 15)] = True
    del edge
    phase = (a + b + c + d)[:, None] * 0.3
    cap = np.where(f, 200 + 80 * np.sin(i / 40 + phase) + 3 * d[:, None], -np.inf)
    ten = np.where(f, 600 + 150 * np.cos(i / 55 + phase) - 4 * c[:, None], np.nan)
    err = np.where(f, 2e-4 + 5e-5 * np.sin(i / 30 + phase), np.nan)
    fm = FeasibilityMap(f, cap, ten, err, (~f).astype(np.uint8))
    return fm, ArrayConfigurationSet(ep, ("v1", "v2", "v3", "v4"), par)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    t = time.perf_counter()
    fm, cs = synthetic(args.seed)
    t_gen = time.perf_counter() - t
    rows = []
    t = time.perf_counter()
    sel = select_configurations(fm, 20, 0.25)
    rows.append(("Step VII selection (a-e)", time.perf_counter() - t, str(sel.summary()
                 | {"uncovered": None})))
    for obj in ("mu1", "mu2"):
        t = time.perf_counter()
        p = plan_paper(fm, obj, cs, selection=sel)
        tt = time.perf_counter() - t
        m = p.meta
        rows.append((f"paper {obj}: Steps VIII-X (graph {m['time_graph_s']:.2f} s, "
                     f"costs {m['time_costs_s']:.3f} s, search {m['time_search_s']:.3f} s)", tt,
                     f"{p.graph['n_nodes']} nodes, {p.graph['n_arcs']} arcs; "
                     f"mu1={p.costs['mu1']} mu2={p.costs['mu2']:.1f} mu4={p.costs['mu4']:.1f}"
                     f" mu5={p.costs['mu5']:.1f}"))
    for obj, kw in (("mu1", {}), ("mu2", {}),
                    ("mu2", {"budget": 20, "tradeoff_extra": 0})):
        t = time.perf_counter()
        p = plan_exact(fm, obj, cs, selection=sel, **kw)
        tt = time.perf_counter() - t
        lab = f"exact {obj}" + (f" budget {kw['budget']}" if kw else "")
        rows.append((lab, tt, f"{p.meta['n_states']} states, {p.meta['n_switch_subsets']} "
                     f"cable subsets; mu1={p.costs['mu1']} mu2={p.costs['mu2']:.1f}"))
    print(f"map: {fm.n_configs} x {fm.n_points}, generated in {t_gen:.1f} s\n")
    print("| step | time [s] | result |\n|---|---:|---|")
    for lab, tt, res in rows:
        print(f"| {lab} | {tt:.2f} | {res} |")


if __name__ == "__main__":
    main()
