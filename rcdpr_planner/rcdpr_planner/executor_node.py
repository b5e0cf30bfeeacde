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
"""Executor node: runs a reconfiguration plan on the cell (ExecutePlan action).

Per step ``k`` of the plan (see docs/executor.md for the protocol):

1. publish the reconfiguration request on ``rcdpr/exit_point_changes`` (reliable,
   transient-local, depth 1: a pulley driver that starts late still gets it) and wait for a
   ``ReconfigurationAck`` with this task id and ``step == k`` on ``rcdpr/reconfiguration_done``
   (timeout ``ack_timeout`` -> abort ``ACK_TIMEOUT``; ``success == false`` -> abort
   ``RECONFIGURATION_FAILED``; nothing is streamed after an abort);
2. stream the step's path points at ``rate``: ``rcdpr/platform_pose`` (PoseStamped) and
   ``rcdpr/cable_states`` (JointState ``cable_1..cable_m``, position = length [m], effort =
   min-norm tension [N], from :mod:`rcdpr.execution.trajectory`), both with the same stamp.

Cancel (action cancel) and pause/resume (``rcdpr/pause``, std_srvs/SetBool) are honoured
between path points. Everything published is recorded into a rosbag2 bag (MCAP) per task with
:class:`rcdpr.execution.bag.BagRecorder`, flushed after every step and every ``flush_period``.
RViz markers on ``rcdpr/markers``.
"""

from __future__ import annotations

import itertools
import threading
import time
from datetime import datetime, timezone
from pathlib import Path

from geometry_msgs.msg import Point, PoseStamped
import numpy as np
from rcdpr.execution.bag import BagRecorder
from rcdpr.errors import ProblemError, RcdprError
from rcdpr.model import load_problem
from rcdpr.execution.trajectory import cable_states
from rcdpr_msgs.action import ExecutePlan
from rcdpr_planner.conversions import (configuration_from_msg, poses_from_msgs,
                                       rotations_from_quaternions)
from rcdpr_msgs.msg import ReconfigurationAck, ReconfigurationPlan
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
import rclpy
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA
from std_srvs.srv import SetBool
from visualization_msgs.msg import Marker, MarkerArray

R = ExecutePlan.Result
F = ExecutePlan.Feedback

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)
COMMANDS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
ACKS = QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE,
                  durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)


class _Abort(Exception):
    """Stop the task with an ExecutePlan error code."""

    def __init__(self, code: int, msg: str):
        super().__init__(msg)
        self.code = code


class _Canceled(Exception):
    """The client cancelled the goal."""


# ----------------------------------------------------------------- message <-> arrays
def plan_arrays(plan: ReconfigurationPlan, m: int) -> dict:
    """Validate a plan message and lay it out per path point (conversions does the parsing).

    Returns ``positions (n, 3)``, ``quaternions (n, 4)``, ``rotations (n, 3, 3)``,
    ``step (n,)``, ``exit_points (n, m, 3)`` and ``step_exit_points (n_steps, m, 3)``.

    Raises
    ------
    ProblemError
        Empty plan, steps not covering the path in order, wrong number of exit points,
        non-finite values, mismatched parallel arrays.
    """
    n = len(plan.path_poses)
    if n == 0:
        raise ProblemError('plan.path_poses', 'is empty')
    if not plan.steps:
        raise ProblemError('plan.steps', 'is empty')
    if len(plan.point_configuration) not in (0, n):
        raise ProblemError('plan.point_configuration',
                           f'has {len(plan.point_configuration)} entries, path_poses {n}')
    pos, quat = poses_from_msgs(plan.path_poses)
    if not (np.isfinite(pos).all() and np.isfinite(quat).all()):
        raise ProblemError('plan.path_poses', 'contains non-finite values')
    step = np.full(n, -1, dtype=np.intp)
    sep = np.zeros((len(plan.steps), m, 3))
    expected = 0
    for k, s in enumerate(plan.steps):
        f, la = int(s.first_point), int(s.last_point)
        if f != expected or la < f or la >= n:
            raise ProblemError(f'plan.steps[{k}]', f'covers points {f}..{la}; steps must cover '
                               f'0..{n - 1} in order without gaps (expected first = {expected})')
        eps = s.configuration.exit_points
        cables = sorted(int(e.cable) for e in eps)
        if cables != list(range(1, m + 1)):
            raise ProblemError(f'plan.steps[{k}].configuration.exit_points',
                               f'cables {cables}; the robot has cables 1..{m}')
        sep[k] = configuration_from_msg(s.configuration)[2]
        step[f:la + 1] = k
        expected = la + 1
    if expected != n:
        raise ProblemError('plan.steps', f'cover points 0..{expected - 1} of {n}')
    if not np.isfinite(sep).all():
        raise ProblemError('plan.steps', 'exit points contain non-finite values')
    return {'positions': pos, 'quaternions': quat,
            'rotations': rotations_from_quaternions(quat),
            'step': step, 'exit_points': sep[step], 'step_exit_points': sep}


