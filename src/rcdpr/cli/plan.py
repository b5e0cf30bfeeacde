"""``rcdpr plan``: Steps VII-X (paper §3.7-3.10) and the exact planner."""

from __future__ import annotations

import argparse
from pathlib import Path

from rcdpr.cli import output_dir, print_estimate, terminal_progress
from rcdpr.app.plan_cache import format_plan, plan_text
from rcdpr.cli.map_source import add_store_arguments, origin, store_from
from rcdpr.errors import ProblemError
from rcdpr.planning.settings import BUDGET_KINDS, DEFAULTS, PLANNERS, PlanSettings
from rcdpr.planning.verify import DEFAULT_REFINE

HELP = "plan the reconfigurations of a case (Steps VII-X): steps table, five costs, JSON/YAML/PNG"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("case", nargs="?", default=None,
                        help="bundled case name or problem YAML (optional with --map FILE.npz "
                             "that holds exit_points)")
    d = DEFAULTS
    parser.add_argument("--objective", "--cost", dest="objective", default=d.objective,
                        help="mu1|mu2|mu3|mu4|mu5|lex:mu1,muX|weighted:mu1=1,mu4=0.01 "
                             f"(default {d.objective})")
    parser.add_argument("--planner", default=d.planner,
                        help=f"{'|'.join(PLANNERS)} (default {d.planner})")
    parser.add_argument("--budget", type=int, default=d.budget,
                        help="at most R exit-point changes (or reconfigurations, --budget-kind)")
    parser.add_argument("--budget-kind", default=d.budget_kind,
                        help=f"{'|'.join(BUDGET_KINDS)} (default {d.budget_kind})")
    parser.add_argument("--h1", type=int, default=d.h1,
                        help=f"minimum cluster size [points] (default {d.h1})")
    parser.add_argument("--h2", type=float, default=d.h2,
                        help=f"minimum fraction of feasible points (default {d.h2})")
    parser.add_argument("--out", default=None, help="directory for plan.json/.yaml/.png")
    parser.add_argument("--map", default=None, help="saved map (.npz with the five arrays)")
    add_store_arguments(parser)
    parser.add_argument("--verify-refine", type=int, default=DEFAULT_REFINE,
                        help="samples per interval of the verification between the path points "
                             f"(default {DEFAULT_REFINE}; needs the case)")
    parser.add_argument("--allow-violations", action="store_true",
                        help="write the plan even if a constraint is violated between its path "
                             "points (otherwise an error, exit 2, nothing written)")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress on stderr (map, Step VII, planner, verification, "
                             "sequencing)")


def planning_service(args, progress=None):
    """The :class:`rcdpr.app.planning.PlanningService` of ``rcdpr plan``: maps from the store of
    ``args`` (``--cache-dir``, ``--no-cache``) or computed here, every checked plan without a
    violation kept next to them (:mod:`rcdpr.app.plan_cache`) with the text printed for it.
    """
    import sys

    from rcdpr.app.maps import local_fetch
    from rcdpr.app.plan_cache import PlanCache
    from rcdpr.app.planning import PlanningService

    store = store_from(args)
    return PlanningService(
        local_fetch(store, progress=progress, on_estimate=print_estimate), store=store,
        verify_refine=args.verify_refine, progress=progress,
        plan_cache=None if store is None else PlanCache(store.root),
        describe=plan_text,
        log=lambda line: print(line, file=sys.stderr))


def _files_up_to_date(plan: dict, out) -> bool:
    """``out`` holds ``plan.json`` with exactly ``plan``, ``plan.yaml`` and a newer ``plan.png``."""
    import json

    out = Path(out)
    try:
        same = json.loads((out / "plan.json").read_text(encoding="utf-8")) == plan
        return (same and (out / "plan.yaml").is_file()
                and (out / "plan.png").stat().st_mtime_ns >= (out / "plan.json").stat().st_mtime_ns)
    except (OSError, ValueError):
        return False


