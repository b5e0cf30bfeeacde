"""The ``rcdpr`` command line.

Each subcommand lives in its own module ``rcdpr.cli.<name>`` that defines

* ``HELP``: one line shown by ``rcdpr --help``;
* ``add_arguments(parser)``: adds its arguments to an ``argparse`` sub-parser;
* ``run(args) -> int``: does the work and returns the exit code.

Failures the user can cause are :class:`rcdpr.errors.RcdprError`; they are printed as a single
line ``rcdpr <command>: error: <message>`` and the command exits with status 2 — never a
traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from rcdpr.errors import RcdprError

#: Subcommands, in the order of the workflow. A module that is not there yet is skipped.
COMMANDS = ("render", "path", "evaluate", "map", "plan", "report", "bringup")


def _load_commands():
    found = {}
    for name in COMMANDS:
        try:
            found[name] = importlib.import_module(f"rcdpr.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"rcdpr.cli.{name}":
                raise
    return found


def build_parser(commands=None) -> argparse.ArgumentParser:
    commands = _load_commands() if commands is None else commands
    parser = argparse.ArgumentParser(
        prog="rcdpr",
        description="Discrete reconfiguration planning for reconfigurable cable-driven "
                    "parallel robots (Gagliardini et al. 2016).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, module in commands.items():
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
    return parser


def main(argv=None) -> int:
    commands = _load_commands()
    parser = build_parser(commands)
    args = parser.parse_args(argv)
    try:
        return int(commands[args.command].run(args) or 0)
    except RcdprError as exc:
        print(f"rcdpr {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"rcdpr {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
