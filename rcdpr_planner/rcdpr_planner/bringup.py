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

    ros2 run rcdpr_planner bringup [--robot CELL.yaml] [--params FILE] [--with-drivers]
    rcdpr bringup [--robot CELL.yaml] [--params FILE] [--with-executor] [--with-drivers]
                  [--namespace NS] [-p NODE.PARAM=VALUE ...]           # pip environment

The pip environment has no ``ros2 launch``; this command does its job for the rcdpr nodes. It
reads the same parameter file as ``rcdpr_planner/launch/rcdpr.launch.py`` (ROS 2 parameter-file
format, one section per node; default: ``rcdpr_planner/config/rcdpr.yaml``), starts

* ``feasibility_node`` (``python -m rcdpr_feasibility.feasibility_node``),
* ``planner_node`` (``python -m rcdpr_planner.planner_node``),
* ``rcdpr_executor`` (``python -m rcdpr_planner.executor_node``, with ``--with-executor``),
* ``rcdpr_sim_pulley_driver`` and ``rcdpr_sim_winch_driver`` (``rcdpr_planner.sim_*_driver``,
  the simulated pulley controllers and winches, with ``--with-drivers``, which implies
  ``--with-executor``: the drivers serve the executor's topics),

each with ``--ros-args --params-file FILE``, forwards SIGINT/SIGTERM/SIGHUP to them, and stops
them cleanly: SIGINT, then after ``--stop-timeout`` seconds SIGTERM, then SIGKILL. When one node
exits on its own the others are stopped too and its exit status is returned.

The robot: ``--robot CELL.yaml`` (a problem YAML, or a bundled case name) sets the one
parameter every node reads its robot from, ``robot_file`` (robot, layout and task defaults for
the feasibility and planner nodes; anchors, limits and motor data for the executor and the
drivers: they read the same file), and adds the file's directory to ``data_dirs`` of the
feasibility and planner nodes, so that a cell controller may name ``--case CELL.yaml`` and the
files beside it (path, meshes). The packaged parameter file sets ``robot_file`` once, in its
shared ``/**`` section; ``ros2 launch rcdpr_planner rcdpr.launch.py robot:=CELL.yaml`` does the
same as ``--robot`` (:func:`robot_parameters` is used by both).

Names: every node uses relative names below ``rcdpr/`` (``rcdpr/plan_reconfiguration``,
``rcdpr/execute_plan``, ...), so ``--namespace cell1`` (``-r __ns:=/cell1`` for every node)
moves the whole set to ``/cell1/rcdpr/...``. A parameter-file section ``planner_node`` names the
node ``/planner_node`` only, which a namespaced node does not match: with ``--namespace``,
``--robot`` or ``-p`` the nodes get a derived file (temporary, removed at exit) whose sections
are ``/**/NAME`` (any namespace): the shared ``/**`` section folded into each node's section,
then the ``--robot`` and ``-p`` values applied (in this order).

This module imports no ROS package: the nodes run in child processes. It lives here, not in
the core, because it knows the ROS package names; the core's ``rcdpr`` command line finds it
through the ``rcdpr.commands`` entry point of this package (``setup.py``), as ``rcdpr bringup``.
"""

from __future__ import annotations

import os
import re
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
    'rcdpr_sim_pulley_driver': 'rcdpr_planner.sim_pulley_driver',
    'rcdpr_sim_winch_driver': 'rcdpr_planner.sim_winch_driver',
}
#: section prefix matching a node in any namespace (ROS 2 parameter-file wildcard)
ANY_NS = '/**/'
#: section of the parameters shared by every node (ROS 2 parameter-file wildcard)
SHARED = '/**'
#: the parameter naming the robot, the same in every node
ROBOT_PARAM = 'robot_file'
#: the nodes that resolve problem files named in requests inside ``data_dirs``
DATA_DIR_NODES = ('feasibility_node', 'planner_node')
#: the simulated drivers started by ``--with-drivers``
DRIVERS = ('rcdpr_sim_pulley_driver', 'rcdpr_sim_winch_driver')
#: a ROS 2 namespace: tokens of letters, digits and underscores (not starting with a digit)
_NS_TOKEN = re.compile(r'^[A-Za-z_][A-Za-z0-9_]*$')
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

    Sections ``/**/NAME`` are returned as ``NAME``.

    Raises
    ------
    ProblemError
        Missing file, YAML syntax error, or a section that is not a node's parameters.
    """
    from rcdpr.parsing import load_yaml

    path = Path(path)
    if not path.is_file():
        raise ProblemError('--params', f'{str(path)!r} does not exist')
    try:                             # strict: duplicate keys, depth, alias expansion
        data = load_yaml(path.read_text(), '--params')
    except ProblemError as exc:
        raise ProblemError('--params', f'{path}: {exc.problem}') from None
    if not isinstance(data, dict) or not data:
        raise ProblemError('--params', f'{path}: expected a mapping node -> ros__parameters')
    for node, section in data.items():
        if not isinstance(section, dict) or not isinstance(section.get('ros__parameters'), dict):
            raise ProblemError(f'{node}', f'{path}: section must contain a ros__parameters '
                                          'mapping')
    # ``/**/NAME`` (NAME in any namespace, as the packaged file writes it) is node NAME;
    # ``/**`` (every node) stays ``/**``
    return {str(k)[len(ANY_NS):] if str(k).startswith(ANY_NS) else k: v for k, v in data.items()}


def robot_parameters(robot, sections=None) -> dict:
    """``{node: {param: value}}`` putting every node on the robot ``robot``.

    Parameters
    ----------
    robot : str or path
        A problem YAML (robot, layout, task; made absolute) or a bundled case name.
    sections : dict, optional
        The parameter file (:func:`read_params`): the ``data_dirs`` it gives a node (or the
        shared section) are kept, the robot file's directory is appended.

    Raises
    ------
    ProblemError
        ``--robot`` is neither a bundled case nor a robot description (robot and layout).
    """
    from rcdpr.app.requests import load_robot_description
    from rcdpr.model import bundled_cases

    text = str(robot).strip()
    if not text:
        raise ProblemError('--robot', 'is empty: give a problem YAML or a bundled case name')
    folder = None
    if text not in bundled_cases():
        path = Path(text).expanduser().resolve()
        if not path.is_file():
            raise ProblemError('--robot', f'{text!r} is neither a bundled case '
                                          f"({', '.join(sorted(bundled_cases()))}) nor a file")
        text, folder = str(path), str(path.parent)
    try:
        load_robot_description(text)
    except ProblemError as exc:
        raise ProblemError('--robot', f'{robot}: {exc}') from None
    sections = sections or {}
    shared = (sections.get(SHARED) or {}).get('ros__parameters', {})
    out = {}
    for node in NODES:
        out[node] = {ROBOT_PARAM: text}
        if node in DATA_DIR_NODES and folder is not None:
            own = (sections.get(node) or {}).get('ros__parameters', {})
            dirs = [str(d) for d in own.get('data_dirs', shared.get('data_dirs', [])) if d]
            out[node]['data_dirs'] = dirs + ([folder] if folder not in dirs else [])
    return out


def normalize_namespace(ns: str) -> str:
    """``'/a/b'`` of ``'a/b'``, ``'/a/b/'`` ...; ``''`` for none (the root namespace).

    Raises
    ------
    ProblemError
        A token that is not a ROS name (``--namespace``).
    """
    tokens = [x for x in str(ns or '').strip().split('/') if x]
    for x in tokens:
        if not _NS_TOKEN.match(x):
            raise ProblemError('--namespace', f'{ns!r}: {x!r} is not a ROS name (letters, '
                                              'digits, underscores; not starting with a digit)')
    return '/' + '/'.join(tokens) if tokens else ''


def parse_overrides(items) -> dict:
    """``{node: {param: value}}`` of ``NODE.PARAM=VALUE`` strings (values read as YAML)."""
    import yaml

    out: dict = {}
    for item in items or ():
        key, sep, value = str(item).partition('=')
        node, dot, name = key.strip().partition('.')
        if not sep or not dot or not node or not name:
            raise ProblemError('-p', f'{item!r}: expected NODE.PARAM=VALUE, e.g. '
                                     'planner_node.cache_dir=/tmp/maps')
        if node not in NODES:
            raise ProblemError('-p', f"{item!r}: unknown node {node!r}; known: "
                                     f"{', '.join(NODES)}")
        try:
            out.setdefault(node, {})[name] = yaml.safe_load(value) if value.strip() else ''
        except yaml.YAMLError as exc:
            raise ProblemError('-p', f'{item!r}: the value is not YAML: {exc}') from None
    return out


def derived_params(params: dict, *overrides: dict) -> dict:
    """The parameter file for namespaced nodes: every plain section ``NAME`` as ``/**/NAME``
    (matches the node in any namespace) with the shared ``/**`` section folded in (a node's
    own value wins), then each of ``overrides`` ``{node: {param: value}}`` applied in order.
    Every node has one section: no value depends on how ROS orders two matching sections.
    """
    shared = dict((params.get(SHARED) or {}).get('ros__parameters', {}))
    out = {}
    for node in [*NODES, *(n for n in params if n not in NODES and n != SHARED)]:
        key = node if node.startswith('/') else ANY_NS + node
        values = {**shared, **(params.get(node) or {}).get('ros__parameters', {})}
        out[key] = {'ros__parameters': values}
    for over in overrides:
        for node, values in over.items():
            out[ANY_NS + node]['ros__parameters'].update(values)
    return out


def commands(params_file, with_executor=False, nodes=None, python=None, namespace='',
             with_drivers=False) -> dict:
    """Command line of every node to start, ``{name: argv}``."""
    python = python or sys.executable
    names = list(nodes) if nodes else ['feasibility_node', 'planner_node']
    extra = (['rcdpr_executor'] if with_executor or with_drivers else []) + \
        (list(DRIVERS) if with_drivers else [])
    names += [n for n in extra if n not in names]
    for n in names:
        if n not in NODES:
            raise ProblemError('--nodes', f"unknown node {n!r}; known: {', '.join(NODES)}")
    ns = ['-r', f'__ns:={namespace}'] if namespace else []
    return {n: [python, '-m', NODES[n], '--ros-args', '-r', f'__node:={n}', *ns,
                '--params-file', str(params_file)] for n in names}


class Bringup:
    """The started children; :meth:`stop` ends them (SIGINT, SIGTERM, SIGKILL)."""

    def __init__(self, argv_by_name: dict, stop_timeout: float = 10.0, log_dir=None):
        self.stop_timeout = stop_timeout
        self.children: dict[str, subprocess.Popen] = {}
        self.stopping = False
        for name, argv in argv_by_name.items():
            out = None
            if log_dir is not None:                      # NAME.log, else our own output
                out = open(Path(log_dir) / f'{name}.log', 'ab')   # noqa: SIM115 -- child's
            # own process group: a terminal Ctrl-C reaches us only; we forward it once
            self.children[name] = subprocess.Popen(argv, start_new_session=True, stdout=out,
                                                   stderr=subprocess.STDOUT if out else None)
            if out is not None:
                out.close()                              # the child holds its own descriptor
            print(f'{PROG}: started {name} (pid {self.children[name].pid})'
                  + (f', log {Path(log_dir) / f"{name}.log"}' if out else ''), flush=True)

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
    parser.add_argument('--robot', metavar='CELL.yaml', default=None,
                        help='the robot of every node (parameter robot_file): a problem YAML '
                             '(robot, layout, task) or a bundled case; its directory is added '
                             'to data_dirs (default: the parameter file\'s robot_file)')
    parser.add_argument('--params', metavar='FILE.yaml', default=None,
                        help='ROS 2 parameter file with one section per node (default: '
                             'rcdpr_planner/config/rcdpr.yaml)')
    parser.add_argument('--with-executor', action='store_true',
                        help='also start the executor node (section rcdpr_executor)')
    parser.add_argument('--with-drivers', action='store_true',
                        help='also start the simulated pulley and winch drivers (sections '
                             'rcdpr_sim_pulley_driver, rcdpr_sim_winch_driver) and the executor')
    parser.add_argument('--namespace', default='', metavar='NS',
                        help='ROS namespace of every node (e.g. cell1: /cell1/rcdpr/...; '
                             'default: none)')
    parser.add_argument('-p', '--param', action='append', default=[], metavar='NODE.P=V',
                        help='set parameter P of node NODE (value read as YAML), e.g. '
                             'planner_node.cache_dir=/tmp/maps; repeatable')
    parser.add_argument('--nodes', default=None,
                        help='comma-separated node names to start (default: '
                             'feasibility_node,planner_node)')
    parser.add_argument('--log-dir', default=None, metavar='DIR',
                        help='write the output of each node to DIR/NAME.log (default: this '
                             'command\'s output)')
    parser.add_argument('--stop-timeout', type=float, default=10.0, metavar='S',
                        help='seconds between SIGINT and SIGTERM when stopping (default 10)')
    parser.add_argument('--dry-run', action='store_true',
                        help='print the commands instead of running them')


def run(args) -> int:
    params = args.params or default_params_file()
    if params is None:
        raise ProblemError('--params', 'no parameter file given and rcdpr_planner/config/'
                                       'rcdpr.yaml not found')
    sections = read_params(params)
    namespace = normalize_namespace(args.namespace)
    overrides = parse_overrides(args.param)
    nodes = [n.strip() for n in args.nodes.split(',') if n.strip()] if args.nodes else None
    if not (args.stop_timeout > 0):
        raise ProblemError('--stop-timeout', f'must be > 0, got {args.stop_timeout}')
    robot = robot_parameters(args.robot, sections) if args.robot else {}
    tmp = None
    try:
        if namespace or overrides or robot:
            import tempfile

            import yaml

            tmp = tempfile.TemporaryDirectory(prefix='rcdpr-bringup-')
            params = Path(tmp.name) / 'params.yaml'
            params.write_text(yaml.safe_dump(derived_params(sections, robot, overrides)))
        argv = commands(Path(params).resolve(), args.with_executor, nodes,
                        namespace=namespace, with_drivers=args.with_drivers)
        if args.dry_run:
            for name, cmd in argv.items():
                print(f"{name}: {' '.join(cmd)}")
            return 0
        if robot:
            print(f"{PROG}: robot {robot['planner_node'][ROBOT_PARAM]}", flush=True)
        if namespace:
            print(f'{PROG}: namespace {namespace} (names {namespace}/rcdpr/...)', flush=True)
        if args.log_dir:
            try:
                Path(args.log_dir).mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise ProblemError('--log-dir', f'{args.log_dir!r}: {exc.strerror}') from None
        bringup = Bringup(argv, stop_timeout=args.stop_timeout, log_dir=args.log_dir)
        return bringup.wait()
    finally:
        if tmp is not None:
            tmp.cleanup()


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
