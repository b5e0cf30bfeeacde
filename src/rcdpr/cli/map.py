"""``rcdpr map CASE``: compute (or load from the cache) the feasibility map of a case (§3.6).

Prints a summary (feasible fraction, per-constraint failure counts, time, cache hit, key),
writes ``<out>/<case>-map.npz`` with the arrays of
:attr:`rcdpr.mapping.fmap.FeasibilityMap.FIELDS` (``feasible``, ``capacity_margin``,
``tension_norm``, ``position_error``, ``failed``; ``(n_configs, n_points)``) and the map's key
(written by :func:`rcdpr.io.plan_io.save_map`, read by ``rcdpr plan --map``) and
``<out>/<case>-map.png`` (:mod:`rcdpr.plots.plot_map`). ``--diagnose`` adds the number of
environment-colliding poses per obstacle
(:func:`rcdpr.constraints.diagnosis.object_collision_counts`, docs/diagnosis.md).

On a cache hit, files that are already up to date are not rewritten (like ``make``): the
``.npz`` if it records the same key, the PNG if it is also newer than that ``.npz``. Writing
the 170 MB ``.npz`` and drawing the PNG of the outer map would otherwise be most of a cache
hit's ~1 s; delete a file to have it written again.
"""

from __future__ import annotations

import os

import numpy as np

from rcdpr.cli import output_dir, print_estimate, terminal_progress
from rcdpr.cli.map_source import add_store_arguments, obtain_map
from rcdpr.errors import ProblemError

HELP = "compute or load the feasibility map of a case; write it as npz + png and print a summary"


def add_arguments(parser):
    parser.add_argument("case", help="bundled case name (e.g. tubular-outer) or problem YAML file")
    parser.add_argument("--out", default=".", metavar="DIR", help="output directory (default: .)")
    parser.add_argument("--chunk-size", type=int, default=None, metavar="N",
                        help="configurations per chunk (default: from the available memory)")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="parallel chunks (default: all cores)")
    parser.add_argument("--scheduler", default=None, metavar="ADDR|local",
                        help="dask.distributed scheduler address tcp://HOST:PORT, or 'local' for a "
                             "LocalCluster of --workers processes (default: this process)")
    add_store_arguments(parser)
    parser.add_argument("--metrics", choices=("culled", "all"), default="culled",
                        help="culled (default): capacity margin only where the cable-interference and "
                             "environment constraints pass, tensions / pose error only where the margin "
                             "is also > 0 (same F, ~5x faster); all: everything at every pose (exact "
                             "per-constraint failure counts)")
    parser.add_argument("--diagnose", action="store_true",
                        help="also count the environment-colliding poses per obstacle (which "
                             "object the cables hit; computed on those poses only)")
    parser.add_argument("--no-plot", action="store_true", help="do not write the PNG")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress on stderr (a bar on a terminal, else a line every "
                             "10 s of a stage longer than 1 s)")


def summary_lines(fmap, problem) -> list[str]:
    """Human-readable summary of a map, one line per entry."""
    from rcdpr.constraints.evaluate import CONSTRAINT_BITS

    f = fmap.feasible
    n_c, n_p = f.shape
    meta = fmap.meta
    lines = [
        f"case: {problem.name}   key: {fmap.key}",
        f"map: {n_c} configurations x {n_p} path points = {f.size} poses",
        f"cache hit: {'yes' if meta.get('cache_hit') else 'no'}   time: "
        f"{meta.get('load_seconds', meta.get('seconds', float('nan'))):.2f} s",
        f"feasible poses: {int(f.sum())} ({100.0 * f.mean():.2f} %)",
        f"configurations feasible somewhere: {int(f.any(axis=1).sum())}   "
        f"best coverage: {100.0 * f.mean(axis=1).max():.1f} %",
        f"path points reachable by some configuration: {int(f.any(axis=0).sum())} of {n_p}",
        "failures per constraint (poses violating it):",
    ]
    culled = meta.get("settings", {}).get("metrics") == "culled"
    evaluated = {}
    if culled:
        # margin evaluated where not NaN; tensions / pose error where additionally margin > 0
        evaluated = {"wrench_feasibility": int(np.count_nonzero(~np.isnan(fmap.capacity_margin))),
                     "pose_error": int(np.count_nonzero(fmap.capacity_margin > 0))}
    for name, bit in CONSTRAINT_BITS.items():
        k = int(np.count_nonzero(fmap.failed & bit))
        n = evaluated.get(name, f.size)
        note = "" if n == f.size else f" of {n} evaluated poses"
        lines.append(f"  {name:<22} {k:>10} ({100.0 * k / max(n, 1):.2f} %{note})")
    if culled:
        lines.append(f"note: metrics mode 'culled' -- {meta.get('metrics_where')}; F is exact")
    return lines


