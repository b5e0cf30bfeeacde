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
statically safe order (``rcdpr/exit_point_changes``, an ack per change on
``rcdpr/reconfiguration_done``), the platform at rest; then the step's ``JointTrajectory``
(``trajectory_topic``) and the set-point stream at ``rate`` (``rcdpr/platform_pose``,
``rcdpr/cable_states``: position, velocity, effort = tension). Pause and cancel take effect at
the next stop of the platform. Every message is recorded into a rosbag2 bag per task.
"""

from __future__ import annotations

import threading
import time

from geometry_msgs.msg import PoseStamped
import numpy as np
from rcdpr.app import execution as X
from rcdpr.errors import ProblemError, RcdprError
from rcdpr.execution import bag as B
from rcdpr.execution import plan_layout as PL
from rcdpr_msgs.action import ExecutePlan
from rcdpr_msgs.msg import ReconfigurationAck, ReconfigurationPlan
from rcdpr_planner.conversions import error_message_of
from rcdpr_planner.executor_io import declare_parameters, layout_from_msg, open_bag
from rcdpr_planner.executor_markers import ExecutorMarkers
from rcdpr_planner.executor_port import GoalPort
import rclpy
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

R, F = ExecutePlan.Result, ExecutePlan.Feedback
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
COMMANDS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
ACKS = QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE,
                  durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
#: Error class -> ExecutePlan error code (the first match wins). The refusals (nothing moved)
#: come first, then what stops a running task.
ERROR_CODES = ((PL.WrongRobotError, R.WRONG_ROBOT),
               (PL.NonFiniteSetpointError, R.NON_FINITE_SETPOINT), (ProblemError, R.INVALID_PLAN),
               (X.AckTimeout, R.ACK_TIMEOUT), (X.ReconfigurationFailed, R.RECONFIGURATION_FAILED))


class ExecutorNode(Node):
    """ExecutePlan action server, reconfiguration handshake, trajectory and set-points, bags."""

    def __init__(self, **kwargs):
        super().__init__('rcdpr_executor', **kwargs)
        cfg = declare_parameters(self)
        self.problem, self.frame_id, self.limits = cfg.problem, cfg.frame_id, cfg.limits
        self.joint_kind, self.joint_names = cfg.joint_kind, cfg.joint_names
        m, topic = len(self.joint_names), cfg.trajectory_topic
        self._lock, self._run_lock = threading.Lock(), threading.Lock()
        self.ack_cv = threading.Condition(self._lock)
        self.acks: dict = {}                       # (step, cable) -> ack of the running task
        self._task_id, self._recorder = None, None
        self.paused = threading.Event()
        self.tasks_done = 0
        subs = MutuallyExclusiveCallbackGroup()
        pub = self.create_publisher
        # keyed by the bag's topic names (rcdpr.execution.bag.EXECUTOR_TOPICS holds their types)
        self.pubs = {B.TOPIC_PLAN: pub(ReconfigurationPlan, 'rcdpr/plan', LATCHED),
                     B.TOPIC_REQUEST: pub(ReconfigurationPlan, 'rcdpr/exit_point_changes',
                                          LATCHED),
                     B.TOPIC_TRAJECTORY: pub(JointTrajectory, topic, LATCHED),
                     B.TOPIC_POSE: pub(PoseStamped, 'rcdpr/platform_pose', COMMANDS),
                     B.TOPIC_JOINTS: pub(JointState, 'rcdpr/cable_states', COMMANDS)}
        self.pub_markers = pub(MarkerArray, 'rcdpr/markers', LATCHED)
        self.sub_ack = self.create_subscription(ReconfigurationAck, 'rcdpr/reconfiguration_done',
                                                self._on_ack, ACKS, callback_group=subs)
        self.create_service(SetBool, 'rcdpr/pause', self._on_pause, callback_group=subs)
        self.action = ActionServer(self, ExecutePlan, 'rcdpr/execute_plan', self._execute,
                                   goal_callback=self._on_goal,
                                   cancel_callback=lambda gh: CancelResponse.ACCEPT,
                                   callback_group=ReentrantCallbackGroup())
        self.markers = ExecutorMarkers(self, self.problem, self.frame_id)
        self.pub_markers.publish(MarkerArray(markers=self.markers.structure))
        lim = self.limits
        self.get_logger().info(
            f'executor ready: robot {self.problem.name} ({m} cables, id '
            f'{PL.robot_id(self.problem)[:12]}), rate {self.get_parameter("rate").value} Hz, '
            f'limits platform {lim.platform_speed:g} m/s {lim.platform_accel:g} m/s^2, cables '
            f'{lim.cable_speed:.3f} m/s {lim.cable_accel:g} m/s^2, joints {self.joint_kind} on '
            f'{self.pubs[B.TOPIC_TRAJECTORY].topic_name}')

    # ------------------------------------------------------------------ callbacks
    def _on_goal(self, req):
        ok = np.isfinite(req.rate) and req.rate >= 0
        return GoalResponse.ACCEPT if ok else GoalResponse.REJECT

    def _on_pause(self, request, response):
        (self.paused.set if request.data else self.paused.clear)()
        response.success, response.message = True, 'paused' if request.data else 'resumed'
        return response

    def _on_ack(self, msg: ReconfigurationAck):
        with self._lock:
            if msg.task_id == self._task_id:
                self.acks.setdefault((int(msg.step), int(msg.cable)), msg)
                self._record(B.TOPIC_ACK, msg,
                             self.get_clock().now().nanoseconds)
                self.ack_cv.notify_all()

    def _record(self, key: str, msg, stamp_ns: int) -> None:
        """Append a message to the task's bag (caller holds ``self._lock``)."""
        if self._recorder is not None:
            topic = self.sub_ack.topic_name if key == B.TOPIC_ACK else \
                self.pubs[key].topic_name
            self._recorder.write(topic, stamp_ns, serialize_message(msg))

    def publish_recorded(self, key: str, msg, stamp_ns: int, *more) -> None:
        """Publish ``msg`` on ``key`` (and each ``(key, msg)`` of ``more``, same stamp) and record
        them, atomically with respect to the acks.
        """
        with self._lock:
            for k, m in ((key, msg),) + more:
                self.pubs[k].publish(m)
                self._record(k, m, stamp_ns)

    def flush_bag(self):
        with self._lock:
            if self._recorder is not None:
                self._recorder.flush()

    # ------------------------------------------------------------------ execution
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
            except RcdprError as exc:
                result.error_code = next((c for t, c in ERROR_CODES if isinstance(exc, t)),
                                         R.UNKNOWN)
                result.error_msg = error_message_of(exc)
            except Exception as exc:  # noqa: BLE001 - execute_callback must never raise
                result.error_code, result.error_msg = R.UNKNOWN, error_message_of(exc)
            if not self.context.ok():
                outcome, result.error_code = 'interrupted', R.UNKNOWN
                result.error_msg = 'the executor was shut down'
            result.run_time = time.monotonic() - t0
            with self._lock:
                rec, self._recorder, self._task_id, self.acks = self._recorder, None, None, {}
            if rec is not None:
                rec.close(outcome if outcome != 'aborted' else f'aborted: {result.error_code}')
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
            f'{result.run_time:.2f} motion_time_s='
            f'{result.motion_time:.2f} bag={result.bag_path} tasks={self.tasks_done} rss_mb='
            f'{psutil.Process().memory_info().rss / 2 ** 20:.1f} msg={result.error_msg!r}')

    def _run(self, goal_handle, result):
        plan = goal_handle.request.plan
        dt = 1.0 / float(goal_handle.request.rate or self.get_parameter('rate').value)
        task = X.prepare_task(self.problem, plan.robot_id,
                              layout_from_msg(plan, len(self.joint_names)),
                              [s.configuration.index for s in plan.steps], self.limits, dt,
                              self.joint_kind)
        result.motion_time = task.motion.motion_time
        task_id = plan.task_id or f'task-{self.tasks_done}'
        with self._lock:
            self._task_id, self.acks = task_id, {}
            self._recorder = self._open_bag(task_id, plan, task.sequences)
            if self._recorder is not None:
                result.bag_path = str(self._recorder.path.resolve())
                self.get_logger().info(f'recording bag {result.bag_path}')
        p = self.get_parameter
        session = X.ExecutionSession(task, GoalPort(self, goal_handle, task_id),
                                     X.ExecutionSettings(p('ack_timeout').value,
                                                         p('flush_period').value,
                                                         p('marker_rate').value))
        try:
            session.run()
        finally:
            result.steps_done, result.last_point = session.steps_done, session.last_point

    def _open_bag(self, task_id: str, plan, sequences):
        if not self.get_parameter('record').value:
            return None
        topics = {p.topic_name: p.msg_type for p in self.pubs.values()}
        topics[self.sub_ack.topic_name] = ReconfigurationAck
        return open_bag(self.get_parameter('bag_dir').value, task_id, topics, PL.bag_custom_data(
            self.problem, task_id, plan.robot_id, plan.map_id, plan.objective, self.frame_id,
            self.limits, self.joint_kind, sequences),
            {p.topic_name: p.qos_profile for p in self.pubs.values()})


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
