"""Benchmark of the feasibility-map engine on the paper's outer case (§3.6, §4.4, Table 4).

Measures, each in a fresh subprocess (so that peak RSS is the computing process's own):

* the full outer map, 14,400 configurations x 450 path points, all four constraints, from a
  cold cache (empty temporary store): wall time, evaluations per second, peak RSS — for
  ``metrics="all"`` (every metric and failure bit at every pose) and ``metrics="culled"``
  (the expensive stages only where the cheap constraints pass; same F);
* the cached load of that map from the store;
* two user robots of examples/cells/ (not the paper's): the 12-cable cell (540 x 245, an STL
  machine and a cabinet) and the 16-cable ring robot (16 x 200), culled mode as the CLI, cold,
  fresh process each, with their wall and CPU time as a ratio to the outer map's of this run;
* the time estimate's sample (:func:`rcdpr.mapping.engine.measure_pose_cost`) reused as map
  rows, as the engine does, against the same sample thrown away (its rows computed again by
  the chunks), on the outer case and the 12-cable cell: :data:`SAMPLE_ROUNDS` interleaved
  rounds, cold, fresh process each;

and, in this process, on the same 200 sampled (configuration, point) poses:

* a straightforward per-pose reference: numpy geometry per pose, one scipy ``linprog`` (HiGHS)
  feasibility LP per required-wrench vertex, minimum-norm tensions by OSQP, the numpy stiffness
  / pose-error reference, 28 segment distances and the environment distance, in Python loops;
  it must agree with the map on F;
* pycapacity's ``hyper_plane_shift_method`` plus the margin over the vertices (capacity
  margin only).

Prints markdown tables. ``PYTHONPATH=src python bench/bench_map.py [--quick] [--sample-only]``
(``--quick`` subsamples the path 10x for a smoke run; ``--sample-only``: only the sample
comparison).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import warnings

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
SRC = os.path.join(ROOT, "src")


#: The user robots of the map benchmark (examples/cells/), with their targets: map wall time
#: at most this ratio of the bundled outer map's in the same run.
USER_CELLS = (("12-cable cell (examples/cells/cell12)", "examples/cells/cell12/cell12.yaml", 1.0),
              ("16-cable ring (examples/cells/ring16)", "examples/cells/ring16/ring16.yaml", 0.5))

#: Rounds of the sample comparison (each: reused and thrown away, in alternating order).
SAMPLE_ROUNDS = 3


def _child(mode, cache, step, problem="tubular-outer", sample="reuse"):
    """Runs in a subprocess: compute (or load) the map, print one JSON line.

    ``sample="discard"``: the time sample's rows are thrown away (computed again as chunks).
    """
    import dataclasses
    import resource

    from rcdpr.mapping import engine
    from rcdpr.mapping.key import MapSettings
    from rcdpr.mapping.store import MapStore
    from rcdpr.model import load_problem

    measure, sampled = engine.measure_pose_cost, []

    def measuring(*args, **kwargs):
        got = measure(*args, **kwargs)
        sampled.append(sum(e - s for s, e in got.ranges))
        return got if sample == "reuse" else dataclasses.replace(got, rows=[])

    engine.measure_pose_cost = measuring

    p = load_problem(problem)
    path = p.discretized_path()
    if step > 1:
        import types

        path = types.SimpleNamespace(positions=path.positions[::step], rotations=path.rotations[::step])
    t0 = time.perf_counter()
    fm = engine.compute_map(p, path, store=MapStore(cache), settings=MapSettings(metrics=mode))
    wall = time.perf_counter() - t0
    usage = resource.getrusage(resource.RUSAGE_SELF)
    rss = usage.ru_maxrss * 1024  # Linux: KiB
    cpu = usage.ru_utime + usage.ru_stime  # whole process (imports, loading, the map)
    t1 = time.perf_counter()
    MapStore(cache).load(fm.key)  # the HDF5 read + integrity checks alone
    load = time.perf_counter() - t1
    print(json.dumps({"wall": wall, "rss": rss, "cpu": cpu, "load": load, "cache_hit": fm.meta["cache_hit"],
                      "shape": list(fm.feasible.shape), "feasible": float(fm.feasible.mean()),
                      "chunk_size": fm.meta.get("chunk_size"), "workers": fm.meta.get("workers"),
                      "prepare": fm.meta.get("prepare_seconds"), "key": fm.key,
                      "estimated": fm.meta.get("estimated_seconds"),
                      "sampled_rows": sum(sampled), "chunks": fm.meta.get("chunks_computed")}))


def run_child(mode, cache, step, problem="tubular-outer", sample="reuse"):
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    env.setdefault("RCDPR_TIME_LIMIT", "0")  # a benchmark measures; admission is not under test
    out = subprocess.run([sys.executable, __file__, "--child", mode, "--cache", cache, "--step", str(step),
                          "--problem", problem, "--sample", sample], env=env, capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def sample_comparison(tmp, step):
    """Markdown: map wall time with the time sample's rows reused vs thrown away."""
    cases = (("bundled outer case", "tubular-outer"),
             ("12-cable cell", os.path.join(ROOT, USER_CELLS[0][1])))
    load0 = os.getloadavg()
    runs = {}
    for r in range(SAMPLE_ROUNDS):
        for label, problem in cases:
            for how in (("reuse", "discard") if r % 2 == 0 else ("discard", "reuse")):
                cache = os.path.join(tmp, f"sample-{how}-{r}-{os.path.basename(problem)}")
                runs.setdefault((label, how), []).append(
                    (run_child("culled", cache, step, problem, how), os.getloadavg()[0]))
    load1 = os.getloadavg()
    lines = ["## The time estimate's sample: its rows reused as map rows vs thrown away\n",
             f"Culled mode, cold (empty store), fresh process each, {SAMPLE_ROUNDS} rounds, the two "
             "ways alternating; load average {:.2f} / {:.2f} / {:.2f} before, {:.2f} / {:.2f} / "
             "{:.2f} after (shared machine).\n".format(*load0, *load1),
             "| map | sample rows | round | wall [s] | CPU [s] | load at end | rows sampled | "
             "chunks | estimate [s] |",
             "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for (label, how), got in runs.items():
        for r, (u, load) in enumerate(got, 1):
            lines.append(f"| {label} ({u['shape'][0]} x {u['shape'][1]}) | {how} | {r} | "
                         f"{u['wall']:.2f} | {u['cpu']:.2f} | {load:.1f} | {u['sampled_rows']} | "
                         f"{u['chunks']} | {u['estimated']:.1f} |")
    lines.append("")
    for label, _ in cases:
        reuse = np.median([u["wall"] for u, _ in runs[(label, "reuse")]])
        discard = np.median([u["wall"] for u, _ in runs[(label, "discard")]])
        cpu_r = np.median([u["cpu"] for u, _ in runs[(label, "reuse")]])
        cpu_d = np.median([u["cpu"] for u, _ in runs[(label, "discard")]])
        lines.append(f"- {label}: median wall {reuse:.2f} s reused vs {discard:.2f} s thrown away "
                     f"(**{discard - reuse:+.2f} s** saved), CPU {cpu_r:.2f} vs {cpu_d:.2f} s.")
    lines.append("\nThrown away: the same sample, its rows then computed again by the chunks "
                 "(what a sample apart from the map costs). That the maps are equal bit for bit "
                 "is a test (tests/test_progress.py).\n")
    return "\n".join(lines)


def reference_pose(problem, j, t, R):
    """Every constraint of one pose, plainly (the 'straightforward per-pose reference')."""
    import scipy.sparse as sp
    from qpsolvers import solve_qp
    from scipy.optimize import linprog

    from rcdpr.constraints import collision, stiffness

    rob, task = problem.robot, problem.task
    A = problem.configurations().exit_points([j])[0]
    m = A.shape[0]
    B = np.array([t + R @ b for b in rob.anchors])
    r = B - t
    vec = A - B
    length = np.array([np.linalg.norm(v) for v in vec])
    u = vec / length[:, None]
    W = np.zeros((6, m))
    for i in range(m):
        W[:3, i] = u[i]
        W[3:, i] = np.cross(r[i], u[i])
    wrench_ok = True
    for w in task.required_wrench_vertices():  # one feasibility LP per vertex
        res = linprog(np.zeros(m), A_eq=W, b_eq=-w, bounds=list(zip(rob.tension_min, rob.tension_max)),
                      method="highs")
        if res.status != 0:
            wrench_ok = False
            break
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tau = solve_qp(sp.eye(m, format="csc"), np.zeros(m), A=sp.csc_matrix(W), b=-task.weight_wrench(),
                       lb=rob.tension_min, ub=rob.tension_max, solver="osqp", eps_abs=1e-10, eps_rel=1e-10,
                       max_iter=200000, polishing=True, verbose=False)
    pose_ok = False
    w_g = task.weight_wrench()
    if tau is not None and np.max(np.abs(W @ tau + w_g)) < 1e-6 * (1 + np.abs(w_g).max() + np.max(rob.tension_max)):
        K = stiffness.stiffness_matrix((r[None], u[None], length[None]), np.clip(tau, 0, None)[None],
                                       rob.cable_stiffness(length[None]))
        pe = stiffness.pose_errors(K, task.process_wrench_vertices())
        pose_ok = bool(stiffness.pose_error_ok(pe.max_abs_dt, pe.max_abs_dphi, task.position_error_max,
                                               task.orientation_error_max)[0])
    dcc = np.inf
    for a in range(m):
        for b in range(a + 1, m):
            dcc = min(dcc, float(collision.segment_distance(A[a], B[a], A[b], B[b])))
    denv = min(float(collision.environment_min_distance(A[i], B[i], problem.environment)) for i in range(m))
    return wrench_ok and pose_ok and dcc >= rob.cable_diameter and denv >= rob.cable_diameter / 2


def pycapacity_margin(W, tau_min, tau_max, verts, r_g):
    from pycapacity.algorithms import hyper_plane_shift_method

    from rcdpr.constraints import wrench

    Wn = wrench.normalize_wrench_matrix(W, r_g)
    X = -wrench.normalize_wrench(verts, r_g)
    out = np.empty(len(Wn))
    for p in range(len(Wn)):
        H, d = hyper_plane_shift_method(Wn[p], tau_min, tau_max)
        H, d = np.asarray(H), np.asarray(d).ravel()
        out[p] = np.min((d[:, None] - H @ X.T) / np.linalg.norm(H, axis=1)[:, None])
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--child", default=None)
    ap.add_argument("--cache", default=None)
    ap.add_argument("--step", type=int, default=1)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--problem", default="tubular-outer")
    ap.add_argument("--sample", default="reuse", choices=("reuse", "discard"))
    ap.add_argument("--sample-only", action="store_true",
                    help="only the comparison of the time sample reused / thrown away")
    a = ap.parse_args()
    if a.child:
        return _child(a.child, a.cache, a.step, a.problem, a.sample)
    if a.sample_only:
        with tempfile.TemporaryDirectory(prefix="rcdpr-bench-") as tmp:
            print(sample_comparison(tmp, 10 if a.quick else 1))
        return

    sys.path.insert(0, SRC)
    from rcdpr.mapping import engine
    from rcdpr.constraints import statics
    from rcdpr.model import load_problem

    step = 10 if a.quick else 1
    rows = []
    with tempfile.TemporaryDirectory(prefix="rcdpr-bench-") as tmp:
        for mode in ("culled", "all"):
            cache = os.path.join(tmp, mode)
            cold = run_child(mode, cache, step)
            warm = run_child(mode, cache, step)
            rows.append((mode, cold, warm))
        users = []
        for label, rel, target in USER_CELLS:
            cache = os.path.join(tmp, os.path.basename(rel))
            users.append((label, target, run_child("culled", cache, step, os.path.join(ROOT, rel))))
        samples = sample_comparison(tmp, step)
        # the map itself, for the comparison on sampled poses
        from rcdpr.mapping.key import MapSettings
        from rcdpr.mapping.store import MapStore

        p = load_problem("tubular-outer")
        path = p.discretized_path()
        if step > 1:
            import types

            path = types.SimpleNamespace(positions=path.positions[::step], rotations=path.rotations[::step])
        fm = engine.compute_map(p, path, store=MapStore(os.path.join(tmp, "all")),
                                settings=MapSettings(metrics="all"))
    n_c, n_p = fm.feasible.shape
    n_eval = n_c * n_p
    rng = np.random.default_rng(0)
    ns = a.samples
    j = rng.integers(0, n_c, ns)
    i = rng.integers(0, n_p, ns)
    t0 = time.perf_counter()
    ref = np.array([reference_pose(p, int(jj), path.positions[ii], path.rotations[ii]) for jj, ii in zip(j, i)])
    t_ref = (time.perf_counter() - t0) / ns
    agree = int(np.sum(ref == fm.feasible[j, i]))
    exits = p.configurations().exit_points(j)
    g = statics.cable_geometry(exits, path.positions[i], path.rotations[i], p.robot.anchors)
    W = statics.wrench_matrix(g.unit, g.r)
    r = p.robot
    t0 = time.perf_counter()
    pm = pycapacity_margin(W, r.tension_min, r.tension_max, p.task.required_wrench_vertices(), r.radius_of_gyration)
    t_pyc = (time.perf_counter() - t0) / ns
    pyc_agree = int(np.sum((pm > 0) == (fm.capacity_margin[j, i] > 0)))
    load = os.getloadavg()

    print("## Feasibility map of the outer case (14,400 configurations x 450 points, 4 constraints)\n")
    print(f"Map: {n_c} x {n_p} = {n_eval:,} (configuration, point) evaluations; "
          f"load average at the end {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f} (shared machine).\n")
    print("| metrics mode | cold wall [s] | evaluations / s | peak RSS [GB] | chunk x workers | "
          "cache hit: compute_map [s] | store.load alone, again [s] | feasible |")
    print("| --- | ---: | ---: | ---: | --- | ---: | ---: | ---: |")
    for mode, cold, warm in rows:
        print(f"| {mode} | {cold['wall']:.1f} | {n_eval / cold['wall']:,.0f} | {cold['rss'] / 1e9:.2f} | "
              f"{cold['chunk_size']} x {cold['workers']} | {warm['wall']:.2f}"
              f"{'' if warm['cache_hit'] else ' (MISS!)'} | {warm['load']:.2f} | {100 * cold['feasible']:.2f} % |")
    best = min(c["wall"] for _, c, _ in rows)
    t_map = best / n_eval
    print()
    print("Cold = empty store, fresh process (includes numba cache loading, path discretization, "
          "per-exit-point preparation and writing the store). The cache hit is the whole "
          "compute_map call: path discretization, content key, store.load.\n")
    if step == 1:
        print(f"Paper (Table 4, Step VI, i7-3630QM): 142,335 s; here {best:.1f} s "
              f"({142335 / best:,.0f}x).\n")
    else:
        print(f"(--quick: path subsampled {step}x)\n")
    outer = dict(rows[0][1])  # culled, cold: the CLI's default mode
    print("## User robots with more cables (examples/cells/), culled mode, cold, fresh process\n")
    print("| robot | map | poses | wall [s] | poses / s | CPU [s] | wall / outer map | CPU / outer map | "
          "target (wall) | feasible |")
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    print(f"| bundled outer case (8 cables), same run | {outer['shape'][0]} x {outer['shape'][1]} | {n_eval:,} | "
          f"{outer['wall']:.1f} | {n_eval / outer['wall']:,.0f} | {outer['cpu']:.1f} | 1 | 1 | | "
          f"{100 * outer['feasible']:.2f} % |")
    for label, target, u in users:
        nu = u["shape"][0] * u["shape"][1]
        rw, rc = u["wall"] / outer["wall"], u["cpu"] / outer["cpu"]
        print(f"| {label} | {u['shape'][0]} x {u['shape'][1]} | {nu:,} | {u['wall']:.2f} | {nu / u['wall']:,.0f} | "
              f"{u['cpu']:.1f} | **{rw:.2f}x** | {rc:.2f}x | <= {target}x {'(met)' if rw <= target else '(MISSED)'} | "
              f"{100 * u['feasible']:.2f} % |")
    print("\nCPU = user + system time of the whole map process (imports and numba cache loading "
          "included), less sensitive than the wall time to other jobs on a shared machine.\n")
    print(samples)
    print(f"## Per pose, {ns} sampled (configuration, point) poses\n")
    print("| method | time per pose [µs] | map speed-up | agreement with the map |")
    print("| --- | ---: | ---: | --- |")
    print(f"| map engine, all four constraints (fastest mode, cold, incl. prepare) | {t_map * 1e6:.3g} | 1 | — |")
    print(f"| per-pose reference: LP per vertex (scipy HiGHS) + OSQP tensions + numpy stiffness + "
          f"Python-loop distances | {t_ref * 1e6:,.0f} | {t_ref / t_map:,.0f}x | F equal on {agree}/{ns} |")
    print(f"| pycapacity hyper_plane_shift_method + margin (capacity margin only) | {t_pyc * 1e6:,.0f} | "
          f"{t_pyc / t_map:,.0f}x | sign equal on {pyc_agree}/{ns} |")
    print()


if __name__ == "__main__":
    main()
