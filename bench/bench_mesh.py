"""Benchmark: the outer map with the structure as a CAD-like mesh vs as primitives.

The bundled structure (20 capsules of ``tubular-outer``) is triangulated as one mesh
(:func:`rcdpr.constraints.mesh.capsules_mesh`, 32 x 32 sections per capsule: 40,960 triangles),
written as STL to a temporary directory and loaded as a ``type: mesh`` object in place of the
capsules. Each map is computed in a fresh subprocess, without a store (cold):

* ``primitive``: the bundled case (capsules, numba segment-capsule kernel);
* ``mesh``: the mesh, decided against the collision threshold (tree, fans, exact kernel, fcl
  only in the band: :mod:`rcdpr.constraints.mesh`);
* ``mesh, exact per segment``: the mesh with the exact python-fcl distance of every segment
  (the earlier implementation; ``segment_mesh_decided`` replaced by ``segment_mesh_distance``).

``primitive`` and ``mesh`` run :data:`ROUNDS` times, interleaved, to see the drift of the shared
machine; the ratio (wall and CPU time of the map process) is taken per round, and its median.
F of the decided mesh map must equal F of the exact one bit for bit. Then ``engine.prepare`` with
finer triangulations (:data:`FINER`, up to ~10^6 triangles, the size of a plant's CAD model).

Last, **large meshes** (:data:`LARGE`): ``rcdpr map`` of the outer case with a closed UV sphere
of 1 M and 5 M triangles (binary STL, written with numpy to the temporary directory) as its
environment, each in a fresh process under a 6 GB address-space limit (``ulimit -v 6000000``):
wall time, CPU time and peak RSS of the whole command (target: 5 M triangles within 3 GB).

Prints markdown. ``PYTHONPATH=src python bench/bench_mesh.py [--quick] [--large-only]``
(``--quick``: path subsampled 10x, one round, no exact run, no large meshes; ``--large-only``:
only the large-mesh table).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
SRC = os.path.join(os.path.dirname(HERE), "src")
SECTIONS = 32
ROUNDS = 3
#: Finer triangulations for the scaling table (prepare only): ~400,000 and ~1,000,000 triangles.
FINER = (100, 160)
#: Triangles of the closed spheres of the large-mesh table (``rcdpr map``, fresh process each).
LARGE = (1_000_000, 5_000_000)
#: Address-space limit of those processes [bytes] (``ulimit -v 6000000``).
LARGE_AS_LIMIT = 6_000_000 * 1024


def write_sphere_stl(path, n_triangles, center=(0.0, 0.0, 0.75), radius=0.5):
    """A closed UV sphere of at most ``n_triangles`` triangles as binary STL (numpy only: trimesh
    takes minutes and GBs at 5 M). ``2 c (r - 1)`` triangles for ``r`` bands of ``c`` columns.

    Returns the number of triangles written.
    """
    r = int(np.sqrt(n_triangles / 5.0))
    c = int(n_triangles / (2 * (r - 1)))
    th = np.linspace(0.0, np.pi, r + 1)[1:-1]
    ph = np.arange(c) * 2.0 * np.pi / c
    ring = np.stack([np.outer(np.sin(th), np.cos(ph)), np.outer(np.sin(th), np.sin(ph)),
                     np.outer(np.cos(th), np.ones(c))], -1).reshape(-1, 3)
    v = np.vstack([[0.0, 0.0, 1.0], ring, [0.0, 0.0, -1.0]]) * radius + np.asarray(center)
    south = len(v) - 1
    j = np.arange(c)

    def idx(i, jj):
        return 1 + i * c + (jj % c)

    faces = [np.stack([np.zeros(c, dtype=int), idx(0, j), idx(0, j + 1)], 1)]
    for i in range(r - 2):
        a, b, cc, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
        faces += [np.stack([a, b, cc], 1), np.stack([a, cc, d], 1)]
    faces.append(np.stack([idx(r - 2, j), np.full(c, south), idx(r - 2, j + 1)], 1))
    f = np.vstack(faces)
    rec = np.zeros(len(f), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = v[f]
    with open(path, "wb") as fh:
        fh.write(b"rcdpr bench closed sphere".ljust(80, b" "))
        fh.write(np.uint32(len(f)).tobytes())
        fh.write(rec.tobytes())
    return len(f)


def _problem(kind, tmp, name="structure.stl"):
    import yaml

    from rcdpr.model import bundled_case_path, load_problem, parse_problem

    if kind == "primitive":
        return load_problem("tubular-outer")
    src = bundled_case_path("tubular-outer")
    data = yaml.safe_load(src.read_text())
    data["environment"] = {"objects": [{"type": "mesh", "name": "structure",
                                        "file": os.path.join(tmp, name)}]}
    return parse_problem(data, source=src)


def _child(kind, tmp, step, out):
    """Runs in a subprocess: one cold map, F saved to ``out``, one JSON line on stdout."""
    t_start = time.perf_counter()
    from rcdpr.constraints import mesh as M
    from rcdpr.mapping import engine

    p = _problem(kind, tmp)
    path = p.discretized_path()
    if step > 1:
        import types

        path = types.SimpleNamespace(positions=path.positions[::step], rotations=path.rotations[::step])
    counts = {}
    decided = M.segment_mesh_decided

    def counting(p0, p1, meshes, threshold, **kw):
        counts["calls"] = counts.get("calls", 0) + 1
        if kind == "exact":
            return M.segment_mesh_distance(p0, p1, meshes)
        st = {}
        res = decided(p0, p1, meshes, threshold, stats=st, **kw)
        for k, v in st.items():
            counts[k] = counts.get(k, 0) + v
        return res

    if kind != "primitive":
        M.segment_mesh_decided = counting
    import resource

    r0 = resource.getrusage(resource.RUSAGE_SELF)
    t0 = time.perf_counter()
    fm = engine.compute_map(p, path)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_SELF)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    np.save(out, fm.feasible)
    if kind != "primitive" and not counts.get("calls"):
        raise RuntimeError("the mesh decision was not called: the measurement would be of another path")
    print(json.dumps({"wall": wall, "cpu": cpu, "prepare": fm.meta["prepare_seconds"],
                      "feasible": float(fm.feasible.mean()),
                      "shape": list(fm.feasible.shape), "load_problem": t0 - t_start, "counts": counts,
                      "workers": fm.meta["workers"]}))


def _prepare_child(tmp, sections):
    """Runs in a subprocess: mesh index + ``engine.prepare`` with a finer triangulation."""
    from rcdpr.constraints import mesh as M
    from rcdpr.mapping import engine
    from rcdpr.model import load_problem

    mesh = M.capsules_mesh(*load_problem("tubular-outer").environment.capsules(), sections=sections)
    name = f"structure-{sections}.stl"
    mesh.export(os.path.join(tmp, name))
    p = _problem("mesh", tmp, name)
    path = p.discretized_path()
    t0 = time.perf_counter()
    M.mesh_index(p.environment.meshes()[0])
    t_index = time.perf_counter() - t0
    t0 = time.perf_counter()
    engine.prepare(p, path)
    print(json.dumps({"triangles": len(mesh.faces), "index": t_index, "prepare": time.perf_counter() - t0}))


def _large_child(tmp, n):
    """Runs in a subprocess (address space limited): ``rcdpr map`` of the outer case with a
    closed n-triangle sphere as the environment; one JSON line with wall, CPU and peak RSS."""
    import contextlib
    import io
    import resource

    import yaml

    from rcdpr.cli import main as cli
    from rcdpr.model import bundled_case_path

    src = bundled_case_path("tubular-outer")
    data = yaml.safe_load(src.read_text())
    data["name"] = f"sphere-{n}"
    data["environment"] = {"objects": [{"type": "mesh", "name": "ball", "file": f"sphere-{n}.stl"}]}
    data["path"] = str(src.parent / data["path"])
    case = os.path.join(tmp, f"sphere-{n}.yaml")
    with open(case, "w") as fh:
        yaml.safe_dump(data, fh)
    os.environ["RCDPR_CACHE"] = os.path.join(tmp, f"store-{n}")
    t0 = time.perf_counter()
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        # no time admission: on a shared machine its measured sample is what varies most,
        # and this table measures memory
        rc = cli(["--time-limit", "0", "map", case, "--out", tmp])
    wall = time.perf_counter() - t0
    ru = resource.getrusage(resource.RUSAGE_SELF)
    feasible = [x for x in out.getvalue().splitlines() if x.startswith("feasible poses")]
    if rc:
        feasible = [x for x in err.getvalue().splitlines() if "error" in x][-1:]
    print(json.dumps({"rc": rc, "wall": wall, "cpu": ru.ru_utime + ru.ru_stime,
                      "peak_rss": ru.ru_maxrss * 1024, "feasible": feasible[0] if feasible else ""}))


def run_large(tmp, n):
    import resource

    tri = write_sphere_stl(os.path.join(tmp, f"sphere-{n}.stl"), n)
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    res = subprocess.run([sys.executable, __file__, "--child", "large", "--tmp", tmp, "--step", str(n)],
                         env=env, capture_output=True, text=True, check=True,
                         preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_AS,
                                                               (LARGE_AS_LIMIT, LARGE_AS_LIMIT)))
    r = json.loads(res.stdout.strip().splitlines()[-1])
    r["triangles"] = tri
    r["bytes"] = os.path.getsize(os.path.join(tmp, f"sphere-{n}.stl"))
    r["load"] = os.getloadavg()[0]
    return r


def print_large(rows):
    print("## Large meshes: `rcdpr map` of the outer case with a closed sphere of 1 M / 5 M triangles\n")
    print("Outer case (14,400 configurations x 450 path points), the environment one closed UV sphere "
          "(centre (0, 0, 0.75) m, radius 0.5 m) as binary STL; the whole command in a fresh process "
          f"under `ulimit -v {LARGE_AS_LIMIT // 1024}`, `--time-limit 0`, no store (cold). Peak RSS = `ru_maxrss` of "
          "that process (as `/usr/bin/time -v` reports it).\n")
    print("| triangles | STL [MB] | exit | wall [s] | CPU [s] | peak RSS [GB] | load at end | result |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
    for r in rows:
        print(f"| {r['triangles']:,} | {r['bytes'] / 1e6:.0f} | {r['rc']} | {r['wall']:.1f} | "
              f"{r['cpu']:.1f} | **{r['peak_rss'] / 1e9:.2f}** | {r['load']:.1f} | {r['feasible']} |")
    print()


def run_child(kind, tmp, step, tag):
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    out = os.path.join(tmp, f"F-{tag}.npy")
    res = subprocess.run([sys.executable, __file__, "--child", kind, "--tmp", tmp, "--step", str(step),
                          "--out", out], env=env, capture_output=True, text=True, check=True)
    r = json.loads(res.stdout.strip().splitlines()[-1])
    r["F"] = np.load(out)
    r["load"] = os.getloadavg()[0]
    return r


def run_prepare(tmp, sections):
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    res = subprocess.run([sys.executable, __file__, "--child", "prepare", "--tmp", tmp, "--step", str(sections)],
                         env=env, capture_output=True, text=True, check=True)
    r = json.loads(res.stdout.strip().splitlines()[-1])
    r["sections"] = sections
    r["load"] = os.getloadavg()[0]
    return r


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--child", default=None)
    ap.add_argument("--tmp", default=None)
    ap.add_argument("--out", default=None)
    ap.add_argument("--step", type=int, default=1)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--large-only", action="store_true")
    a = ap.parse_args()
    if a.child == "prepare":
        return _prepare_child(a.tmp, a.step)
    if a.child == "large":
        return _large_child(a.tmp, a.step)
    if a.child:
        return _child(a.child, a.tmp, a.step, a.out)

    sys.path.insert(0, SRC)
    from rcdpr.constraints import mesh as M
    from rcdpr.model import load_problem

    if a.large_only:
        with tempfile.TemporaryDirectory(prefix="rcdpr-bench-mesh-") as tmp:
            print_large([run_large(tmp, n) for n in LARGE])
        return
    step = 10 if a.quick else 1
    with tempfile.TemporaryDirectory(prefix="rcdpr-bench-mesh-") as tmp:
        mesh = M.capsules_mesh(*load_problem("tubular-outer").environment.capsules(), sections=SECTIONS)
        mesh.export(os.path.join(tmp, "structure.stl"))
        n_tri = len(mesh.faces)
        world = _problem("mesh", tmp).environment.meshes()[0]
        t0 = time.perf_counter()
        M.mesh_index(world)
        t_index = time.perf_counter() - t0
        run_child("mesh", tmp, 50, "warmup")  # numba caches of the mesh kernels on disk
        load0 = os.getloadavg()
        rounds = []
        for k in range(1 if a.quick else ROUNDS):
            rounds.append((run_child("primitive", tmp, step, f"p{k}"), run_child("mesh", tmp, step, f"m{k}")))
        exact = None if a.quick else run_child("exact", tmp, step, "exact")
        finer = [] if a.quick else [run_prepare(tmp, sec) for sec in (SECTIONS,) + FINER]
        large = [] if a.quick else [run_large(tmp, n) for n in LARGE]
    load1 = os.getloadavg()
    prim0, mesh0 = rounds[0]
    n_c, n_p = prim0["F"].shape
    print(f"## Outer map with the structure as a {n_tri:,}-triangle mesh vs as 20 capsules\n")
    print(f"Map {n_c:,} x {n_p} poses, {prim0['workers']} workers, no store (cold, fresh process each); "
          f"load average {load0[0]:.2f} before, {load1[0]:.2f} after (shared machine). Mesh index "
          f"(tree + hashing, this process): {t_index:.2f} s.\n")
    print("| round | environment | map wall [s] | CPU [s] | of which prepare (wall) [s] | load at end | "
          "feasible | mesh / primitive, wall | CPU |")
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    ratios, cpu_ratios = [], []
    for k, (pr, me) in enumerate(rounds, 1):
        ratios.append(me["wall"] / pr["wall"])
        cpu_ratios.append(me["cpu"] / pr["cpu"])
        print(f"| {k} | primitives (20 capsules) | {pr['wall']:.1f} | {pr['cpu']:.1f} | {pr['prepare']:.2f} | "
              f"{pr['load']:.1f} | {100 * pr['feasible']:.2f} % | | |")
        print(f"| {k} | mesh, decided (tree + fans + fcl in the band) | {me['wall']:.1f} | {me['cpu']:.1f} | "
              f"{me['prepare']:.2f} | {me['load']:.1f} | {100 * me['feasible']:.2f} % | **{ratios[-1]:.2f}x** | "
              f"**{cpu_ratios[-1]:.2f}x** |")
    if exact is not None:
        print(f"| — | mesh, exact fcl distance per segment (earlier implementation) | {exact['wall']:.1f} | "
              f"{exact['cpu']:.1f} | {exact['prepare']:.2f} | {exact['load']:.1f} | "
              f"{100 * exact['feasible']:.2f} % | {exact['wall'] / rounds[-1][0]['wall']:.2f}x | "
              f"{exact['cpu'] / rounds[-1][0]['cpu']:.2f}x |")
    print()
    c = mesh0["counts"]
    print(f"Segments (cable, distinct exit point, path point): {c.get('segments', 0):,}; decided "
          f"hit {c.get('hit', 0):,}, free {c.get('free', 0):,}, fcl in the band {c.get('band', 0):,} "
          f"(band ±{M.BAND_TOL:g} m around the cable radius).\n")
    same = [np.array_equal(me["F"], mesh0["F"]) for _, me in rounds]
    differ = int(np.sum(mesh0["F"] != prim0["F"]))
    if exact is not None:
        ident = np.array_equal(mesh0["F"], exact["F"])
        print(f"- F of the decided mesh map **{'equals' if ident else 'DIFFERS FROM'}** F of the exact "
              f"per-segment mesh map bit for bit ({int(np.sum(mesh0['F'] != exact['F']))} poses differ).")
    print(f"- mesh vs capsule map: {differ:,} of {n_c * n_p:,} poses differ (the inscribed "
          f"triangulation is up to r (1 - cos(pi/{SECTIONS})) = {0.05 * (1 - np.cos(np.pi / SECTIONS)) * 1e3:.2f} mm "
          f"inside the tubes); the rounds agree: {all(same)}.")
    print(f"- ratio mesh / primitive per round, wall: {', '.join(f'{r:.2f}' for r in ratios)} (median "
          f"**{np.median(ratios):.2f}**), CPU: {', '.join(f'{r:.2f}' for r in cpu_ratios)} (median "
          f"**{np.median(cpu_ratios):.2f}**); target <= 2. CPU time (user + system of the map process) "
          "is less sensitive than wall time to the other jobs on the machine.")
    if finer:
        print("\nScaling with the mesh size: the same structure triangulated finer, mesh index and "
              "`engine.prepare` after it (the chunks do not depend on the environment), fresh process each. "
              "These triangulations are a worst case for an AABB tree: the cylinder of every capsule is "
              "`sections` slivers 2 m long, so all leaves of a tube's cylinder span its length and overlap.\n")
        print("| sections | triangles | mesh index [s] | prepare [s] | load at end |")
        print("| ---: | ---: | ---: | ---: | ---: |")
        for r in finer:
            print(f"| {r['sections']} | {r['triangles']:,} | {r['index']:.2f} | {r['prepare']:.2f} | "
                  f"{r['load']:.1f} |")
    if a.quick:
        print(f"\n(--quick: path subsampled {step}x, no exact run)")
    print()
    if large:
        print_large(large)


if __name__ == "__main__":
    main()