def stored_plan(service, problem, settings, args):
    """The stored entry of this plan (:meth:`PlanningService.stored_plan`) or None; prints its
    origin. With ``--out``, only if the directory already holds this plan's files (drawing the
    PNG again needs the map).
    """
    entry = service.stored_plan(problem, settings)
    if entry is None or (args.out and not _files_up_to_date(entry["plan"], args.out)):
        return None
    where = service.store.file_for(entry["map_key"])
    state = f"in the store at {where}" if where.exists() else f"{where} no longer stored"
    print(f"map: not loaded, the plan of map {entry['map_key'][:12]} is stored ({state})")
    print(f"plan: cache hit {service.plan_cache.file_for(service.plan_key(problem, settings))} "
          f"(planned and verified {entry['written']}; --no-cache replans)")
    return entry


def run(args) -> int:
    with terminal_progress(args) as progress:
        return _run(args, progress)


def _run(args, progress) -> int:
    settings = PlanSettings(objective=args.objective, planner=args.planner, h1=args.h1,
                            h2=args.h2, budget=args.budget, budget_kind=args.budget_kind)
    if args.out:
        output_dir(args.out)  # before planning: a bad --out is an error now
    problem = None
    if args.case is not None:
        from rcdpr.model import load_problem

        problem = load_problem(args.case)
    if args.map is not None:
        return _run_on_map_file(args, settings, problem, progress)
    if problem is None:
        raise ProblemError("case", "give a case or --map FILE.npz")
    from rcdpr.app.planning import map_shape

    service = planning_service(args, progress)
    cached = stored_plan(service, problem, settings, args)
    if cached is not None:
        print(cached["text"])
        if args.out:
            print(f"{Path(args.out) / 'plan.json'}, plan.yaml and plan.png are up to date")
        return 0
    known = service.problem(lambda: problem)
    fmap, _ = service.fmap(known.key, source=problem, shape=map_shape(known))
    print(origin(fmap, service.store))
    sel = service.selection(known, fmap, settings.h1, settings.h2)  # once: planned and plotted
    plan, check = service.plan_checked(known, fmap, settings, case=args.case)
    print(format_plan(plan))
    print(check.format())
    if not args.allow_violations:
        check.raise_for_violations()            # one line, exit 2, nothing written
    _write(args, plan, sel, problem)
    return 0


def _run_on_map_file(args, settings, problem, progress) -> int:
    """``rcdpr plan [CASE] --map FILE.npz``: plan on a saved map (no store, no stored plan)."""
    from rcdpr.io.plan_io import load_map

    fmap, file_configs = load_map(args.map)
    configs = file_configs
    if problem is not None:
        from rcdpr.mapping.lookup import check_map_shape
        check_map_shape(fmap, problem)
        configs = problem.configurations()
    print(f"map: read from file {args.map}")
    from rcdpr import planning            # scipy.optimize, networkx: only when planning
    from rcdpr.planning.selection import select_configurations

    sel = select_configurations(fmap, settings.h1, settings.h2,     # once: planned and plotted
                                progress=progress)
    plan = planning.plan(fmap, configs, settings, selection=sel, progress=progress)
    print(format_plan(plan))
    if problem is not None:
        from rcdpr.app.planning import check_and_annotate

        check = check_and_annotate(problem, plan, refine=args.verify_refine, progress=progress)
        print(check.format())
        if not args.allow_violations:
            check.raise_for_violations()        # one line, exit 2, nothing written
    else:
        print("verification between the points and reconfiguration sequencing skipped: give "
              "the case (a map file has no robot, task or environment)")
    _write(args, plan, sel, problem)
    return 0


def _write(args, plan, sel, problem) -> None:
    """``plan.json``, ``plan.yaml`` and ``plan.png`` into ``--out`` (if given)."""
    if args.out:
        from rcdpr.io.plan_io import write_plan
        from rcdpr.plots.plot_plan import plot_plan    # matplotlib: only for the PNG

        paths = write_plan(plan, args.out)
        png = plot_plan(plan, sel.feasible, Path(args.out) / "plan.png", problem=problem)
        print(f"wrote {paths['json']}, {paths['yaml']}, {png}")
