"""The ``rcdpr`` command line.

Each subcommand lives in its own module ``rcdpr.cli.<name>`` that defines

* ``HELP``: one line shown by ``rcdpr --help``;
* ``add_arguments(parser)``: adds its arguments to an ``argparse`` sub-parser;
* ``run(args) -> int``: does the work and returns the exit code.

Other installed packages add subcommands the same way, as modules named in the entry-point
group ``rcdpr.commands`` (``rcdpr_planner`` adds ``rcdpr bringup``); the core names none of them.

Failures the user can cause are :class:`rcdpr.errors.RcdprError`; they are printed as a single
line ``rcdpr <command>: error: <message>`` and the command exits with status 2 — never a
traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pathlib
import sys

from rcdpr import admission
from rcdpr.errors import ProblemError, RcdprError

#: Subcommands, in the order of the workflow.
COMMANDS = ("render", "path", "evaluate", "map", "plan", "report")
#: Entry-point group of the subcommands other packages add (after these, same interface).
PLUGIN_GROUP = "rcdpr.commands"


def output_dir(path, field: str = "--out") -> pathlib.Path:
    """Create the output directory ``path`` now, before any work, and return it.

    Raises
    ------
    ProblemError
        Naming ``field`` if it exists as a file, cannot be created (``/proc/forbidden``) or
        is not writable, so that a long computation never ends in a failed write.
    """
    out = pathlib.Path(path)
    if out.exists() and not out.is_dir():
        raise ProblemError(field, f"{str(out)!r} exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ProblemError(field, f"cannot create {str(out)!r}: {exc.strerror or exc}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise ProblemError(field, f"{str(out)!r} is not a writable directory")
    return out


def terminal_progress(args):
    """The progress consumer of a command (:class:`rcdpr.progress.TerminalProgress` on stderr,
    silent with ``--quiet``); use it as a context manager and pass it as ``progress=``.
    """
    from rcdpr.progress import TerminalProgress

    return TerminalProgress(enabled=not getattr(args, "quiet", False))


def print_estimate(estimate) -> None:
    """Print a map request's estimate (:class:`rcdpr.admission.RequestEstimate`) and the
    limits it is admitted under, before the map starts.
    """
    limit = admission.time_limit()
    print(f"{estimate}; limits: time {admission.human_seconds(limit)} (--time-limit), memory "
          f"{admission.human_bytes(admission.memory_budget())} "
          f"({admission.memory_budget_source()})", flush=True)


def _load_commands():
    from importlib.metadata import entry_points

    found = {name: importlib.import_module(f"rcdpr.cli.{name}") for name in COMMANDS}
    for ep in entry_points(group=PLUGIN_GROUP):
        if ep.name not in found:
            try:
                found[ep.name] = ep.load()
            except ModuleNotFoundError:      # the package is gone but its metadata is not
                continue
    return found


def build_parser(commands=None) -> argparse.ArgumentParser:
    commands = _load_commands() if commands is None else commands
    parser = argparse.ArgumentParser(
        prog="rcdpr",
        description="Discrete reconfiguration planning for reconfigurable cable-driven "
                    "parallel robots (Gagliardini et al. 2016).")
    _admission_options(parser, None)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, module in commands.items():
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        _admission_options(p, argparse.SUPPRESS)
    return parser


def _admission_options(parser, default) -> None:
    """``--memory-budget`` and ``--time-limit``, given before or after the command (a
    command's copies default to ``argparse.SUPPRESS``: they never overwrite a value given
    before it).
    """
    parser.add_argument("--memory-budget", metavar="SIZE", default=default,
                        help=f"memory one stage may allocate, e.g. 8G (default: "
                             f"${admission.MEMORY_ENV} or half the machine's memory); "
                             "larger requests are refused before they start; the budget is "
                             "also capped by ulimit -v and the cgroup memory limit")
    parser.add_argument("--time-limit", metavar="SECONDS", default=default,
                        help=f"longest estimated map time admitted [s] (default "
                             f"${admission.TIME_ENV} or {admission.DEFAULT_TIME_LIMIT:g}; 0: no "
                             "limit); a map estimated longer is refused before it starts")


def main(argv=None) -> int:
    commands = _load_commands()
    parser = build_parser(commands)
    args = parser.parse_args(argv)
    saved = {name: os.environ.get(name) for name in (admission.MEMORY_ENV, admission.TIME_ENV)}
    try:
        if args.memory_budget is not None:
            os.environ[admission.MEMORY_ENV] = args.memory_budget
            admission.memory_budget()                   # a bad size is an error now
        if args.time_limit is not None:
            os.environ[admission.TIME_ENV] = args.time_limit
            try:
                admission.time_limit()
            except admission.AdmissionError as exc:
                raise ProblemError("--time-limit", exc.problem) from None
        return int(commands[args.command].run(args) or 0)
    except RcdprError as exc:
        print(f"rcdpr {args.command}: error: {exc.render('cli')}", file=sys.stderr)
        return 2
    except OSError as exc:  # a file the user named that cannot be read or written: one line
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"rcdpr {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"rcdpr {args.command}: interrupted", file=sys.stderr)
        return 130
    finally:
        for name, value in saved.items():               # in-process callers keep theirs
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
