#!/usr/bin/env python3
"""Rerun the CLI probes of issue 14 (D1, D5-D8) and print a markdown table of the outcomes.

Each probe builds a hostile input in a temporary directory and runs the ``rcdpr`` command in a
child process under a 6 GB address-space limit and a 120 s timeout, recording the exit
status, the wall time, the peak RSS of the child (``/usr/bin/time``) and whether it printed a traceback. A probe
passes when it exits 0 (a clamped answer) or 2 with exactly one ``rcdpr ...: error:`` line.

    scripts/rcdpr-env python scripts/reliability_probe.py [--only NAME ...]

The ROS side (D2 over ROS, D3 liveness, D4 confinement and link races, D10, the memory
budget and deadline parameters, the soak and the kill tests) is covered by ``tests/ros``
(``test_soak.py``, ``test_planner_liveness.py``, ``test_node_limits.py``); the ``rcdpr
bringup`` probes below need ``rcdpr_planner`` (the ROS environment).
"""

from __future__ import annotations

import argparse
import pathlib
import re
import resource
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
CASES = ROOT / "src" / "rcdpr" / "cases"
LIMIT_BYTES = 6_000_000 * 1024


def _inputs(d: pathlib.Path) -> None:
    base = (CASES / "tubular-inner.yaml").read_text()
    path = (CASES / "tubular-inner.path.yaml").read_text()

    def case(name, text=base, path_text=path.replace("n_points: 500", "n_points: 40")):
        (d / f"{name}.path.yaml").write_text(path_text)
        (d / f"{name}.yaml").write_text(text.replace("path: tubular-inner.path.yaml",
                                                     f"path: {name}.path.yaml"))

    case("ok")
    case("mass_true", base.replace("mass: 31.0 ", "mass: true "))
    case("dup_key", base.replace("  mass: 31.0 ", "  mass: 31.0\n  mass: 1.0 ", 1))
    case("n_points_1e12", path_text=path.replace("n_points: 500", "n_points: 1000000000000"))
    case("spacing_1e-9", path_text=path.replace("n_points: 500", "spacing: 1.0e-9"))
    vals = ", ".join(f"{0.3 + 0.03 * k:.2f}" for k in range(60))
    four = re.sub(r"  parameters:.*?(?=\n  # Exit points)",
                  "  parameters:\n" + "".join(f"    w{k}: {{values: [{vals}]}}\n"
                                              for k in range(1, 5)), base, flags=re.S)
    case("params_4x60", four.replace("    - [-w1,  ls/2, w2]   # a3", "    - [-w4,  ls/2, w2]"))
    bomb = ["l0: &l0 [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]"] + [
        f"l{k}: &l{k} [" + ", ".join([f"*l{k - 1}"] * 9) + "]" for k in range(1, 9)]
    case("alias_bomb_9", "\n".join(bomb) + "\n" + base.replace(
        "      values: [0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25]",
        "      values: *l8", 1))
    case("deep_yaml", base + "\nextra: " + "[" * 5000 + "]" * 5000 + "\n")
    case("deep_expression", base.replace("    - [-w1, -ls/2, w2]   # a1",
                                         "    - [-w1, -ls/2, '" + "+".join(["w2"] * 5000) + "']"))
    case("dup_value_np_repr", base.replace("values: [0.0, 0.25, 0.5,", "values: [0.0, 0.25, 0.25,"))
    (d / "rnd.stl").write_bytes(bytes(range(256)) * 8)
    env = re.sub(r"\nenvironment:.*?(?=\n\w)",
                 "\nenvironment:\n  objects:\n    - {type: mesh, file: rnd.stl}\n", base, flags=re.S)
    case("random_stl", env)
    params = "planner_node:\n  ros__parameters:\n    num_threads: 8\n"
    (d / "params_dup_key.yaml").write_text(params + "    num_threads: 2\n")
    (d / "params_alias_bomb.yaml").write_text("\n".join(bomb) + "\n" + params)


