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

Before anything moves the plan is checked (robot id, layout, every set-point finite) and
time-parameterized (:mod:`rcdpr.execution.plan_layout`, :mod:`rcdpr.execution.motion`). Per
step ``k`` (protocol in docs/executor.md): the exit-point changes one cable at a time in the
statically safe order, the platform at rest (at a declared support, confirmed on
``rcdpr/confirm_support``, when no order keeps it up), each a winch pay-out, one
``ExitPointMove`` on ``rcdpr/exit_point_changes`` acknowledged on ``rcdpr/reconfiguration_done``
and a take-up; then the step's ``JointTrajectory``
(``trajectory_topic``) and the set-point stream at ``rate`` (``rcdpr/platform_pose``,
``rcdpr/cable_states``: position, velocity, effort = tension). Pause and cancel take effect at
the next stop of the platform. Every message is recorded into a rosbag2 bag per task.
"""

from __future__ import annotations

import threading
import time

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
import numpy as np
from rcdpr.app import execution as X
from rcdpr.errors import ProblemError
from rcdpr.execution import bag as B
from rcdpr.execution import plan_layout as PL
from rcdpr_msgs.action import ExecutePlan
from rcdpr_msgs.msg import ExitPointMove, ReconfigurationAck, ReconfigurationPlan
from rcdpr_planner.executor_io import declare_parameters, layout_from_msg, open_bag
from rcdpr_planner.executor_markers import ExecutorMarkers
from rcdpr_planner.executor_port import GoalPort
from rcdpr_planner.executor_record import TaskRecorder
from rcdpr_ros import errors, topics as T
from rcdpr_ros.node import serve
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

R, F = ExecutePlan.Result, ExecutePlan.Feedback
#: Error class -> ExecutePlan error code (the first match wins). The refusals (nothing moved)
#: come first, then what stops a running task.
ERROR_CODES = ((PL.WrongRobotError, R.WRONG_ROBOT),
               (PL.NonFiniteSetpointError, R.NON_FINITE_SETPOINT), (ProblemError, R.INVALID_PLAN),
               (X.AckTimeout, R.ACK_TIMEOUT), (X.ReconfigurationFailed, R.RECONFIGURATION_FAILED),
               (X.SupportTimeout, R.SUPPORT_TIMEOUT), (X.NoSupport, R.NO_SUPPORT))


class ExecutorNode(Node):
    """ExecutePlan action server, reconfiguration handshake, trajectory and set-points, bags."""

    def __init__(self, **kwargs):
        super().__init__('rcdpr_executor', **kwargs)
        cfg = declare_parameters(self)
        self.problem, self.frame_id, self.limits = cfg.problem, cfg.frame_id, cfg.limits
        self.joint_kind, self.joint_names = cfg.joint_kind, cfg.joint_names
        self._run_lock = threading.Lock()
        self.paused = threading.Event()
        self.tasks_done = 0
        self.violations: list = []               # winch drivers' reports during the task
        subs = MutuallyExclusiveCallbackGroup()
        pub = self.create_publisher
        # keyed by the bag's topic names (rcdpr.execution.bag.EXECUTOR_TOPICS holds their types)
        pubs = {B.TOPIC_PLAN: pub(ReconfigurationPlan, T.PLAN, T.LATCHED),
                B.TOPIC_REQUEST: pub(ExitPointMove, T.EXIT_POINT_CHANGES, T.LATCHED),
                B.TOPIC_TRAJECTORY: pub(JointTrajectory, cfg.trajectory_topic, T.LATCHED),
                B.TOPIC_POSE: pub(PoseStamped, T.PLATFORM_POSE, T.COMMANDS),
                B.TOPIC_JOINTS: pub(JointState, T.CABLE_STATES, T.COMMANDS)}
        self.pub_markers = pub(MarkerArray, T.MARKERS, T.LATCHED)
        self.sub_ack = self.create_subscription(
            ReconfigurationAck, T.RECONFIGURATION_DONE,
            lambda msg: self.tasks.on_ack(msg, self.get_clock().now().nanoseconds), T.ACKS,
            callback_group=subs)
        self.sub_violations = self.create_subscription(
            DiagnosticStatus, T.SETPOINT_VIOLATIONS, self._on_violation, T.COMMANDS,
            callback_group=subs)
        self.support_client = self.create_client(Trigger, T.CONFIRM_SUPPORT,
                                                 callback_group=ReentrantCallbackGroup())
        self.tasks = TaskRecorder(pubs, {B.TOPIC_ACK: self.sub_ack.topic_name,
                                         B.TOPIC_VIOLATIONS: self.sub_violations.topic_name})
        self.create_service(SetBool, T.PAUSE, self._on_pause, callback_group=subs)
        self.action = ActionServer(self, ExecutePlan, T.EXECUTE_PLAN, self._execute,
                                   goal_callback=self._on_goal,
                                   cancel_callback=lambda gh: CancelResponse.ACCEPT,
                                   callback_group=ReentrantCallbackGroup())
        self.markers = ExecutorMarkers(self, self.problem, self.frame_id)
        self.pub_markers.publish(MarkerArray(markers=self.markers.structure))
        lim = self.limits
        self.get_logger().info(
            f'executor ready: robot {self.problem.name} ({len(self.joint_names)} cables, id '
            f'{PL.robot_id(self.problem)[:12]}), rate {self.get_parameter("rate").value} Hz, '
            f'limits platform {lim.platform_speed:g} m/s {lim.platform_accel:g} m/s^2, cables '
            f'{lim.cable_speed:.3f} m/s {lim.cable_accel:g} m/s^2, joints {self.joint_kind} on '
            f'{pubs[B.TOPIC_TRAJECTORY].topic_name}')

    def _on_goal(self, req):
        ok = np.isfinite(req.rate) and req.rate >= 0
        return GoalResponse.ACCEPT if ok else GoalResponse.REJECT

    def _on_violation(self, msg: DiagnosticStatus):
        if self.tasks.record(B.TOPIC_VIOLATIONS, msg, self.get_clock().now().nanoseconds):
            self.violations.append(msg.message)

    def _on_pause(self, request, response):
        (self.paused.set if request.data else self.paused.clear)()
        response.success, response.message = True, 'paused' if request.data else 'resumed'
        return response

    def _execute(self, goal_handle):
        result, outcome, t0 = R(), 'aborted', time.monotonic()
        if not self._run_lock.acquire(blocking=False):
            result.error_code, result.error_msg = R.BUSY, 'another plan is being executed'
            goal_handle.abort()
            return result
        try:
            try:
                self._run(goal_handle, result)
                outcome = 'succeeded'
            except X.Canceled:
                result.error_code, result.error_msg = R.CANCELLED, 'cancelled by the client'
                outcome = 'canceled'
            except Exception as exc:  # noqa: BLE001 - execute_callback must never raise
                result.error_code = errors.error_code_of(exc, ERROR_CODES, R.UNKNOWN)
                result.error_msg = errors.error_message_of(exc)
                if errors.is_internal(exc):
                    self.get_logger().error(f'task failed: {exc!r}')
            if not self.context.ok():
                outcome, result.error_code = 'interrupted', R.UNKNOWN
                result.error_msg = 'the executor was shut down'
            result.run_time = time.monotonic() - t0
            bag = self.tasks.stop()
            result.setpoint_violations = len(self.violations)
            result.setpoint_report = self.violations[0] if self.violations else ''
            self.violations = []
            if bag is not None:
                bag.close(outcome if outcome != 'aborted' else f'aborted: {result.error_code}')
            self.tasks_done += 1
            if outcome != 'interrupted':
                self._log_done(outcome, result)
                {'succeeded': goal_handle.succeed, 'canceled': goal_handle.canceled}.get(
                    outcome, goal_handle.abort)()
            return result
        finally:
            self.paused.clear()
            self._run_lock.release()

    def _log_done(self, outcome, result):
        import psutil
        self.get_logger().info(
            f'task done: outcome={outcome} code={result.error_code} steps_done='
            f'{result.steps_done} last_point={result.last_point} run_time_s='
            f'{result.run_time:.2f} motion_time_s={result.motion_time:.2f} '
            f'reconfiguration_time_s={result.reconfiguration_time:.2f} setpoint_violations='
            f'{result.setpoint_violations} bag={result.bag_path} tasks={self.tasks_done} rss_mb='
            f'{psutil.Process().memory_info().rss / 2 ** 20:.1f} msg={result.error_msg!r}')

    def _run(self, goal_handle, result):
        plan, p = goal_handle.request.plan, self.get_parameter
        dt = 1.0 / float(goal_handle.request.rate or p('rate').value)
        supports = [(s.x, s.y, s.z) for s in goal_handle.request.supports]
        task = X.prepare_task(self.problem, plan.robot_id,
                              layout_from_msg(plan, len(self.joint_names)),
                              [s.configuration.index for s in plan.steps], self.limits, dt,
                              self.joint_kind, supports=supports,
                              pulley_speed=p('pulley_speed').value,
                              payout_slack=p('payout_slack').value)
        result.motion_time = task.motion.motion_time
        task_id = plan.task_id or f'task-{self.tasks_done}'
        bag = self._open_bag(task_id, plan, task.sequences) if p('record').value else None
        self.violations = []
        self.tasks.start(task_id, bag)
        if bag is not None:
            result.bag_path = str(bag.path.resolve())
            self.get_logger().info(f'recording bag {result.bag_path}')
        session = X.ExecutionSession(task, GoalPort(self, goal_handle, task_id),
                                     X.ExecutionSettings(p('ack_timeout').value,
                                                         p('flush_period').value,
                                                         p('marker_rate').value,
                                                         p('support_timeout').value))
        try:
            session.run()
        finally:
            result.steps_done, result.last_point = session.steps_done, session.last_point
            result.reconfiguration_time = session.reconfiguration_time

    def _open_bag(self, task_id: str, plan, sequences):
        pubs = self.tasks.pubs.values()
        topics = {p.topic_name: p.msg_type for p in pubs}
        topics[self.tasks.received[B.TOPIC_ACK]] = ReconfigurationAck
        topics[self.tasks.received[B.TOPIC_VIOLATIONS]] = DiagnosticStatus
        return open_bag(self.get_parameter('bag_dir').value, task_id, topics, PL.bag_custom_data(
            self.problem, task_id, plan.robot_id, plan.map_id, plan.objective, self.frame_id,
            self.limits, self.joint_kind, sequences), {p.topic_name: p.qos_profile for p in pubs})


def _close_bag(node):
    bag = node.tasks.stop()
    if bag is not None:
        bag.close('interrupted')


def main(args=None):
    return serve(ExecutorNode, 'executor_node', threads=4, finish=_close_bag, args=args)


if __name__ == '__main__':
    main()
