"""Benchmark of the whole pipeline on a finer pulley grid: map -> Step VII -> paper
planner -> exact planner, the 10 cm outer grid against the paper's 25 cm one.

Each case runs in a fresh subprocess under an address-space limit (``--rlimit-gb``, like
``ulimit -v``), so that its peak memory is its own. Per stage it records the wall time, the
peak RSS of the process and its children (sampled every 0.1 s with psutil: dask workers are
children) and the load average (the machine may be shared). Stages:

* ``problem``: load and validate the case (the configuration set, its exit points);
* ``map``: :func:`rcdpr.mapping.engine.compute_map` into an empty store -- out of core (on
  disk, memmapped) when the in-memory map would exceed half the memory budget;
* ``load``: the cache hit, i.e. the stored map opened again with every checksum verified;
* ``step7``: :func:`rcdpr.planning.selection.select_configurations` (h1, h2);
* ``paper mu1``, ``exact mu1``, ``exact mu4 (budget)``: the planners on that selection.

Checks printed with the tables: the 25 cm map assembled out of core equals the in-memory map
(SHA-256 of every field), Step VII by blocks equals Step VII on the whole map, and with
``--dask`` the map computed on a ``dask.distributed.LocalCluster`` of worker processes equals
the local one. The quality table puts the plans of both grids side by side (mu1 ... mu5).

    PYTHONPATH=src python bench/bench_scale.py [--case tubular-outer-10cm | --grid-step 0.1]
        [--dask] [--budget 4] [--h1 20] [--h2 0.25] [--no-compare] [--rlimit-gb 9]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
SRC = os.path.join(os.path.dirname(HERE), "src")


#: The section of ``docs/results.md`` this script writes (``--results``); kept as it is when
#: ``bench/reproduce_section4.py`` regenerates the rest of the page.
BEGIN = "<!-- bench_scale: begin (written by bench/bench_scale.py --results; kept by reproduce_section4.py) -->"
END = "<!-- bench_scale: end -->"


def splice_section(page: str, section: str | None) -> str:
    """``page`` with its bench_scale section replaced by ``section`` (appended when absent;
    ``section=None`` keeps the page's own).
    """
    i, j = page.find(BEGIN), page.find(END)
    old = page[i:j + len(END)] if 0 <= i < j else None
    block = old if section is None else f"{BEGIN}\n{section.strip()}\n{END}"
    if block is None:
        return page
    if old is not None:
        return page.replace(old, block)
    return page.rstrip("\n") + "\n\n" + block + "\n"


# ------------------------------------------------------------------------------ child side
class _Peak:
    """Peak RSS of this process plus its children, sampled in a thread [bytes]."""

    def __init__(self, period=0.1):
        import psutil

        self.proc, self.period, self.peak = psutil.Process(), period, 0
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _rss(self):
        total = self.proc.memory_info().rss
        for c in self.proc.children(recursive=True):
            try:
                total += c.memory_info().rss
            except Exception:  # noqa: BLE001 -- a child that just exited
                pass
        return total

    def _run(self):
        while not self._stop.is_set():
            self.peak = max(self.peak, self._rss())
            time.sleep(self.period)

    def reset(self):
        self.peak = self._rss()

    def stop(self):
        self._stop.set()
        self._t.join()


def _digest(fmap) -> dict:
    """SHA-256 of every field of a map, by blocks of rows (works on memmaps)."""
    from rcdpr.mapping.fmap import FeasibilityMap

    out = {}
    rows = max(1, (64 << 20) // max(1, fmap.n_points * 8))
    for name in FeasibilityMap.FIELDS:
        a = getattr(fmap, name)
        h = hashlib.sha256()
        for s in range(0, a.shape[0], rows):
            h.update(np.ascontiguousarray(a[s:s + rows]).tobytes())
        out[name] = h.hexdigest()[:16]
    return out


def _problem(case, grid_step):
    from rcdpr.model import load_problem, parse_problem

    if grid_step is None:
        return load_problem(case)
    from casestudy import tubular as T
    from rcdpr.model import bundled_case_path

    return parse_problem(T.problem_data(T.CHOSEN, "outer", grid_step=grid_step),
                         base_dir=bundled_case_path("tubular-outer").parent)


def child(a) -> None:
    """One pipeline run; prints one JSON line."""
    import resource

    if a.rlimit_gb:
        lim = int(a.rlimit_gb * 2 ** 30)
        resource.setrlimit(resource.RLIMIT_AS, (lim, lim))
    from rcdpr.mapping.engine import compute_map
    from rcdpr.mapping.store import MapStore
    from rcdpr.planning.planner import plan
    from rcdpr.planning.selection import select_configurations
    from rcdpr.planning.settings import PlanSettings

    peak = _Peak()
    stages, res = [], {"case": a.case, "grid_step": a.grid_step}

    def stage(name, fn):
        peak.reset()
        t0 = time.perf_counter()
        out = fn()
        stages.append({"stage": name, "wall_s": time.perf_counter() - t0, "rss": peak.peak,
                       "load": os.getloadavg()[0]})
        print(f"[bench_scale] {a.case}: {name} {stages[-1]['wall_s']:.1f} s, "
              f"RSS {peak.peak / 2**30:.2f} GiB, load {os.getloadavg()[0]:.1f}",
              file=sys.stderr, flush=True)
        return out

    def progress(label):
        last = {}

        def cb(u):                                # rcdpr.progress.Update
            what, frac = f"{label}/{u.stage}", u.fraction
            if frac - last.get(what, -1.0) >= 0.1:
                last[what] = frac
                print(f"[bench_scale]   {what} {100 * frac:.0f}%", file=sys.stderr, flush=True)
        return cb

    p = stage("problem", lambda: _problem(a.case, a.grid_step))
    cs = p.configurations()
    _ = stage("exit points", lambda: cs.distinct_exit_points())
    res["n_configs"], res["n_points"] = int(cs.n_configs), int(len(p.discretized_path().positions))
    store = MapStore(os.path.join(a.store, "local"))
    sched = "local" if a.dask else None
    fm = stage("map" + (" (dask)" if a.dask else ""),
               lambda: compute_map(p, store=store, scheduler=sched, workers=a.workers,
                                   progress=progress("map")))
    res["map_meta"] = {k: fm.meta.get(k) for k in ("out_of_core", "chunk_size", "workers",
                                                    "prepare_seconds", "compute_seconds",
                                                    "backend", "chunks_computed")}
    res["n_feasible"] = int(sum(int(np.count_nonzero(fm.feasible[s:s + 65536]))
                                for s in range(0, fm.n_configs, 65536)))
    if a.map_only:
        res.update(digest=_digest(fm), stages=stages, out_of_core=isinstance(fm.feasible,
                                                                             np.memmap))
        peak.stop()
        print(json.dumps(res))
        return
    del fm
    fm = stage("load", lambda: compute_map(p, store=store))
    res["out_of_core"] = isinstance(fm.feasible, np.memmap)
    sel = stage("step7", lambda: select_configurations(fm, a.h1, a.h2,
                                                       progress=progress("step7")))
    res["selection"] = sel.summary()
    res["selection_meta"] = sel.meta
    plans = {}
    for label, kw in (("paper mu1", dict(planner="paper", objective="mu1")),
                      ("exact mu1", dict(planner="exact", objective="mu1")),
                      ("exact lex:mu1,mu2", dict(planner="exact", objective="lex:mu1,mu2")),
                      ("exact lex:mu1,mu4", dict(planner="exact", objective="lex:mu1,mu4")),
                      (f"exact mu4 (budget {a.budget})",
                       dict(planner="exact", objective="mu4", budget=a.budget,
                            budget_kind="reconfigurations"))):
        try:
            r = stage(label, lambda kw=kw: plan(fm, cs, PlanSettings(h1=a.h1, h2=a.h2, **kw),
                                                selection=sel))
            plans[label] = dict(r.costs, steps=len(r.steps))
        except Exception as exc:  # noqa: BLE001 -- reported in the table
            stages.append({"stage": label, "wall_s": float("nan"), "rss": peak.peak,
                           "load": os.getloadavg()[0], "error": f"{type(exc).__name__}: {exc}"})
            plans[label] = {"error": str(exc)}
    res["plans"] = plans
    res["ru_maxrss"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    res["digest"] = _digest(fm)
    if a.verify:
        # the reference: the same map assembled the other way, and Step VII on the whole map
        other = compute_map(p, store=MapStore(os.path.join(a.store, "other")),
                            out_of_core=not res["out_of_core"], workers=a.workers)
        res["digest_other_assembly"] = _digest(other)
        whole = select_configurations(np.asarray(fm.feasible), a.h1, a.h2,
                                      block_cells=fm.n_configs * fm.n_points)
        res["step7_blocked_equals_whole"] = bool(
            (whole.feasible == sel.feasible).all() and whole.summary() == sel.summary()
            and whole.dominated == sel.dominated and whole.covers == sel.covers)
    peak.stop()
    res["stages"] = stages
    print(json.dumps(res))


# ----------------------------------------------------------------------------- parent side
def run_child(args, store, extra) -> dict:
    cmd = [sys.executable, os.path.abspath(__file__), "--child", "--store", store,
           "--h1", str(args.h1), "--h2", str(args.h2), "--budget", str(args.budget),
           "--rlimit-gb", str(args.rlimit_gb), "--workers", str(args.workers), *extra]
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    res = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, text=True)
    if res.returncode != 0:
        raise SystemExit(f"bench_scale child {extra} failed (exit {res.returncode})")
    return json.loads(res.stdout.strip().splitlines()[-1])


def _gib(x):
    return f"{x / 2**30:.2f}"


def planned_keys(runs) -> list:
    """The runs with the whole pipeline (not the map-only dask run)."""
    return [k for k in runs if "plans" in runs[k]]


def _reading(runs, pk) -> list:
    """One line per planner: what the fine grid changes against the 25 cm one."""
    if len(pk) < 2:
        return []
    a, b = runs[pk[0]]["plans"], runs[pk[-1]]["plans"]
    out = [f"What the finer grid changes ({pk[-1]} against {pk[0]}; a mu1 plan is one of "
           "many with the same mu1, its other costs are not optimized and not comparable):", ""]
    for label in a:
        ca, cb = a[label], b.get(label, {})
        if "error" in ca or "error" in cb:
            continue
        crits = ["mu4"] if "budget" in label else (["mu1", label[-3:]] if "lex:" in label
                                                   else ["mu1"])
        parts = []
        for crit in crits:
            better = cb[crit] > ca[crit] if crit == "mu2" else cb[crit] < ca[crit]
            rel = (cb[crit] - ca[crit]) / abs(ca[crit]) if ca[crit] else 0.0
            verdict = "the same" if cb[crit] == ca[crit] else ("better" if better else "worse")
            parts.append(f"{crit} {verdict}, {ca[crit]:.4g} -> {cb[crit]:.4g} "
                         f"({100 * rel:+.1f} %)")
        out.append(f"- {label}: optimized " + "; then ".join(parts) + f"; reconfigurations "
                   f"{ca['n_reconfigurations']} -> {cb['n_reconfigurations']}")
    return out + [""]


def report(runs: dict, args) -> str:
    keys = list(runs)
    lines = [f"Pipeline map -> Step VII (h1 = {args.h1}, h2 = {args.h2}) -> planners; each case in "
             f"a fresh process under RLIMIT_AS = {args.rlimit_gb:g} GiB, {args.workers} workers. "
             "Wall times are inflated by the load of the shared 2-core machine (load average "
             "at the end of each stage in the table).", ""]
    for k in planned_keys(runs):
        r = runs[k]
        where = "out of core (memmapped npy files in the store)" if r["out_of_core"] else \
            "in memory (HDF5 in the store)"
        lines.append(f"- `{k}`: {r['n_configs']:,} configurations x {r['n_points']} points = "
                     f"{r['n_configs'] * r['n_points']:,} poses; map {where}"
                     f", chunk {r['map_meta']['chunk_size']}; {r['n_feasible']:,} feasible poses; "
                     f"peak RSS of the process {_gib(r['ru_maxrss'])} GiB")
    lines.append("")
    names = []
    for k in keys:
        for s in runs[k]["stages"]:
            base = s["stage"].replace(" (dask)", "")
            if base not in names:
                names.append(base)
    pk = planned_keys(runs)
    ratio = len(pk) >= 2                  # fine grid / 25 cm (the dask run is map-only)
    head = "| stage | " + " | ".join(f"{k} wall [s] | RSS [GiB] | load" for k in keys)
    if ratio:
        head += f" | wall ratio {pk[-1]} / {pk[0]}"
    lines += [head + " |", "| --- |" + " ---: | ---: | ---: |" * len(keys)
              + (" ---: |" if ratio else "")]
    total = {k: 0.0 for k in keys}
    for n in names:
        row, walls = [n], {}
        for k in keys:
            s = next((s for s in runs[k]["stages"] if s["stage"].replace(" (dask)", "") == n),
                     None)
            if s is None:
                row += ["", "", ""]
                continue
            row += [f"{s['wall_s']:.2f}" + (" (failed)" if "error" in s else ""),
                    _gib(s["rss"]), f"{s['load']:.1f}"]
            walls[k] = s["wall_s"]
            if np.isfinite(s["wall_s"]) and n != "load":
                total[k] += s["wall_s"]
        if ratio:
            a, b = walls.get(pk[0]), walls.get(pk[-1])
            row.append(f"{b / a:.1f}" if a and b else "")
        lines.append("| " + " | ".join(row) + " |")
    row = ["**total (without load)**"]
    for k in keys:
        row += [f"**{total[k]:.1f}**", "", ""]
    if ratio:
        row.append(f"{total[pk[-1]] / total[pk[0]]:.1f}")
    lines += ["| " + " | ".join(row) + " |", ""]
    if ratio:
        fine = runs[pk[-1]]
        peak = max(st["rss"] for st in fine["stages"])
        ok = total[pk[-1]] <= 600 and peak <= 6e9
        lines += [f"Target (map + Step VII + both planners <= 10 min wall, peak RSS "
                  f"<= 6 GB on this 2-core machine): {total[pk[-1]]:.0f} s, {_gib(peak)} GiB: "
                  f"**{'met' if ok else 'NOT met'}** (at the load shown).", ""]
    # Step VII counts
    planned = [k for k in keys if "plans" in runs[k]]
    lines += ["| Step VII | " + " | ".join(planned) + " |", "| --- |" + " ---: |" * len(planned)]
    for f in ("n_filtered", "n_dominant", "n_dominant_classes", "n_m", "n_covers",
              "n_graph_configs", "complete"):
        lines.append(f"| {f} | " + " | ".join(str(runs[k]["selection"][f]) for k in planned)
                     + " |")
    lines.append("")
    # quality
    lines += ["| plan | grid | mu1 | reconfigurations | steps | mu2 [N] | mu3 [mm] | mu4 [N] | "
              "mu5 [N] |", "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    planned = [k for k in keys if "plans" in runs[k]]
    for label in runs[planned[0]]["plans"]:
        for k in planned:
            c = runs[k]["plans"].get(label, {})
            if "error" in c:
                lines.append(f"| {label} | {k} | {c['error']} ||||||| ")
                continue
            lines.append(f"| {label} | {k} | {c['mu1']} | {c['n_reconfigurations']} | "
                         f"{c['steps']} | {c['mu2']:.1f} | {1e3 * c['mu3']:.3f} | {c['mu4']:.1f} "
                         f"| {c['mu5']:.1f} |")
    lines.append("")
    lines += _reading(runs, pk)
    for k in keys:
        r = runs[k]
        if "digest_other_assembly" in r:
            same = r["digest_other_assembly"] == r["digest"]
            lines.append(f"- `{k}`: map assembled {'in memory' if r['out_of_core'] else 'out of core'}"
                         f" = map assembled {'out of core' if r['out_of_core'] else 'in memory'}, "
                         f"every field (SHA-256): **{'yes' if same else 'NO'}**; Step VII by "
                         f"blocks = Step VII on the whole map: "
                         f"**{'yes' if r['step7_blocked_equals_whole'] else 'NO'}**")
    if "dask" in runs:
        base = runs[keys[-2]] if len(keys) >= 2 else None
        if base is not None:
            same = base["digest"] == runs["dask"]["digest"]
            lines.append(f"- dask (`LocalCluster`, {args.workers} worker processes) map = local "
                         f"map, every field (SHA-256): **{'yes' if same else 'NO'}** "
                         f"(feasible {runs['dask']['digest']['feasible']})")
    return "\n".join(lines) + "\n"


def section(tables: str, command: str) -> str:
    """The ``docs/results.md`` section around the tables."""
    import datetime

    return "\n".join([
        "## Finer pulley grid: 10 cm against 25 cm", "",
        f"Written by `{command}` on {datetime.datetime.now():%Y-%m-%d %H:%M}. "
        "`tubular-outer-10cm` is `tubular-outer` with the pulleys every 0.10 m on the same bar "
        "segments (an assumption of ours, not in the paper; `src/rcdpr/cases/README.md`); the "
        "10 cm positions do not contain the 25 cm ones (only the segment ends and a few heights "
        "are shared), so a finer grid is not guaranteed to plan at least as well. The issue's "
        "estimate of 25 x 30 x 25 x 30 = 562,500 configurations scales the value counts by 2.5; "
        "the bars' segments hold 11 + 11 (x) and 11 + 16 (z) positions at 0.10 m, i.e. "
        "22 x 27 x 22 x 27 = 352,836 configurations (a symmetric set of 25 x-positions does not "
        "exist on them); the per-pose throughput of the map gives the larger case's time by "
        "proportion (x 1.6).", "",
        "Before the out-of-core pipeline (commit 0098973, measured 2026-12-16 04:55 under "
        "`ulimit -v 8000000`, load 6-12): the in-memory map of the 10 cm grid was computed in "
        "475 s at a peak RSS of 4.75 GB (the five arrays, 26 B per pose, plus the chunks), "
        "and Step VII then failed after 6 s with a MemoryError (the whole-map run detection "
        "allocates ~8 B per pose in int64 temporaries at once: 1.19 GiB for one cumulative sum "
        "on top of 5 GB). Now the map goes to the store's files chunk by chunk, Step VII "
        "cleans blocks of 4 M cells and keeps the filtered rows, and the planners read only "
        "the rows they use (`rcdpr.mapping.fmap.take_rows`). The 25 cm map of this code equals "
        "the one of commit 0098973 in every field (SHA-256 prefixes feasible f91dc963b4bb2b1b, "
        "capacity_margin c88d8909c053bc21, tension_norm 613222722ce0d0f9, position_error "
        "3643614393ddd5ec, failed e6a7fffd37fcdd95; checked 2026-12-16).", "",
        tables.strip()])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="tubular-outer-10cm")
    ap.add_argument("--grid-step", type=float, default=None,
                    help="outer bars at this step [m] instead of --case")
    ap.add_argument("--dask", action="store_true", help="also compute the map on a LocalCluster")
    ap.add_argument("--budget", type=int, default=4, help="reconfigurations, exact mu4")
    ap.add_argument("--h1", type=int, default=20)
    ap.add_argument("--h2", type=float, default=0.25)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rlimit-gb", type=float, default=9.0)
    ap.add_argument("--no-compare", action="store_true", help="skip the 25 cm reference run")
    ap.add_argument("--store", default=None, help="store directory (default: temporary)")
    ap.add_argument("--json", default=None, help="also write the raw results here")
    ap.add_argument("--results", default=None,
                    help="write the tables as the scale section of this page (docs/results.md)")
    ap.add_argument("--from-json", default=None,
                    help="render the tables of an earlier --json instead of running")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--verify", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--map-only", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        child(a)
        return 0
    if a.from_json:
        with open(a.from_json) as fh:
            runs = json.load(fh)
    else:
        runs = run_all(a)
    text = report(runs, a)
    if a.json and not a.from_json:
        with open(a.json, "w") as fh:
            json.dump(runs, fh, indent=1)
    if a.results:
        from rcdpr.atomic import atomic_write_text

        page = open(a.results).read() if os.path.exists(a.results) else ""
        cmd = "PYTHONPATH=src python bench/bench_scale.py " + " ".join(argv or sys.argv[1:])
        atomic_write_text(a.results, splice_section(page, section(text, cmd)))
    print(text)
    return 0


def run_all(a) -> dict:
    """The children of one benchmark run: 25 cm (with the identity checks), the fine grid,
    and its map on dask."""
    if a.store:
        os.makedirs(a.store, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="bench-scale-", dir=a.store) as tmp:
        runs = {}
        if not a.no_compare:
            runs["tubular-outer"] = run_child(a, os.path.join(tmp, "25"),
                                              ["--case", "tubular-outer", "--verify"])
        label = a.case if a.grid_step is None else f"outer, {a.grid_step:g} m bars"
        extra = ["--case", label] + ([] if a.grid_step is None else ["--grid-step",
                                                                     str(a.grid_step)])
        runs[label] = run_child(a, os.path.join(tmp, "fine"), extra)
        if a.dask:
            runs["dask"] = run_child(a, os.path.join(tmp, "dask"),
                                     extra + ["--dask", "--map-only"])
    return runs


if __name__ == "__main__":
    sys.exit(main())