PROBES = {   # name: (defect, argv after "rcdpr")
    "mass_true": ("D6", ["path", "{d}/mass_true.yaml", "--out", "{d}/o", "--no-plot"]),
    "dup_key": ("D6", ["path", "{d}/dup_key.yaml", "--out", "{d}/o", "--no-plot"]),
    "n_points_1e12": ("D7", ["map", "{d}/n_points_1e12.yaml", "--no-cache", "--quiet",
                             "--out", "{d}/o"]),
    "spacing_1e-9": ("D7", ["map", "{d}/spacing_1e-9.yaml", "--no-cache", "--quiet",
                            "--out", "{d}/o"]),
    "params_4x60": ("D7", ["map", "{d}/params_4x60.yaml", "--no-cache", "--quiet",
                           "--out", "{d}/o"]),
    "alias_bomb_9": ("D7", ["path", "{d}/alias_bomb_9.yaml", "--out", "{d}/o", "--no-plot"]),
    "deep_yaml": ("D8", ["path", "{d}/deep_yaml.yaml", "--out", "{d}/o", "--no-plot"]),
    "deep_expression": ("D8", ["path", "{d}/deep_expression.yaml", "--out", "{d}/o",
                               "--no-plot"]),
    "exact_budget_1e6": ("D1", ["plan", "tubular-inner", "--planner", "exact", "--h1", "5",
                                "--h2", "0.05", "--budget", "1000000", "--out", "{d}/o"]),
    "exact_budget_1e20": ("D1", ["plan", "tubular-inner", "--planner", "exact", "--h1", "5",
                                 "--h2", "0.05", "--budget", "99999999999999999999",
                                 "--out", "{d}/o"]),
    "paper_budget_1e20": ("D1", ["plan", "tubular-inner", "--h1", "5", "--h2", "0.05",
                                 "--budget", "99999999999999999999", "--out", "{d}/o"]),
    "out_proc_forbidden": ("D8", ["map", "{d}/ok.yaml", "--no-cache", "--quiet", "--out",
                                  "/proc/forbidden"]),
    "plan_out_proc_forbidden": ("D8", ["plan", "tubular-inner", "--h1", "5", "--h2", "0.05",
                                       "--out", "/proc/forbidden"]),
    "random_stl": ("D8", ["path", "{d}/random_stl.yaml", "--out", "{d}/o", "--no-plot"]),
    "params_dup_key": ("D6", ["bringup", "--params", "{d}/params_dup_key.yaml"]),
    "params_alias_bomb": ("D7", ["bringup", "--params", "{d}/params_alias_bomb.yaml"]),
    "dup_value_np_repr": ("minor", ["path", "{d}/dup_value_np_repr.yaml", "--out", "{d}/o",
                                    "--no-plot"]),
}


def _limit():
    resource.setrlimit(resource.RLIMIT_AS, (LIMIT_BYTES, LIMIT_BYTES))


def run(name: str, d: pathlib.Path) -> dict:
    defect, argv = PROBES[name]
    cmd = ["/usr/bin/time", "-f", "RSS_KB %M", sys.executable, "-m", "rcdpr"] + \
        [a.format(d=d) for a in argv]
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=120, preexec_fn=_limit)
        rc, err = p.returncode, p.stderr.replace("Command exited with non-zero status", "")
    except subprocess.TimeoutExpired as exc:
        rc, err = "timeout", (exc.stderr or b"").decode() if isinstance(exc.stderr, bytes) \
            else (exc.stderr or "")
    dt = time.perf_counter() - t0
    m = re.search(r"RSS_KB (\d+)", err)
    rss = int(m.group(1)) / 1024 if m else float("nan")        # peak RSS of the child [MB]
    lines = [x for x in err.splitlines() if x.startswith("rcdpr ") and ": error: " in x]
    ok = rc == 0 or (rc == 2 and len(lines) == 1 and "Traceback" not in err)
    msg = lines[0].split(": error: ", 1)[1] if lines else ("(answered)" if rc == 0 else
                                                            err.strip().splitlines()[-1:])
    return {"name": name, "defect": defect, "rc": rc, "s": dt, "rss": rss, "ok": ok,
            "traceback": "Traceback" in err, "msg": str(msg)[:150]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", default=None)
    names = ap.parse_args().only or list(PROBES)
    with tempfile.TemporaryDirectory() as tmp:
        d = pathlib.Path(tmp)
        _inputs(d)
        rows = [run(n, d) for n in names]
    print("| probe | defect | exit | time [s] | peak RSS [MB] | ok | message |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['name']} | {r['defect']} | {r['rc']} | {r['s']:.1f} | {r['rss']:.0f} | "
              f"{'yes' if r['ok'] else 'NO'} | {r['msg'].replace('|', '/')} |")
    bad = [r for r in rows if not r["ok"]]
    print(f"\n{len(rows)} probes, {len(rows) - len(bad)} ok, "
          f"{sum(r['traceback'] for r in rows)} tracebacks")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
