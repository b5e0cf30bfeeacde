#!/usr/bin/env python3
"""Rerun the CLI probes of issues 14 (D1, D5-D8) and 24 (H4, H6-H9, H11, H13) and print a
markdown table of the outcomes.

Each probe builds a hostile input in a temporary directory and runs the ``rcdpr`` command in a
child process under a 6 GB address-space limit and a 120 s timeout, recording the exit
status, the wall time, the peak RSS of the child (``/usr/bin/time``) and whether it printed a
traceback. A probe passes when it exits 0 (a clamped answer) or 2 with exactly one ``rcdpr
...: error:`` line, and -- for the probes with an expectation -- when it refuses (exit 2) or
answers (exit 0) as expected and writes nothing outside ``--out``.

    scripts/rcdpr-env python scripts/reliability_probe.py [--only NAME ...]

The ROS side (D2 over ROS, D3 liveness, D4 confinement and link races, D10, the memory
budget and deadline parameters, the soak and the kill tests) is covered by ``tests/ros``
(``test_soak.py``, ``test_planner_liveness.py``, ``test_node_limits.py``); the ``rcdpr
bringup`` probes below need ``rcdpr_planner`` (the ROS environment).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import re
import resource
import signal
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
    _hostile_inputs(d, base, path, case)
    params = "planner_node:\n  ros__parameters:\n    num_threads: 8\n"
    (d / "params_dup_key.yaml").write_text(params + "    num_threads: 2\n")
    (d / "params_alias_bomb.yaml").write_text("\n".join(bomb) + "\n" + params)


def _chain_path(n: int) -> str:
    via = "".join(f"  p{k}: [{k * 0.001:.4f}, {(k % 7) * 0.01:.2f}, 1.0]\n" for k in range(n))
    segs = "".join(f"  - [p{k}, p{k + 1}]\n" for k in range(n - 1))
    return f"n_points: {2 * n}\nvia_points:\n{via}segments:\n{segs}"


def _hostile_inputs(d: pathlib.Path, base: str, path: str, case) -> None:
    """The inputs of the issue-24 probes (paths, names, plausibility, YAML, store, bags)."""
    import numpy as np

    (d / "chain3000.path.yaml").write_text(_chain_path(3000))
    (d / "chain10000.path.yaml").write_text(_chain_path(10000))
    pieces = "".join(f"  a{i}: [{i}.0, 0.0, 1.0]\n  b{i}: [{i}.0, 1.0, 1.0]\n" for i in range(5000))
    (d / "pieces5000.path.yaml").write_text(
        f"n_points: 20000\nvia_points:\n{pieces}segments:\n"
        + "".join(f"  - [a{i}, b{i}]\n" for i in range(5000)))
    rng = np.random.default_rng(0)
    segs = {(k, k + 1) for k in range(2999)}
    while len(segs) < 100_000:
        a, b = sorted(rng.choice(3000, 2, replace=False).tolist())
        segs.add((a, b))
    via = "".join(f"  p{k}: [{x:.4f}, {y:.4f}, {z:.4f}]\n"
                  for k, (x, y, z) in enumerate(rng.uniform(0.5, 1.5, (3000, 3))))
    (d / "dense3000x100k.path.yaml").write_text(
        f"spacing: 0.5\nvia_points:\n{via}segments:\n"
        + "".join(f"  - [p{a}, p{b}]\n" for a, b in sorted(segs)))
    small = re.sub(r"values: \[0\.0, 0\.25, 0\.5, [^\]]*\]", "values: [1.5, 2.25]", base)
    small = re.sub(r"values: \[0\.25, 0\.5, [^\]]*\]", "values: [0.5, 1.5]", small)
    case("small", small)                     # 2 x 2 x 2 configurations: a map in seconds
    name = "name: tubular-inner"
    case("name_dotdot", base.replace(name, "name: ../../escaped"))
    case("name_abs", base.replace(name, f"name: {d}/abs/escaped"))
    case("name_nul", base.replace(name, 'name: "x\\0y"'))
    case("name_binary", base.replace(name, "name: !!binary aGVsbG8="))
    case("mass_string", base.replace("mass: 31.0 ", "mass: '31' "))
    case("stiffness_1e308", base.replace("stiffness: 252.0e+3", "stiffness: 1.0e+308"))
    case("mass_1e308", base.replace("mass: 31.0 ", "mass: 1.0e+308 "))
    case("expr_999_digits", base.replace("    - [-w1, -ls/2, w2]   # a1",
                                         "    - [-w1, -ls/2, 'w2+" + "9" * 996 + "']"))
    (d / "yaml_nul.yaml").write_bytes(base.replace(name, "name: a\0b").encode())
    (d / "yaml_bel.yaml").write_bytes(base.replace(name, "name: a\ab").encode())
    (d / "yaml_20mb.yaml").write_text(base + "\n# " + "x" * 20_000_000 + "\n")
    (d / "yaml_list_2m.yaml").write_text(base + "\nextra: [" + "1," * 2_000_000 + "1]\n")
    os.mkfifo(d / "fifo.yaml")
    _store_inputs(d)
    _bag_inputs(d)


def _store_inputs(d: pathlib.Path) -> None:
    """Map stores with a FIFO, a directory and a 'huge' HDF5 file at the key path of small.yaml,
    and a map file of the wrong shape.
    """
    import h5py
    import numpy as np

    from rcdpr.io.plan_io import save_map
    from rcdpr.mapping.fmap import FeasibilityMap
    from rcdpr.mapping.key import MapSettings, map_key
    from rcdpr.mapping.store import FORMAT
    from rcdpr.model import load_problem

    pr = load_problem(d / "small.yaml")
    key = map_key(pr, pr.discretized_path(), MapSettings())
    for kind in ("fifo", "dir", "huge"):
        (d / f"store_{kind}").mkdir()
    os.mkfifo(d / "store_fifo" / f"{key}.h5")
    (d / "store_dir" / f"{key}.h5").mkdir()
    with h5py.File(d / "store_huge" / f"{key}.h5", "w") as h:
        h.attrs.update(format=FORMAT, key=key, complete=True, meta="{}", crc32_meta=0)
        for n, t in FeasibilityMap.FIELDS.items():
            h.create_dataset(n, shape=(100_000, 5_000), dtype=t)   # declared, never written
            h.attrs[f"crc32_{n}"] = 0
    shape = (7, 3)
    save_map(d / "wrong_shape.npz", FeasibilityMap(**{
        n: np.zeros(shape, dtype=t) for n, t in FeasibilityMap.FIELDS.items()}))


def _bag_inputs(d: pathlib.Path) -> None:
    """A valid executor bag and seven broken ones (plus a FIFO as the .mcap)."""
    import shutil

    sys.path.insert(0, str(ROOT / "tests"))
    from test_bag import _write_task

    good = d / "bag_ok"
    _write_task(good)
    mcap = next(good.glob("*.mcap"))
    raw = mcap.read_bytes()

    def broken(name, mcap_bytes=None, meta=None, drop_mcap=False, drop_meta=False):
        b = d / name
        shutil.copytree(good, b)
        m = next(b.glob("*.mcap"))
        if drop_mcap:
            m.unlink()
        elif mcap_bytes is not None:
            m.write_bytes(mcap_bytes)
        if drop_meta:
            (b / "metadata.yaml").unlink()
        elif meta is not None:
            (b / "metadata.yaml").write_bytes(meta)
        return b

    broken("bag_truncated", raw[: len(raw) // 2])
    broken("bag_truncated_incomplete", raw[: len(raw) // 2], drop_meta=True)
    broken("bag_zeroed", bytes(len(raw)))
    broken("bag_zeroed_incomplete", bytes(len(raw)), drop_meta=True)
    broken("bag_missing_mcap", drop_mcap=True)
    broken("bag_meta_garbage", meta=bytes(range(256)) * 4)
    broken("bag_meta_list", meta=b"- 1\n- 2\n")
    b = broken("bag_fifo", drop_mcap=True)
    os.mkfifo(b / mcap.name)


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

_PATH = ["--out", "{d}/o", "--no-plot"]
_MAP = ["--no-cache", "--quiet", "--out", "{d}/o", "--no-plot"]
#: The hostile-input probes, name: (defect, argv, expected exit (0 or 2), files that must not exist)
HOSTILE = {
    "chain3000": ("H4", ["path", "{d}/chain3000.path.yaml"] + _PATH, 0, ()),
    "chain10000": ("H4", ["path", "{d}/chain10000.path.yaml"] + _PATH, 0, ()),
    "pieces5000": ("H4", ["path", "{d}/pieces5000.path.yaml"] + _PATH, 2, ()),
    "dense3000x100k": ("H4", ["path", "{d}/dense3000x100k.path.yaml"] + _PATH, 2, ()),
    "name_dotdot_path": ("H6", ["path", "{d}/name_dotdot.yaml"] + _PATH, 2,
                         ("{d}/../escaped.path.json", "{d}/../../escaped.path.json")),
    "name_dotdot_map": ("H6", ["map", "{d}/name_dotdot.yaml"] + _MAP, 2,
                        ("{d}/../escaped-map.npz", "{d}/../../escaped-map.npz")),
    "name_abs_path": ("H6", ["path", "{d}/name_abs.yaml"] + _PATH, 2,
                      ("{d}/abs/escaped.path.json",)),
    "stiffness_1e308": ("H7", ["map", "{d}/stiffness_1e308.yaml"] + _MAP, 2, ()),
    "mass_1e308": ("H7", ["path", "{d}/mass_1e308.yaml"] + _PATH, 2, ()),
    "weighted_1e308": ("H7", ["plan", "{d}/ok.yaml", "--h1", "5", "--h2", "0.05", "--cost",
                              "weighted:mu1=1e308,mu4=1e308", "--out", "{d}/o"], 0, ()),
    "plan_map_wrong_shape": ("H7", ["plan", "{d}/ok.yaml", "--map", "{d}/wrong_shape.npz",
                                    "--out", "{d}/o"], 2, ()),
    "store_fifo": ("H8", ["map", "{d}/small.yaml", "--cache-dir", "{d}/store_fifo", "--quiet",
                          "--out", "{d}/o", "--no-plot"], 2, ()),
    "store_dir": ("H8", ["map", "{d}/small.yaml", "--cache-dir", "{d}/store_dir", "--quiet",
                         "--out", "{d}/o", "--no-plot"], 2, ()),
    "store_huge_h5": ("H8", ["map", "{d}/small.yaml", "--cache-dir", "{d}/store_huge", "--quiet",
                             "--out", "{d}/o", "--no-plot"], 0, ()),
    "yaml_20mb": ("H9", ["path", "{d}/yaml_20mb.yaml"] + _PATH, 2, ()),
    "yaml_list_2m": ("H9", ["path", "{d}/yaml_list_2m.yaml"] + _PATH, 2, ()),
    "yaml_fifo": ("H9", ["path", "{d}/fifo.yaml"] + _PATH, 2, ()),
    "yaml_nul": ("H11", ["path", "{d}/yaml_nul.yaml"] + _PATH, 2, ()),
    "yaml_bel": ("H11", ["path", "{d}/yaml_bel.yaml"] + _PATH, 2, ()),
    "proc_self_environ": ("H11", ["path", "/proc/self/environ"] + _PATH, 2, ()),
    "name_nul": ("H11", ["path", "{d}/name_nul.yaml"] + _PATH, 2, ()),
    "expr_999_digits": ("H11", ["path", "{d}/expr_999_digits.yaml"] + _PATH, 2, ()),
    **{f"report_{b}": ("H11", ["report", "{d}/" + f"bag_{b}", "--out", "{d}/o"], 2, ())
       for b in ("truncated", "zeroed", "zeroed_incomplete", "missing_mcap", "meta_garbage",
                 "meta_list", "fifo")},
    # a killed recorder's bag: what was written before the cut is reported (incomplete)
    "report_truncated_incomplete": ("H11", ["report", "{d}/bag_truncated_incomplete", "--out",
                                            "{d}/o"], 0, ()),
    "report_ok": ("H11", ["report", "{d}/bag_ok", "--out", "{d}/o"], 0, ()),
    "mass_string": ("H13", ["path", "{d}/mass_string.yaml"] + _PATH, 2, ()),
    "name_binary": ("H13", ["path", "{d}/name_binary.yaml"] + _PATH, 2, ()),
}
for _n, (_defect, _argv, _rc, _absent) in HOSTILE.items():
    PROBES[_n] = (_defect, _argv)


def _limit():
    resource.setrlimit(resource.RLIMIT_AS, (LIMIT_BYTES, LIMIT_BYTES))


def run(name: str, d: pathlib.Path) -> dict:
    defect, argv = PROBES[name]
    cmd = ["/usr/bin/time", "-f", "RSS_KB %M", sys.executable, "-m", "rcdpr"] + \
        [a.format(d=d) for a in argv]
    t0 = time.perf_counter()
    # own session: a timeout kills /usr/bin/time *and* the command (time does not forward it)
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=_limit, start_new_session=True,
                         env={**os.environ, "RCDPR_CACHE": str(d / "cache")})
    try:
        _, err = p.communicate(timeout=120)
        rc, err = p.returncode, err.replace("Command exited with non-zero status", "")
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        _, err = p.communicate()
        rc = "timeout"
    dt = time.perf_counter() - t0
    m = re.search(r"RSS_KB (\d+)", err)
    rss = int(m.group(1)) / 1024 if m else float("nan")        # peak RSS of the child [MB]
    lines = [x for x in err.splitlines() if x.startswith("rcdpr ") and ": error: " in x]
    ok = rc == 0 or (rc == 2 and len(lines) == 1 and "Traceback" not in err)
    if name in HOSTILE:
        _, _, want, absent = HOSTILE[name]
        escaped = [a.format(d=d) for a in absent if os.path.lexists(a.format(d=d))]
        ok = ok and rc == want and not escaped
        if escaped:
            err += f"\nwrote outside --out: {escaped}"
            lines = [f"rcdpr x: error: wrote outside --out: {escaped}"]
    msg = lines[0].split(": error: ", 1)[1] if lines else ("(answered)" if rc == 0 else
                                                            err.strip().splitlines()[-1:])
    return {"name": name, "defect": defect, "rc": rc, "s": dt, "rss": rss, "ok": ok,
            "traceback": "Traceback" in err, "msg": str(msg)[:150]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", default=None)
    names = ap.parse_args().only or list(PROBES)
    with tempfile.TemporaryDirectory() as tmp:
        d = pathlib.Path(tmp) / "a" / "b"       # '../..' from d/o stays inside tmp
        d.mkdir(parents=True)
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
