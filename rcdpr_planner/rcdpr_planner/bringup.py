# Copyright 2026 rcdpr developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""``bringup``: start the rcdpr ROS nodes as processes with parameters from one YAML.

    ros2 run rcdpr_planner bringup [--params FILE] [--with-executor]   # stock install
    rcdpr bringup [--params FILE] [--with-executor]                    # pip environment

The pip environment has no ``ros2 launch``; this command does its job for the rcdpr nodes. It
reads the same parameter file as ``rcdpr_planner/launch/rcdpr.launch.py`` (ROS 2 parameter-file
format, one section per node; default: ``rcdpr_planner/config/rcdpr.yaml``), starts

* ``feasibility_node`` (``python -m rcdpr_feasibility.feasibility_node``),
* ``planner_node`` (``python -m rcdpr_planner.planner_node``),
* ``rcdpr_executor`` (``python -m rcdpr_planner.executor_node``, with ``--with-executor``),

each with ``--ros-args --params-file FILE``, forwards SIGINT/SIGTERM/SIGHUP to them, and stops
them cleanly: SIGINT, then after ``--stop-timeout`` seconds SIGTERM, then SIGKILL. When one node
exits on its own the others are stopped too and its exit status is returned.

This module imports no ROS package: the nodes run in child processes. It lives here, not in
the core, because it knows the ROS package names; the core's ``rcdpr`` command line finds it
through the ``rcdpr.commands`` entry point of this package (``setup.py``), as ``rcdpr bringup``.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from rcdpr.errors import ProblemError

#: name in messages (``rcdpr bringup`` through the core's command line)
PROG = 'rcdpr bringup'
HELP = 'start the feasibility and planner nodes (and the executor) with parameters from one YAML'

#: node name in the parameter file -> module run with ``python -m``
NODES = {
    'feasibility_node': 'rcdpr_feasibility.feasibility_node',
    'planner_node': 'rcdpr_planner.planner_node',
    'rcdpr_executor': 'rcdpr_planner.executor_node',
}
_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def default_params_file() -> Path | None:
    """``rcdpr_planner/config/rcdpr.yaml``: source tree (editable install) or ament share dir."""
    candidates = [Path(__file__).resolve().parent.parent / 'config' / 'rcdpr.yaml']
    for prefix in filter(None, os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)):
        candidates.append(Path(prefix) / 'share' / 'rcdpr_planner' / 'config' / 'rcdpr.yaml')
    if os.environ.get('RCDPR_ROOT'):
        candidates.append(Path(os.environ['RCDPR_ROOT']) / 'rcdpr_planner' / 'config' /
                          'rcdpr.yaml')
    return next((c for c in candidates if c.is_file()), None)


def read_params(path) -> dict:
    """Validate a ROS 2 parameter file: ``{node: {ros__parameters: {...}}}``.

    Raises
    ------
    ProblemError
        Missing file, YAML syntax error, or a section that is not a node's parameters.
    """
    from rcdpr.parsing import load_yaml

    path = Path(path)
    if not path.is_file():
        raise ProblemError('--params', f'{str(path)!r} does not exist')
    try:                             # strict: duplicate keys, depth, alias expansion (issue 14)
        data = load_yaml(path.read_text(), '--params')
    except ProblemError as exc:
        raise ProblemError('--params', f'{path}: {exc.problem}') from None
    if not isinstance(data, dict) or not data:
        raise ProblemError('--params', f'{path}: expected a mapping node -> ros__parameters')
    for node, section in data.items():
        if not isinstance(section, dict) or not isinstance(section.get('ros__parameters'), dict):
            raise ProblemError(f'{node}', f'{path}: section must contain a ros__parameters '
                                          'mapping')
    return data


def commands(params_file, with_executor=False, nodes=None, python=None) -> dict:
    """Command line of every node to start, ``{name: argv}``."""
    python = python or sys.executable
    names = list(nodes) if nodes else ['feasibility_node', 'planner_node']
    if with_executor and 'rcdpr_executor' not in names:
        names.append('rcdpr_executor')
    for n in names:
        if n not in NODES:
            raise ProblemError('--nodes', f"unknown node {n!r}; known: {', '.join(NODES)}")
    return {n: [python, '-m', NODES[n], '--ros-args', '-r', f'__node:={n}',
                '--params-file', str(params_file)] for n in names}


