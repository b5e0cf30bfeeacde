"""Benchmark of Steps VII-X and of the exact planner on an outer-case-sized synthetic map.

14,400 configurations (4 design parameters, 8 x 10 x 10 x 18 values, 8 cables whose exit
points each depend on one or two parameters, as in §4.1.2) x 450 path points. Every
configuration is feasible on one or two long runs whose position and length vary smoothly
with the parameters, plus noise: isolated feasible poses and short clusters (removed by
h1 = 20). Metrics vary smoothly along the path. Run:

    scripts/rcdpr-env python bench/bench_planning.py [--seed 0] \
        [--map /tmp/x/tubular-outer-map.npz --case tubular-outer]

(``rcdpr map tubular-outer --out /tmp/x`` writes the real map). Prints markdown tables of
wall-clock and CPU times (the compiled kernels are loaded before timing).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from rcdpr.mapping.fmap import FeasibilityMap
from rcdpr.planning import plan_exact, plan_paper
from rcdpr.io.plan_io import ArrayConfigurationSet
from rcdpr.planning.selection import select_configurations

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


def warm_up():
    """Load the compiled kernels (numba cache) on a tiny map, outside the timings."""
    f = np.ones((2, 6), bool)
    fm = FeasibilityMap(f, np.ones(f.shape), np.ones(f.shape), np.ones(f.shape),
                        np.zeros(f.shape, np.uint8))
    cs = ArrayConfigurationSet(np.zeros((2, M, 3)), ("v1",), np.zeros((2, 1)))
    for obj in ("mu1", "mu5"):
        plan_paper(fm, obj, cs, h1=1, h2=0.0, budget=1)
        plan_exact(fm, obj, cs, h1=1, h2=0.0, budget=1)


def timed(fn):
    """(result, wall [s], CPU of this process [s]); the CPU time shows the work when other
    processes share the 2 cores."""
    t, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - t, time.process_time() - c


def exact_rows(fm, cs, sel, runs):
    rows = []
    for obj, kw in runs:
        p, tt, cpu = timed(lambda: plan_exact(fm, obj, cs, selection=sel, **kw))
        lab = f"exact {obj}" + (f" budget {kw['budget']} {kw.get('budget_kind', 'changes')}"
                                if "budget" in kw else "")
        if "budget" in kw:
            b = [t["budget"] for t in p.tradeoff]
            lab += f" + trade-off curve {b[0]}..{b[-1]}" if b else ""
        rows.append((lab, tt, cpu, f"{p.meta['n_states']} states, {p.meta['n_switch_subsets']} "
                     f"cable subsets (search {p.meta['time_search_s']:.2f} s); "
                     f"mu1={p.costs['mu1']} rec={p.costs['n_reconfigurations']} "
                     f"mu2={p.costs['mu2']:.1f}"))
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--map", help="also plan on a real map (npz of `rcdpr map`)")
    ap.add_argument("--case", default="tubular-outer", help="case of --map (exit points)")
    args = ap.parse_args()
    t = time.perf_counter()
    fm, cs = synthetic(args.seed)
    t_gen = time.perf_counter() - t
    rows = []
    sel, tt, cpu = timed(lambda: select_configurations(fm, 20, 0.25))
    rows.append(("Step VII selection (a-e)", tt, cpu, str(sel.summary() | {"uncovered": None})))
    warm_up()
    for obj in ("mu1", "mu2", "lex:mu1,mu2", "mu5"):
        p, tt, cpu = timed(lambda: plan_paper(fm, obj, cs, selection=sel))
        m = p.meta
        rows.append((f"paper {obj}: Steps VIII-X (graph {m['time_graph_s']:.2f} s, "
                     f"costs {m['time_costs_s']:.2f} s, search {m['time_search_s']:.2f} s)", tt,
                     cpu, f"{p.graph['n_nodes']} nodes, {p.graph['n_arcs']} arcs; "
                     f"mu1={p.costs['mu1']} mu2={p.costs['mu2']:.1f} mu4={p.costs['mu4']:.1f}"
                     f" mu5={p.costs['mu5']:.1f}"))
        del p
    rows += exact_rows(fm, cs, sel, (
        ("mu1", {}), ("mu2", {}), ("mu2", {"budget": 20, "tradeoff_extra": 0}),
        ("mu2", {"budget": 30, "budget_kind": "reconfigurations", "tradeoff_extra": 0})))
    print(f"synthetic map: {fm.n_configs} x {fm.n_points}, generated in {t_gen:.1f} s\n")
    print("| step | wall [s] | CPU [s] | result |\n|---|---:|---:|---|")
    for lab, tt, cpu, res in rows:
        print(f"| {lab} | {tt:.2f} | {cpu:.2f} | {res} |")
    if args.map:
        from rcdpr.model import load_problem
        from rcdpr.io.plan_io import load_map

        fm, _ = load_map(args.map)
        cs = load_problem(args.case).configurations()
        sel, tt, cpu = timed(lambda: select_configurations(fm, 10, 0.05))
        rows = [("Step VII selection (h1 = 10, h2 = 0.05)", tt, cpu,
                 str(sel.summary() | {"uncovered": None}))]
        rows += exact_rows(fm, cs, sel, (
            ("mu2", {}),
            ("mu2", {"budget": 20, "budget_kind": "reconfigurations", "tradeoff_extra": 0}),
            ("mu2", {"budget": 30, "budget_kind": "reconfigurations", "tradeoff_extra": 0}),
            ("mu2", {"budget": 150, "budget_kind": "changes", "tradeoff_extra": 0}),
            ("weighted:mu1=1,mu2=1", {"budget": 30, "budget_kind": "reconfigurations",
                                      "tradeoff_extra": 0})))
        print(f"\nreal map {args.map}: {fm.n_configs} x {fm.n_points}\n")
        print("| step | wall [s] | CPU [s] | result |\n|---|---:|---:|---|")
        for lab, tt, cpu, res in rows:
            print(f"| {lab} | {tt:.2f} | {cpu:.2f} | {res} |")


if __name__ == "__main__":
    main()
