"""Process wall time of ``rcdpr plan`` / ``rcdpr map`` on a map-store cache hit.

Runs the commands as a user does (``python -m rcdpr ...``, a fresh process each, so imports
count) against one map store, by default a temporary one that the first run fills (a cold map
computation of the outer case, ~10 s, not timed):

* ``rcdpr plan tubular-outer --planner paper --h1 20 --h2 0.25`` (the paper's thresholds): the
  second and later runs are answered from the stored plan (:mod:`rcdpr.app.plan_cache`: no
  map load, no Step VII, no kernels);
* the same with ``--out`` into a directory that holds that plan's files (not rewritten);
* the same with another ``--h1`` each run (21, 22, ...): the map is a cache hit, the plan is
  new (Step VII, the graph, the planner and the 10x verification with the compiled kernels);
* ``rcdpr map tubular-outer --quiet``: into an ``--out`` whose ``.npz`` / PNG are up to date
  (not rewritten), and into a new ``--out`` each run (writes the 170 MB ``.npz`` and the PNG).
* ``rcdpr --help``: the floor (interpreter + the command line's own imports).

Prints markdown: best and median wall time of ``--repeat`` runs [s].

    python bench/bench_cli.py [--repeat 5] [--cache-dir DIR]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
SRC = os.path.join(os.path.dirname(HERE), "src")
PLAN = ["plan", "tubular-outer", "--planner", "paper", "--h1", "20", "--h2", "0.25"]


def run(args: list[str], env: dict) -> tuple[float, str]:
    """Wall time [s] and stdout of one ``python -m rcdpr ARGS`` process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "rcdpr", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = proc.communicate()
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"rcdpr {' '.join(args)} failed (exit {proc.returncode}):\n{err}")
    return wall, out


def map_line(out: str) -> str:
    """The line that says where the map came from (a map or a plan cache hit, or computed)."""
    return next((ln for ln in out.splitlines() if ln.startswith("map: ")
                 and ("cache" in ln or "not loaded" in ln or "computed" in ln)), "?")


def hit_of(line: str) -> str:
    if line == "-":
        return "-"
    if line.startswith("map: not loaded, the plan of map"):
        return "plan"
    return "map" if "cache hit" in line else "**no**"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cache-dir", default=None, help="map store (default: a temporary one)")
    a = ap.parse_args(argv)
    env = dict(os.environ)
    # as a user runs it: the first run writes the byte code that the later runs read (an
    # inherited PYTHONDONTWRITEBYTECODE=1 would recompile ~50 modules of rcdpr every run)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    env["PYTHONPATH"] = SRC + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    with tempfile.TemporaryDirectory(prefix="bench-cli-") as tmp:
        env["RCDPR_CACHE"] = a.cache_dir or os.path.join(tmp, "cache")
        out_dir = os.path.join(tmp, "out")
        fill, out = run(PLAN, env)                       # fills the store if it is empty
        first = map_line(out).split(" (")[0]
        run(["map", "tubular-outer", "--quiet", "--out", out_dir], env)   # writes npz + PNG
        plan_dir = os.path.join(tmp, "plan")
        run([*PLAN, "--out", plan_dir], env)             # writes plan.json / .yaml / .png
        cases = [("`rcdpr plan tubular-outer --planner paper --h1 20 --h2 0.25`", PLAN),
                 ("the same with `--out`, plan JSON / YAML / PNG up to date",
                  [*PLAN, "--out", plan_dir]),
                 ("the same with `--h1 21`, `22`, ... (a new plan each run)",
                  [x if x != "20" else "{h1}" for x in PLAN]),
                 ("`rcdpr map tubular-outer --quiet`, npz + PNG up to date",
                  ["map", "tubular-outer", "--quiet", "--out", out_dir]),
                 ("`rcdpr map tubular-outer --quiet`, new `--out` (writes npz + PNG)",
                  ["map", "tubular-outer", "--quiet", "--out", "{new}"]),
                 ("`rcdpr --help` (floor: interpreter + CLI imports)", ["--help"])]
        walls = {label: [] for label, _ in cases}
        lines = {}
        for k in range(a.repeat):       # round robin: a change of the load hits every row alike
            for label, args in cases:
                argv = [x.replace("{new}", os.path.join(tmp, f"new{k}"))
                        .replace("{h1}", str(21 + k)) for x in args]
                w, out = run(argv, env)
                walls[label].append(w)
                lines[label] = map_line(out) if args != ["--help"] else "-"
        rows = [f"| {label} | {hit_of(lines[label])} | {min(walls[label]):.2f} | "
                f"{statistics.median(walls[label]):.2f} |" for label, _ in cases]
    load = os.getloadavg()
    print("## Cache-hit wall time of the command line (tubular-outer, 14,400 x 450 map)\n")
    print(f"Fresh `python -m rcdpr` process per run, best / median of {a.repeat} (the rows in "
          f"turn); the store was "
          f"filled by a first `rcdpr plan` ({fill:.1f} s; {first}). "
          f"Load average at the end {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f} (shared "
          f"machine). Target: a cache hit <= 1.5 s, the second `rcdpr plan` <= 2 s.\n")
    print("| command | cache hit (plan / map) | best wall [s] | median wall [s] |")
    print("| --- | --- | ---: | ---: |")
    print("\n".join(rows))
    print("\nA plan cache hit loads the problem and one stored plan (keyed by the problem, the "
          "settings and the package source); a map cache hit with a new plan selects the "
          "configurations, builds the graph, plans and verifies the plan between the points "
          "with the compiled kernels (numba cache load); `rcdpr map` leaves an `.npz` of the "
          "same map key and a newer PNG alone.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