class Bringup:
    """The started children; :meth:`stop` ends them (SIGINT, SIGTERM, SIGKILL)."""

    def __init__(self, argv_by_name: dict, stop_timeout: float = 10.0):
        self.stop_timeout = stop_timeout
        self.children: dict[str, subprocess.Popen] = {}
        self.stopping = False
        for name, argv in argv_by_name.items():
            # own process group: a terminal Ctrl-C reaches us only; we forward it once
            self.children[name] = subprocess.Popen(argv, start_new_session=True)
            print(f'{PROG}: started {name} (pid {self.children[name].pid})', flush=True)

    def _signal_all(self, sig):
        for proc in self.children.values():
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, sig)
                except ProcessLookupError:
                    pass

    def stop(self) -> None:
        self.stopping = True
        for sig, wait in ((signal.SIGINT, self.stop_timeout), (signal.SIGTERM, 5.0),
                          (signal.SIGKILL, 5.0)):
            self._signal_all(sig)
            deadline = time.monotonic() + wait
            while time.monotonic() < deadline and any(p.poll() is None
                                                      for p in self.children.values()):
                time.sleep(0.05)
            if all(p.poll() is not None for p in self.children.values()):
                break
        for name, proc in self.children.items():
            print(f'{PROG}: {name} exited with {proc.poll()}', flush=True)

    def wait(self) -> int:
        """Block until a signal arrives or a child exits; then stop all. Exit status."""
        received = []

        def handler(signum, _frame):
            received.append(signum)

        old = {s: signal.signal(s, handler) for s in _SIGNALS}
        try:
            while not received:
                dead = [(n, p.returncode) for n, p in self.children.items() if p.poll() is not None]
                if dead:
                    name, rc = dead[0]
                    print(f'{PROG}: {name} exited with {rc}; stopping the others',
                          file=sys.stderr, flush=True)
                    self.stop()
                    return rc if rc else 1
                time.sleep(0.1)
            self.stop()
            return 0
        finally:
            for s, h in old.items():
                signal.signal(s, h)


def add_arguments(parser) -> None:
    parser.add_argument('--params', metavar='FILE.yaml', default=None,
                        help='ROS 2 parameter file with one section per node (default: '
                             'rcdpr_planner/config/rcdpr.yaml)')
    parser.add_argument('--with-executor', action='store_true',
                        help='also start the executor node (section rcdpr_executor)')
    parser.add_argument('--nodes', default=None,
                        help='comma-separated node names to start (default: '
                             'feasibility_node,planner_node)')
    parser.add_argument('--stop-timeout', type=float, default=10.0, metavar='S',
                        help='seconds between SIGINT and SIGTERM when stopping (default 10)')
    parser.add_argument('--dry-run', action='store_true',
                        help='print the commands instead of running them')


def run(args) -> int:
    params = args.params or default_params_file()
    if params is None:
        raise ProblemError('--params', 'no parameter file given and rcdpr_planner/config/'
                                       'rcdpr.yaml not found')
    read_params(params)
    nodes = [n.strip() for n in args.nodes.split(',') if n.strip()] if args.nodes else None
    argv = commands(Path(params).resolve(), args.with_executor, nodes)
    if args.dry_run:
        for name, cmd in argv.items():
            print(f"{name}: {' '.join(cmd)}")
        return 0
    if not (args.stop_timeout > 0):
        raise ProblemError('--stop-timeout', f'must be > 0, got {args.stop_timeout}')
    bringup = Bringup(argv, stop_timeout=args.stop_timeout)
    return bringup.wait()


def main(argv=None) -> int:
    """Console script ``bringup`` (``ros2 run rcdpr_planner bringup``): exit status."""
    import argparse

    parser = argparse.ArgumentParser(prog='bringup', description=HELP)
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run(args)
    except ProblemError as exc:
        print(f'bringup: error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
