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
"""Demo cell controller: plan a task with the planner node, execute it, print a summary.

    cell_controller --case tubular-outer --objective mu1 --rate 200 --out out/demo

1. calls ``rcdpr/plan_reconfiguration`` (rcdpr_msgs/PlanReconfiguration) with the case name;
2. sends the plan to the executor (``rcdpr/execute_plan``, rcdpr_msgs/ExecutePlan), printing
   progress from the feedback: one line as each step starts, naming its reconfiguration
   (configuration before -> after, how many cables move), then the changes of state and one
   line a second;
3. prints and writes (``<out>/summary.json``, ``<out>/plan.json``/``.yaml``) a summary:
   reconfigurations, exit-point changes, the five costs, planning time, outcome, motion and
   reconfiguration time, set-point violations the winch drivers reported, bag path.

It declares the cell's supports in the goal (``--support x,y,z``, repeatable: fixtures;
``--supports-along-path dx,dy,dz``: one at every path point offset by that vector, e.g. the
floor under the path, ``0,0,-h``, or an overhead rail the platform is hooked to) and serves
``rcdpr/confirm_support`` (std_srvs/Trigger): it confirms when the last platform pose streamed
on ``rcdpr/platform_pose`` is within 1 mm of a declared support, and declines otherwise.

Exit status 0 when the task succeeded, 1 otherwise. Ctrl-C cancels the running goal.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from rcdpr.model import bundled_cases
from rcdpr.planning.costs import REPORTED_COSTS
from rcdpr.planning.settings import DEFAULTS, PLANNERS
import rclpy
from rclpy.action import ActionClient
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.utilities import remove_ros_args
from rcdpr_msgs.action import ExecutePlan
from rcdpr_msgs.srv import PlanReconfiguration
from rcdpr_ros import topics as T

STATES = {0: 'reconfiguring', 1: 'waiting for ack', 2: 'moving', 3: 'paused', 4: 'supporting'}
#: The states of the pulley moves within a reconfiguration (they alternate once per cable).
MOVE_STATES = (ExecutePlan.Feedback.STATE_RECONFIGURING, ExecutePlan.Feedback.STATE_WAITING_ACK)


def step_line(plan, k: int, path_index: int) -> str:
    """The line that starts step ``k`` of ``plan`` (a ReconfigurationPlan): the reconfiguration
    into it (configuration before -> after, how many cables move), if any.
    """
    steps = plan.steps
    head = f'step {k}/{len(steps) - 1} point {path_index}/{len(plan.path_poses) - 1}'
    if k >= len(steps):
        return head
    after = steps[k].configuration.index
    cables = len({c.cable for c in steps[k].changes})
    if not cables:
        return f'{head}: configuration {after}, no reconfiguration'
    done = sum(1 for s in steps[:k + 1] if s.changes)
    before = f'configuration {steps[k - 1].configuration.index} -> ' if k else 'into configuration '
    return (f'{head}: reconfiguration {done}/{plan.n_reconfigurations}, {before}{after}, '
            f'{cables} cable{"s" if cables != 1 else ""} move{"" if cables != 1 else "s"}')


class ProgressLog:
    """Lines for the executor's feedback: one when a step starts (its reconfiguration), one
    per change of state other than the pulley moves' (moving, paused, supporting), and one a
    second (``period``) while nothing else was said.
    """

    def __init__(self, plan, period: float = 1.0):
        self.plan, self.period = plan, period
        self.step = self.state = None          # of the last feedback
        self.t = -math.inf                     # when the last line was said

    def __call__(self, step: int, path_index: int, state: int, now: float):
        """The line to log for this feedback (``now``: a monotonic time [s]), or None."""
        new_step, new_state = step != self.step, state != self.state
        self.step, self.state = step, state
        if new_step:
            line = step_line(self.plan, step, path_index)
        elif (new_state and state not in MOVE_STATES) or now - self.t > self.period:
            line = (f'step {step}/{len(self.plan.steps) - 1} point {path_index}/'
                    f'{len(self.plan.path_poses) - 1}: {STATES.get(state, state)}')
        else:
            return None
        self.t = now
        return line


def _parse(argv):
    ap = argparse.ArgumentParser(prog='cell_controller', description=__doc__.split('\n')[0])
    ap.add_argument('--case', default='tubular-outer', help='bundled case or problem YAML')
    d = DEFAULTS
    ap.add_argument('--objective', default=d.objective,
                    help=f'mu1..mu5, lex:mu1,muX, weighted:... (default {d.objective})')
    ap.add_argument('--planner', default=d.planner, choices=PLANNERS)
    ap.add_argument('--h1', type=int, default=d.h1,
                    help=f'Step VII min cluster size [points] (default {d.h1})')
    ap.add_argument('--h2', type=float, default=d.h2,
                    help=f'Step VII min feasible fraction, eq. 13 [-] (default {d.h2})')
    ap.add_argument('--task-id', default='demo')
    ap.add_argument('--rate', type=float, default=0.0, help='streaming rate [Hz] (0 = default)')
    ap.add_argument('--plan-timeout', type=float, default=1800.0,
                    help='max wait for the plan, map computation included [s]')
    ap.add_argument('--out', default='', help='directory for summary.json and plan files')
    ap.add_argument('--budget', type=int, default=-1,
                    help='at most this many --budget-kind units (default -1 = none)')
    ap.add_argument('--budget-kind', default='', help='changes | reconfigurations (default '
                    f'{d.budget_kind})')
    ap.add_argument('--namespace', default='', help='namespace of the rcdpr nodes (as '
                    'given to `rcdpr bringup --namespace`); names below are relative to it')
    ap.add_argument('--plan-service', default=T.PLAN_RECONFIGURATION)
    ap.add_argument('--execute-action', default=T.EXECUTE_PLAN)
    ap.add_argument('--support', action='append', default=[], metavar='X,Y,Z',
                    help='a support position of the platform CoM in the base frame [m] '
                    '(a parking fixture); repeatable')
    ap.add_argument('--supports-along-path', default='', metavar='DX,DY,DZ',
                    help='a support at every path point offset by this vector [m] (the floor '
                    'under the path: 0,0,-h)')
    return ap.parse_args(argv)


def _supports(texts):
    out = []
    for t in texts:
        try:
            x, y, z = (float(v) for v in t.split(','))
        except ValueError:
            raise RuntimeError(f'--support {t!r}: expected X,Y,Z in metres') from None
        out.append((x, y, z))
    return out


class SupportDesk:
    """Serves rcdpr/confirm_support: the platform is at a declared support (within 1 mm)."""

    def __init__(self, node, supports, pose_topic=T.PLATFORM_POSE):
        from geometry_msgs.msg import PoseStamped
        from std_srvs.srv import Trigger

        self.supports, self.last, self.answers = supports, None, []
        node.create_subscription(PoseStamped, pose_topic, self._on_pose, T.COMMANDS)
        node.create_service(Trigger, T.CONFIRM_SUPPORT, self._on_request)
        self.log = node.get_logger()

    def _on_pose(self, msg):
        p = msg.pose.position
        self.last = (p.x, p.y, p.z)

    def _on_request(self, request, response):
        near = [s for s in self.supports if self.last is not None
                and math.dist(s, self.last) <= 1e-3]
        response.success = bool(near)
        response.message = (f'platform resting on the support at {near[0]}' if near else
                            f'the platform at {self.last} is at none of the declared supports '
                            f'{self.supports}')
        self.answers.append(response.success)
        self.log.info(f'support confirmation: {response.success} ({response.message})')
        return response


def _wait(node, future, timeout):
    deadline = time.monotonic() + timeout
    while not future.done() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    return future.done()


def run(node, a) -> dict:
    log = node.get_logger()
    summary = {'case': a.case, 'task_id': a.task_id, 'objective': a.objective}
    cli = node.create_client(PlanReconfiguration, a.plan_service)
    if not cli.wait_for_service(timeout_sec=60.0):
        raise RuntimeError(f'planner service {a.plan_service!r} not available')
    req = PlanReconfiguration.Request(map_id='', task_id=a.task_id, objective=a.objective,
                                      planner=a.planner, budget=a.budget,
                                      budget_kind=a.budget_kind, h1=a.h1, h2=a.h2)
    # a file named from here (relative to this directory) is sent by its absolute path: the
    # planner resolves relative names inside its data_dirs
    case = a.case if a.case in bundled_cases() or not Path(a.case).is_file() else \
        str(Path(a.case).resolve())
    req.problem.case_name = case
    req.timeout.sec = int(a.plan_timeout)
    log.info(f'requesting a plan for {a.case} ({a.objective}, {a.planner} planner)')
    t0 = time.monotonic()
    fut = cli.call_async(req)
    if not _wait(node, fut, a.plan_timeout + 30.0):
        raise RuntimeError(f'no plan within {a.plan_timeout:g} s')
    resp = fut.result()
    summary['planning_wall_s'] = round(time.monotonic() - t0, 3)
    if resp.error_code != 0:
        summary.update(outcome='planning failed', error_code=int(resp.error_code),
                       error_msg=resp.error_msg)
        return summary
    plan = resp.plan
    changes = [len(s.changes) for s in plan.steps]
    summary.update(
        map_id=plan.map_id, map_from_cache=bool(resp.map_from_cache),
        planning_time_s=resp.planning_time.sec + resp.planning_time.nanosec * 1e-9,
        n_points=len(plan.path_poses), n_steps=len(plan.steps),
        n_reconfigurations=int(plan.n_reconfigurations), exit_point_changes=int(sum(changes)),
        changes_per_step=changes, configurations=[int(s.configuration.index)
                                                  for s in plan.steps],
        costs={k: (None if not math.isfinite(getattr(plan, k)) else float(getattr(plan, k)))
               for k, *_ in REPORTED_COSTS})
    log.info(f'plan: {len(plan.steps)} steps, {plan.n_reconfigurations} reconfigurations, '
             f'{sum(changes)} exit-point changes')
    if a.out:
        _write_plan(plan, Path(a.out), log)

    supports = _supports(a.support)
    if a.supports_along_path:
        (dx, dy, dz), = _supports([a.supports_along_path])
        supports += [(p.position.x + dx, p.position.y + dy, p.position.z + dz)
                     for p in plan.path_poses]
    desk = SupportDesk(node, supports)
    summary['supports_declared'] = len(supports)
    act = ActionClient(node, ExecutePlan, a.execute_action)
    if not act.wait_for_server(timeout_sec=60.0):
        raise RuntimeError(f'executor action {a.execute_action!r} not available')
    progress = ProgressLog(plan)

    def on_feedback(msg):
        f = msg.feedback
        line = progress(f.step, f.path_index, f.state, time.monotonic())
        if line is not None:
            log.info(line)

    t1 = time.monotonic()
    from geometry_msgs.msg import Point
    goal = ExecutePlan.Goal(plan=plan, rate=float(a.rate),
                            supports=[Point(x=x, y=y, z=z) for x, y, z in desk.supports])
    gf = act.send_goal_async(goal, feedback_callback=on_feedback)
    if not _wait(node, gf, 30.0) or not gf.result().accepted:
        raise RuntimeError('the executor rejected the goal')
    gh = gf.result()
    rf = gh.get_result_async()
    try:
        while not rf.done():
            rclpy.spin_once(node, timeout_sec=0.1)
    except KeyboardInterrupt:
        log.warn('interrupted: cancelling the task')
        cf = gh.cancel_goal_async()
        _wait(node, cf, 2.0)                 # a Ctrl-C in a terminal stops the executor too
        _wait(node, rf, 3.0)
        raise
    res = rf.result().result
    summary.update(
        outcome={4: 'succeeded', 5: 'canceled', 6: 'aborted'}.get(rf.result().status, 'unknown'),
        error_code=int(res.error_code), error_msg=res.error_msg,
        steps_done=int(res.steps_done), last_point=int(res.last_point), bag_path=res.bag_path,
        run_time_s=round(res.run_time, 3), motion_time_s=round(res.motion_time, 3),
        reconfiguration_time_s=round(res.reconfiguration_time, 3),
        support_confirmations=desk.answers, setpoint_violations=int(res.setpoint_violations),
        setpoint_report=res.setpoint_report,
        execution_wall_s=round(time.monotonic() - t1, 3))
    return summary


def _write_plan(plan_msg, out: Path, log):
    try:
        from rcdpr.io.plan_io import write_plan
        from rcdpr_planner.conversions import plan_from_msg
        out.mkdir(parents=True, exist_ok=True)
        paths = write_plan(plan_from_msg(plan_msg), out, stem='plan')
        log.info(f'plan written to {paths["json"]}')
    except Exception as exc:  # noqa: BLE001 - the plan files are a convenience
        log.warn(f'could not write the plan files: {exc}')


def print_summary(s: dict) -> None:
    costs = s.get('costs') or {}
    lines = [
        '=' * 72, f'cell controller summary: task {s.get("task_id")} on {s.get("case")}',
        f'  outcome               : {s.get("outcome")}'
        + (f' (code {s.get("error_code")}: {s.get("error_msg")})' if s.get('error_code') else ''),
        f'  map                   : {s.get("map_id", "-")} (from cache: '
        f'{s.get("map_from_cache", "-")})',
        f'  planning              : {s.get("planning_time_s", float("nan")):.2f} s '
        f'(wall {s.get("planning_wall_s", float("nan")):.2f} s)',
        f'  path points / steps   : {s.get("n_points", "-")} / {s.get("n_steps", "-")}',
        f'  reconfigurations      : {s.get("n_reconfigurations", "-")}',
        f'  exit-point changes    : {s.get("exit_point_changes", "-")} '
        f'{s.get("changes_per_step", "")}',
        f'  configurations        : {s.get("configurations", "-")}',
        '  costs                 : ' + ', '.join(
            f'{k}={v:.4g}' if v is not None else f'{k}=-' for k, v in costs.items()),
        f'  executed              : {s.get("steps_done", "-")} steps, last point '
        f'{s.get("last_point", "-")} in {s.get("execution_wall_s", float("nan")):.2f} s',
        f'  run time              : {s.get("run_time_s", float("nan")):.1f} s: motion '
        f'{s.get("motion_time_s", float("nan")):.1f} s (planned), reconfigurations '
        f'{s.get("reconfiguration_time_s", float("nan")):.1f} s (ramps, pulley travel, acks, '
        f'support detours)',
        f'  set-point violations  : {s.get("setpoint_violations", "-")} (winch drivers)'
        + (f': {s["setpoint_report"]}' if s.get('setpoint_report') else ''),
        f'  bag                   : {s.get("bag_path", "-")}', '=' * 72]
    print('\n'.join(lines), flush=True)


def main(args=None):
    argv = remove_ros_args(sys.argv if args is None else args)[1:]
    a = _parse(argv)
    # no rclpy signal handler: Ctrl-C must raise KeyboardInterrupt here so that the running
    # goal is cancelled before the context goes down
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = Node('rcdpr_cell_controller', namespace=a.namespace)
    code = 1
    try:
        summary = run(node, a)
        print_summary(summary)
        if a.out:
            out = Path(a.out)
            out.mkdir(parents=True, exist_ok=True)
            (out / 'summary.json').write_text(json.dumps(summary, indent=1))
        code = 0 if summary.get('outcome') == 'succeeded' else 1
    except (KeyboardInterrupt, ExternalShutdownException):
        print('cell_controller: interrupted', file=sys.stderr)
        code = 130
    except RuntimeError as exc:
        print(f'cell_controller: error: {exc}', file=sys.stderr)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