def _point(p) -> Point:
    return Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def _quat_from_z(d: np.ndarray):
    """Quaternion (x, y, z, w) rotating +z onto the direction ``d``."""
    d = d / max(np.linalg.norm(d), 1e-12)
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, d))
    if c < -1 + 1e-9:
        return (1.0, 0.0, 0.0, 0.0)
    ax = np.cross(z, d)
    w = 1.0 + c
    q = np.array([ax[0], ax[1], ax[2], w])
    q /= np.linalg.norm(q)
    return tuple(float(v) for v in q)


class ExecutorNode(Node):
    """ExecutePlan action server, reconfiguration handshake, pose/joint streaming, bags."""

    def __init__(self):
        super().__init__('rcdpr_executor')
        d = self.declare_parameter
        d('robot', 'tubular-outer', ParameterDescriptor(
            description='robot: bundled case name or problem YAML path (anchors, tension '
                        'bounds, mass, environment for the markers)', read_only=True))
        d('frame_id', 'base', ParameterDescriptor(
            description='frame id of the base frame F_b in poses and markers', read_only=True))
        d('rate', 20.0, ParameterDescriptor(
            description='default pose streaming rate [Hz] (a goal may override it)',
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=10000.0)]))
        d('ack_timeout', 10.0, ParameterDescriptor(
            description='time to wait for the pulley controllers acknowledgement [s]; on '
                        'expiry the goal aborts with ACK_TIMEOUT and nothing moves',
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=3600.0)]))
        d('bag_dir', 'bags', ParameterDescriptor(
            description='directory receiving one rosbag2 bag (MCAP) per executed task'))
        d('record', True, ParameterDescriptor(description='record a bag of every task'))
        d('flush_period', 1.0, ParameterDescriptor(
            description='flush the bag to disk at least this often while moving [s]',
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=3600.0)]))
        d('marker_rate', 5.0, ParameterDescriptor(
            description='maximum rate of RViz marker updates while moving [Hz]',
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1000.0)]))

        gp = self.get_parameter
        self.problem = load_problem(gp('robot').value)
        self.m = int(self.problem.robot.n_cables)
        self.frame_id = gp('frame_id').value
        self.cable_names = [f'cable_{i + 1}' for i in range(self.m)]

        self._lock = threading.Lock()               # guards the fields below
        self._run_lock = threading.Lock()           # one task at a time
        self._ack_cv = threading.Condition(self._lock)
        self._acks: dict = {}                       # step -> ReconfigurationAck of the task
        self._task_id: str | None = None
        self._recorder: BagRecorder | None = None
        self._paused = threading.Event()
        self.tasks_done = 0

        cb = ReentrantCallbackGroup()
        subs = MutuallyExclusiveCallbackGroup()
        self.pub_request = self.create_publisher(ReconfigurationPlan, 'rcdpr/exit_point_changes',
                                                 LATCHED)
        self.pub_plan = self.create_publisher(ReconfigurationPlan, 'rcdpr/plan', LATCHED)
        self.pub_pose = self.create_publisher(PoseStamped, 'rcdpr/platform_pose', COMMANDS)
        self.pub_joints = self.create_publisher(JointState, 'rcdpr/cable_states', COMMANDS)
        self.pub_markers = self.create_publisher(MarkerArray, 'rcdpr/markers', LATCHED)
        self.sub_ack = self.create_subscription(ReconfigurationAck, 'rcdpr/reconfiguration_done',
                                                self._on_ack, ACKS, callback_group=subs)
        self.srv_pause = self.create_service(SetBool, 'rcdpr/pause', self._on_pause,
                                             callback_group=subs)
        self.action = ActionServer(self, ExecutePlan, 'rcdpr/execute_plan',
                                   execute_callback=self._execute,
                                   goal_callback=self._on_goal,
                                   cancel_callback=self._on_cancel,
                                   callback_group=cb)
        self.topics = {
            '/rcdpr/plan': self.pub_plan.topic_name,
            '/rcdpr/exit_point_changes': self.pub_request.topic_name,
            '/rcdpr/reconfiguration_done': self.sub_ack.topic_name,
            '/rcdpr/platform_pose': self.pub_pose.topic_name,
            '/rcdpr/cable_states': self.pub_joints.topic_name,
        }
        self._structure = self._structure_markers()
        self.pub_markers.publish(MarkerArray(markers=self._structure))
        self.get_logger().info(f'executor ready: robot {self.problem.name} ({self.m} cables), '
                               f'rate {gp("rate").value} Hz, ack_timeout '
                               f'{gp("ack_timeout").value} s, bags in {gp("bag_dir").value}')

    # ------------------------------------------------------------------ callbacks
    def _on_goal(self, goal_request):
        # Shape checks happen in execute (so the client gets INVALID_PLAN with a reason);
        # only a non-finite rate is rejected outright.
        if not np.isfinite(goal_request.rate) or goal_request.rate < 0:
            self.get_logger().warn(f'rejecting goal: rate {goal_request.rate}')
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _on_cancel(self, goal_handle):
        self.get_logger().info('cancel requested')
        return CancelResponse.ACCEPT

    def _on_pause(self, request, response):
        if request.data:
            self._paused.set()
        else:
            self._paused.clear()
        response.success = True
        response.message = 'paused' if request.data else 'resumed'
        self.get_logger().info(response.message)
        return response

    def _on_ack(self, msg: ReconfigurationAck):
        with self._lock:
            if msg.task_id != self._task_id:
                self.get_logger().debug(f'ignoring ack of task {msg.task_id!r}')
                return
            if int(msg.step) not in self._acks:
                self._acks[int(msg.step)] = msg
            self._record('/rcdpr/reconfiguration_done', msg, self.get_clock().now().nanoseconds)
            self._ack_cv.notify_all()

    # ------------------------------------------------------------------ recording
    def _record(self, key: str, msg, stamp_ns: int) -> None:
        """Append a message to the task's bag (caller holds ``self._lock``)."""
        if self._recorder is not None:
            self._recorder.write(self.topics[key], stamp_ns, serialize_message(msg))

    def _open_bag(self, task_id: str, plan: ReconfigurationPlan):
        if not self.get_parameter('record').value:
            return None
        root = Path(self.get_parameter('bag_dir').value)
        stamp = datetime.now(timezone.utc).strftime('%Y%m%dT%H%M%S_%fZ')
        safe = ''.join(c if c.isalnum() or c in '-_.' else '_' for c in task_id) or 'task'
        path = root / f'{safe}_{stamp}'
        types = {self.topics[k]: t for k, t in {
            '/rcdpr/plan': 'rcdpr_msgs/msg/ReconfigurationPlan',
            '/rcdpr/exit_point_changes': 'rcdpr_msgs/msg/ReconfigurationPlan',
            '/rcdpr/reconfiguration_done': 'rcdpr_msgs/msg/ReconfigurationAck',
            '/rcdpr/platform_pose': 'geometry_msgs/msg/PoseStamped',
            '/rcdpr/cable_states': 'sensor_msgs/msg/JointState'}.items()}
        return BagRecorder(path, types, custom_data={
            'rcdpr.task_id': task_id, 'rcdpr.robot': self.problem.name,
            'rcdpr.map_id': plan.map_id, 'rcdpr.objective': plan.objective,
            'rcdpr.frame_id': self.frame_id})

    # ------------------------------------------------------------------ execution
    def _execute(self, goal_handle):
        result = R()
        if not self._run_lock.acquire(blocking=False):
            result.error_code = R.BUSY
            result.error_msg = 'another plan is being executed; one task at a time'
            goal_handle.abort()
            return result
        outcome = 'aborted'
        try:
            try:
                self._run(goal_handle, result)
                outcome = 'succeeded'
            except _Canceled:
                result.error_code = R.CANCELLED
                result.error_msg = 'cancelled by the client'
                outcome = 'canceled'
            except _Abort as exc:
                result.error_code, result.error_msg = exc.code, str(exc)
            except ProblemError as exc:
                result.error_code, result.error_msg = R.INVALID_PLAN, str(exc)
            except RcdprError as exc:
                result.error_code, result.error_msg = R.UNKNOWN, str(exc)
            except Exception as exc:  # noqa: BLE001 - execute_callback must never raise
                result.error_code, result.error_msg = R.UNKNOWN, f'{type(exc).__name__}: {exc}'
                if self.context.ok():
                    self.get_logger().error(f'unexpected failure: {exc!r}')
            if not self.context.ok():                # shut down (SIGINT/SIGTERM) mid-task
                outcome = 'interrupted'
                result.error_code, result.error_msg = R.UNKNOWN, 'the executor was shut down'
            with self._lock:
                rec, self._recorder = self._recorder, None
                self._task_id = None
                self._acks = {}
            if rec is not None:
                try:
                    rec.close(outcome if outcome != 'aborted' else
                              f'aborted: {result.error_code}')
                except Exception as exc:  # noqa: BLE001
                    self.get_logger().error(f'closing bag {rec.path} failed: {exc!r}')
            self.tasks_done += 1
            if outcome == 'interrupted':
                return result                        # no goal transition without a context
            self._log_done(outcome, result)
            try:
                if outcome == 'succeeded':
                    goal_handle.succeed()
                elif outcome == 'canceled':
                    goal_handle.canceled()
                else:
                    goal_handle.abort()
            except Exception as exc:  # noqa: BLE001 - e.g. the context went down meanwhile
                self.get_logger().warn(f'could not report the goal state: {exc!r}')
            return result
        finally:
            self._paused.clear()
            self._run_lock.release()

    def _log_done(self, outcome, result):
        try:
            import psutil
            rss = psutil.Process().memory_info().rss / 2 ** 20
        except Exception:  # noqa: BLE001 - psutil is optional
            rss = float('nan')
        self.get_logger().info(
            f'task done: outcome={outcome} code={result.error_code} steps_done='
            f'{result.steps_done} last_point={result.last_point} bag={result.bag_path} '
            f'tasks={self.tasks_done} rss_mb={rss:.1f} msg={result.error_msg!r}')

    def _run(self, goal_handle, result):
        plan = goal_handle.request.plan
        rate = goal_handle.request.rate or self.get_parameter('rate').value
        period = 1.0 / float(rate)
        timeout = float(self.get_parameter('ack_timeout').value)
        flush_period = float(self.get_parameter('flush_period').value)
        mrate = float(self.get_parameter('marker_rate').value)
        arr = plan_arrays(plan, self.m)                      # ProblemError -> INVALID_PLAN
        states = cable_states(self.problem, arr['exit_points'], arr['positions'],
                              arr['rotations'])
        task_id = plan.task_id or f'task-{self.tasks_done}'
        with self._lock:
            self._task_id = task_id
            self._acks = {}
            self._recorder = self._open_bag(task_id, plan)
            if self._recorder is not None:
                result.bag_path = str(self._recorder.path.resolve())
                self.get_logger().info(f'recording bag {result.bag_path}')
            now = self.get_clock().now()
            self.pub_plan.publish(plan)
            self._record('/rcdpr/plan', plan, now.nanoseconds)
        self._publish_markers(arr, 0, arr['positions'][0], arr['rotations'][0],
                              plan.steps[0].configuration.index)
        fb = F()
        last_flush = time.monotonic()
        last_marker = 0.0
        for k, step in enumerate(plan.steps):
            # ---- reconfiguration handshake
            fb.step, fb.path_index, fb.state = k, int(step.first_point), F.STATE_RECONFIGURING
            goal_handle.publish_feedback(fb)
            req = ReconfigurationPlan()
            req.header.stamp = self.get_clock().now().to_msg()
            req.header.frame_id = self.frame_id
            req.task_id, req.map_id = task_id, plan.map_id
            req.objective, req.planner = plan.objective, plan.planner
            req.steps = list(plan.steps[:k + 1])
            req.n_reconfigurations = k
            with self._lock:
                self.pub_request.publish(req)
                self._record('/rcdpr/exit_point_changes', req,
                             rclpy.time.Time.from_msg(req.header.stamp).nanoseconds)
            self.get_logger().info(f'step {k}: requested {len(step.changes)} exit-point '
                                   f'changes (configuration {step.configuration.index})')
            fb.state = F.STATE_WAITING_ACK
            goal_handle.publish_feedback(fb)
            ack = self._wait_ack(goal_handle, k, timeout)
            if not ack.success:
                raise _Abort(R.RECONFIGURATION_FAILED, f'step {k}: the pulley controllers '
                             f'reported a failure: {ack.message or "(no reason given)"}')
            with self._lock:
                if self._recorder is not None:
                    self._recorder.flush()
            # ---- motion
            fb.state = F.STATE_MOVING
            t_next = time.monotonic()
            for i in range(int(step.first_point), int(step.last_point) + 1):
                if goal_handle.is_cancel_requested:
                    raise _Canceled()
                if self._paused.is_set():
                    fb.state, fb.path_index = F.STATE_PAUSED, i
                    goal_handle.publish_feedback(fb)
                    while self._paused.is_set():
                        if goal_handle.is_cancel_requested:
                            raise _Canceled()
                        time.sleep(0.02)
                    fb.state = F.STATE_MOVING
                    t_next = time.monotonic()
                self._stream_point(arr, states, i)
                result.last_point = i
                fb.path_index = i
                goal_handle.publish_feedback(fb)
                now_m = time.monotonic()
                if mrate > 0 and now_m - last_marker >= 1.0 / mrate:
                    self._publish_markers(arr, k, arr['positions'][i], arr['rotations'][i],
                                          step.configuration.index)
                    last_marker = now_m
                if now_m - last_flush >= flush_period:
                    with self._lock:
                        if self._recorder is not None:
                            self._recorder.flush()
                    last_flush = now_m
                t_next += period
                delay = t_next - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                else:
                    t_next = time.monotonic()
            result.steps_done = k + 1
            with self._lock:
                if self._recorder is not None:
                    self._recorder.flush()
            last_flush = time.monotonic()
        self._publish_markers(arr, len(plan.steps) - 1, arr['positions'][-1],
                              arr['rotations'][-1], plan.steps[-1].configuration.index)

    def _wait_ack(self, goal_handle, k: int, timeout: float) -> ReconfigurationAck:
        deadline = time.monotonic() + timeout
        with self._ack_cv:
            while k not in self._acks:
                if goal_handle.is_cancel_requested:
                    raise _Canceled()
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise _Abort(R.ACK_TIMEOUT, f'step {k}: no acknowledgement from the pulley '
                                 f'controllers on {self.sub_ack.topic_name} within '
                                 f'{timeout:g} s; nothing was moved after the timeout')
                self._ack_cv.wait(min(remaining, 0.05))
            return self._acks[k]

    def _stream_point(self, arr, states, i: int) -> None:
        stamp = self.get_clock().now()
        sm = stamp.to_msg()
        pose = PoseStamped()
        pose.header.stamp, pose.header.frame_id = sm, self.frame_id
        p, q = arr['positions'][i], arr['quaternions'][i]
        pose.pose.position = _point(p)
        if np.linalg.norm(q) == 0:
            q = (0.0, 0.0, 0.0, 1.0)
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = (float(v) for v in q)
        js = JointState()
        js.header.stamp, js.header.frame_id = sm, self.frame_id
        js.name = self.cable_names
        js.position = [float(v) for v in states.lengths[i]]
        js.effort = [float(v) for v in states.tensions[i]]
        with self._lock:
            self.pub_pose.publish(pose)
            self.pub_joints.publish(js)
            self._record('/rcdpr/platform_pose', pose, stamp.nanoseconds)
            self._record('/rcdpr/cable_states', js, stamp.nanoseconds)

    # ------------------------------------------------------------------ markers
    def _marker(self, ns: str, mid: int, mtype: int, rgba, scale) -> Marker:
        mk = Marker()
        mk.header.frame_id = self.frame_id
        mk.header.stamp = self.get_clock().now().to_msg()
        mk.ns, mk.id, mk.type, mk.action = ns, mid, mtype, Marker.ADD
        mk.pose.orientation.w = 1.0
        mk.scale.x, mk.scale.y, mk.scale.z = (float(s) for s in scale)
        mk.color = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
        return mk

    def _structure_markers(self) -> list:
        """Environment objects (capsules/cylinders as cylinders, spheres, boxes)."""
        env = self.problem.environment
        out = []
        yellow = (0.95, 0.8, 0.1, 0.9)
        k = 0
        for p0, p1, r in itertools.chain(zip(*env.capsules()), zip(*env.cylinders())):
            mk = self._marker('structure', k, Marker.CYLINDER, yellow,
                              (2 * r, 2 * r, float(np.linalg.norm(p1 - p0))))
            mk.pose.position = _point((p0 + p1) / 2)
            o = mk.pose.orientation
            o.x, o.y, o.z, o.w = _quat_from_z(p1 - p0)
            out.append(mk)
            k += 1
        for c, r in zip(*env.spheres()):
            mk = self._marker('structure', k, Marker.SPHERE, yellow, (2 * r,) * 3)
            mk.pose.position = _point(c)
            out.append(mk)
            k += 1
        from scipy.spatial.transform import Rotation
        for c, rot, h in zip(*env.boxes()):
            mk = self._marker('structure', k, Marker.CUBE, yellow, 2 * h)
            mk.pose.position = _point(c)
            o = mk.pose.orientation
            o.x, o.y, o.z, o.w = (float(v) for v in Rotation.from_matrix(rot).as_quat())
            out.append(mk)
            k += 1
        return out

    def _publish_markers(self, arr, k: int, position, rotation, config_index: int) -> None:
        ep = arr['step_exit_points'][k]                               # (m, 3)
        b = position[:, None] + rotation @ np.asarray(self.problem.robot.anchors).T  # (3, m)
        path = self._marker('path', 0, Marker.LINE_STRIP, (0.2, 0.4, 1.0, 1.0), (0.01, 0, 0))
        path.points = [_point(p) for p in arr['positions']]
        exits = self._marker('exit_points', 0, Marker.SPHERE_LIST, (1.0, 0.2, 0.2, 1.0),
                             (0.08, 0.08, 0.08))
        exits.points = [_point(p) for p in ep]
        cables = self._marker('cables', 0, Marker.LINE_LIST, (0.1, 0.1, 0.1, 1.0), (0.01, 0, 0))
        cables.points = [q for i in range(self.m) for q in (_point(ep[i]), _point(b[:, i]))]
        plat = self._marker('platform', 0, Marker.LINE_STRIP, (0.0, 0.6, 0.0, 1.0),
                            (0.02, 0, 0))
        plat.points = [_point(b[:, i]) for i in list(range(self.m)) + [0]]
        text = self._marker('configuration', 0, Marker.TEXT_VIEW_FACING, (1, 1, 1, 1),
                            (0, 0, 0.2))
        text.pose.position = _point(np.asarray(ep).max(axis=0) + [0.0, 0.0, 0.3])
        text.text = f'step {k}: configuration {config_index}'
        self.pub_markers.publish(MarkerArray(markers=self._structure + [
            path, exits, cables, plat, text]))


def main(args=None):
    rclpy.init(args=args)
    node = None
    try:
        node = ExecutorNode()
        executor = MultiThreadedExecutor(num_threads=4)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            with node._lock:
                rec, node._recorder = node._recorder, None
            if rec is not None:
                rec.close('interrupted')
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