def diagnosis_lines(fmap, problem, path) -> list[str]:
    """Per-object count of the environment-colliding poses (``--diagnose``; §3.5.3).

    From :func:`rcdpr.constraints.diagnosis.object_collision_counts`, most-hit object first.
    """
    import time

    from rcdpr.constraints.diagnosis import object_collision_counts

    t0 = time.perf_counter()
    res = object_collision_counts(problem, fmap.failed, path.positions, path.rotations)
    env, n = problem.environment, res["colliding"]
    lines = [f"environment collisions per object ({n} poses fail environment_collision; a pose "
             "counts for every object one of its cables is within phi_c / 2 of):"]
    hit = sorted((o for o in res["objects"] if o["poses"]), key=lambda o: (-o["poses"], o["index"]))
    width = max([len(env.label(o["index"])) for o in hit] + [10])
    for o in hit:
        lines.append(f"  {env.label(o['index']):<{width}} {o['poses']:>10} ({100.0 * o['poses'] / max(n, 1):.2f} %)"
                     f"   only this object: {o['only']:>9}   cables: {', '.join(map(str, o['cables']))}")
    clear = len(res["objects"]) - len(hit)
    if clear:
        lines.append(f"  {clear} other objects: hit by no cable")
    lines.append(f"  ({res['segments']} cable segments examined in {time.perf_counter() - t0:.2f} s)")
    return lines


def run(args) -> int:
    from rcdpr.io.plan_io import map_file_key, save_map
    from rcdpr.mapping.key import MapSettings
    from rcdpr.model import load_problem

    if args.chunk_size is not None and args.chunk_size < 1:
        raise ProblemError("--chunk-size", f"must be >= 1, got {args.chunk_size}")
    if args.workers is not None and args.workers < 1:
        raise ProblemError("--workers", f"must be >= 1, got {args.workers}")
    problem = load_problem(args.case)
    output_dir(args.out)  # before computing: a bad --out is an error now, not after the map
    with terminal_progress(args) as progress:
        fmap, _ = obtain_map(problem, args, chunk_size=args.chunk_size, workers=args.workers,
                             scheduler=args.scheduler, progress=progress,
                             on_estimate=print_estimate,
                             settings=MapSettings(metrics=args.metrics))
    for line in summary_lines(fmap, problem):
        print(line)
    if args.diagnose:   # the map of `rcdpr map` is always on the problem's own path
        for line in diagnosis_lines(fmap, problem, problem.discretized_path()):
            print(line)
    from rcdpr.model.files import output_file
    npz = os.fspath(output_file(args.out, f"{problem.name}-map.npz"))
    png = os.fspath(output_file(args.out, f"{problem.name}-map.png"))
    fresh = bool(fmap.meta.get("cache_hit")) and map_file_key(npz) == fmap.key
    if fresh:
        print(f"{npz} is up to date (same map key), not rewritten")
    else:
        print(f"wrote {save_map(npz, fmap)}")
    png_fresh = fresh and os.path.isfile(png) and os.path.getmtime(png) >= os.path.getmtime(npz)
    if args.no_plot:
        pass
    elif png_fresh:
        print(f"{png} is up to date, not redrawn")
    else:
        from rcdpr.plots.plot_map import plot_feasibility_map   # matplotlib: only for the PNG

        cs = problem.configurations()

        def label(j):
            return " ".join(f"{k}={v:g}" for k, v in cs.parameters(j).items())

        png = plot_feasibility_map(fmap, png, config_labels=label, problem=problem,
                                   title=f"{problem.name}: feasibility map (Definition 1)")
        print(f"wrote {png}")
    return 0
