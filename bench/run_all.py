"""Run every benchmark script ``bench/bench_*.py`` and write ``BENCHMARKS.md``.

Each script prints markdown on stdout; it runs in its own subprocess (``PYTHONPATH=src``) with a
timeout, and its output goes into ``BENCHMARKS.md`` under a heading, after a description of the
machine (CPU model, cores, RAM, OS, Python / numpy / numba versions, load average).

    python bench/run_all.py [--timeout 1800] [--only map,wrench] [--out BENCHMARKS.md]

The scripts run with their default arguments. The file is written atomically.
"""

from __future__ import annotations

import argparse
import datetime
import glob
import os
import platform
import re
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
SRC = os.path.join(ROOT, "src")
#: Preferred order; any other bench_*.py follows alphabetically.
ORDER = ("bench_map.py", "bench_mesh.py", "bench_wrench.py", "bench_stiffness_collision.py",
         "bench_planning.py", "bench_verify.py", "bench_motion.py", "bench_cli.py",
         "bench_scale.py")


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_lines() -> list[str]:
    import numpy

    try:
        import numba

        numba_v = numba.__version__
    except ImportError:  # pragma: no cover
        numba_v = "not installed"
    try:
        import psutil

        ram = f"{psutil.virtual_memory().total / 2**30:.1f} GiB"
        phys = psutil.cpu_count(logical=False)
    except ImportError:  # pragma: no cover
        ram, phys = "unknown", None
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover
        usable = os.cpu_count()
    try:
        osname = platform.freedesktop_os_release().get("PRETTY_NAME", platform.platform())
    except (OSError, AttributeError):
        osname = platform.platform()
    load = os.getloadavg()
    return [
        f"- date: {datetime.datetime.now().astimezone().isoformat(timespec='seconds')}",
        f"- CPU: {cpu_model()}; {os.cpu_count()} logical cores ({phys} physical), {usable} usable",
        f"- RAM: {ram}",
        f"- OS: {osname} (kernel {platform.release()}, {platform.machine()})",
        f"- Python {platform.python_version()}, numpy {numpy.__version__}, numba {numba_v}",
        f"- load average before the run: {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f} "
        "(the machine is shared; numbers are wall-clock)",
    ]


def scripts(only=None) -> list[str]:
    found = sorted(os.path.basename(p) for p in glob.glob(os.path.join(HERE, "bench_*.py")))
    ordered = [s for s in ORDER if s in found] + [s for s in found if s not in ORDER]
    if only:
        want = {f"bench_{w}.py" if not w.startswith("bench_") else w for w in only}
        ordered = [s for s in ordered if s in want]
    return ordered


def run_script(name: str, timeout: float) -> tuple[str, float, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    t0 = time.perf_counter()
    try:
        res = subprocess.run([sys.executable, os.path.join(HERE, name)], cwd=ROOT, env=env,
                             capture_output=True, text=True, timeout=timeout)
        dt = time.perf_counter() - t0
        if res.returncode != 0:
            tail = "\n".join(res.stderr.strip().splitlines()[-15:])
            return (res.stdout + f"\n**FAILED** (exit {res.returncode}):\n\n```\n{tail}\n```\n", dt, "failed")
        return res.stdout, dt, "ok"
    except subprocess.TimeoutExpired as exc:
        out = exc.stdout.decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        return out + f"\n**TIMEOUT** after {timeout:.0f} s\n", time.perf_counter() - t0, "timeout"


def _sections(text: str) -> tuple[str, dict]:
    """``(head, {script: section})`` of a BENCHMARKS.md text (sections start at ``# `bench/``)."""
    chunks = re.split(r"(?m)^(?=# `bench/)", text)
    return chunks[0], {re.match(r"# `bench/([^`]+)`", c).group(1): c for c in chunks[1:]}


def merge_sections(old: str, new: str) -> str:
    """``old`` with the scripts run now (``new``) replaced: their sections and summary rows.

    ``--only`` runs a few scripts; the page keeps every other script's last results.
    """
    old_head, old_secs = _sections(old)
    new_head, new_secs = _sections(new)
    rows = {m.group(1): m.group(0) for m in re.finditer(r"(?m)^\| `([^`]+)` \|.*$", old_head)}
    rows.update({m.group(1): m.group(0)
                 for m in re.finditer(r"(?m)^\| `([^`]+)` \|.*$", new_head)})
    secs = {**old_secs, **new_secs}
    order = [n for n in scripts() if n in secs] + sorted(set(secs) - set(scripts()))
    head = re.sub(r"(?ms)^\| `.*?(?=^\n)", "\n".join(rows[n] for n in order if n in rows) + "\n",
                  old_head, count=1)
    return head + "".join(secs[n] if secs[n].endswith("\n") else secs[n] + "\n" for n in order)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timeout", type=float, default=1800.0, help="per script [s]")
    ap.add_argument("--only", default=None, help="comma-separated script names, e.g. map,wrench")
    ap.add_argument("--out", default=os.path.join(ROOT, "BENCHMARKS.md"))
    a = ap.parse_args(argv)
    names = scripts(a.only.split(",") if a.only else None)
    parts = ["# Benchmarks", "",
             "Written by `bench/run_all.py` (`make bench`); every `bench/bench_*.py` runs in its own "
             "subprocess and prints the tables below.", "", "## Machine", "", *machine_lines(), ""]
    summary, statuses = [], []
    for name in names:
        print(f"[run_all] {name} ...", file=sys.stderr, flush=True)
        out, dt, status = run_script(name, a.timeout)
        print(f"[run_all] {name}: {status} in {dt:.0f} s", file=sys.stderr, flush=True)
        summary.append(f"| `{name}` | {status} | {dt:.0f} |")
        statuses.append(status)
        parts += [f"# `bench/{name}`", "", out.strip(), ""]
    parts[parts.index("## Machine"):parts.index("## Machine")] = [
        "| script | status | wall [s] |", "| --- | --- | ---: |", *summary, ""]
    text = "\n".join(parts).rstrip() + "\n"
    if a.only and os.path.exists(a.out):
        with open(a.out) as fh:
            text = merge_sections(fh.read(), text)
    d = os.path.dirname(os.path.abspath(a.out))
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-", suffix=".md")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.chmod(tmp, 0o644)
    os.replace(tmp, a.out)
    print(f"[run_all] wrote {a.out}", file=sys.stderr)
    return 0 if all(st == "ok" for st in statuses) else 1


if __name__ == "__main__":
    sys.exit(main())
