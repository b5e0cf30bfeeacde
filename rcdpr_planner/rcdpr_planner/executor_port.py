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
"""The executor node's :class:`rcdpr.app.execution.ExecutionPort` for one goal: set-points,
trajectories and change requests as messages (published and recorded into the task's bag),
acknowledgements from the node's subscription, feedback and cancel through the goal handle.
"""

from __future__ import annotations

import time

from rcdpr.app import execution as X
from rcdpr.execution import bag as B
from rcdpr_msgs.action import ExecutePlan
from rcdpr_msgs.msg import ReconfigurationAck
from rclpy.time import Time
from rcdpr_planner.executor_io import move_request, setpoint_msgs, trajectory_msg
from std_srvs.srv import Trigger

F = ExecutePlan.Feedback
STATES = {X.RECONFIGURING: F.STATE_RECONFIGURING, X.WAITING_ACK: F.STATE_WAITING_ACK,
          X.MOVING: F.STATE_MOVING, X.PAUSED: F.STATE_PAUSED,
          X.SUPPORTING: F.STATE_SUPPORTING}


class GoalPort:
    """The port of one ExecutePlan goal on executor ``node`` (task ``task_id``)."""

    def __init__(self, node, goal_handle, task_id: str):
        self.node, self.goal_handle, self.task_id = node, goal_handle, task_id
        self.plan = goal_handle.request.plan
        self.ack_topic = node.sub_ack.topic_name
        self.fb = F()
        self._positions: dict = {}             # step -> moves requested so far
        self._support = None                   # future of the pending support confirmation

    def now_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def _time(self, ns: int) -> Time:
        return Time(nanoseconds=int(ns), clock_type=self.node.get_clock().clock_type)

    monotonic = staticmethod(time.monotonic)
    sleep = staticmethod(time.sleep)

    def cancel_requested(self) -> bool:
        return self.goal_handle.is_cancel_requested

    def paused(self) -> bool:
        return self.node.paused.is_set()

    def publish_plan(self, stamp_ns: int) -> None:
        self.node.tasks.publish(B.TOPIC_PLAN, self.plan, stamp_ns)

    def request_change(self, step: int, change, stamp_ns: int) -> None:
        node = self.node
        i = self._positions.get(step, 0)
        self._positions[step] = i + (change is not None)
        req = move_request(self.plan, step, self.task_id, self._time(stamp_ns), node.frame_id,
                           change, i, len(self.plan.steps[step].changes))
        node.tasks.publish(B.TOPIC_REQUEST, req, stamp_ns)

    def request_support(self, step: int, where: str) -> None:
        node = self.node
        cli = node.support_client
        if not cli.service_is_ready():
            node.get_logger().warn(f'step {step}: no {cli.srv_name} service (a cell controller '
                                   f'or operator confirms that the platform is supported); '
                                   f'waiting for one')
        node.get_logger().info(f'step {step}: asking {cli.srv_name} to confirm that the '
                               f'platform is supported {where}')
        self._support = (step, None)

    def wait_support(self, step: int, timeout: float):
        cli = self.node.support_client
        _, fut = self._support
        if fut is None and cli.service_is_ready():
            fut = cli.call_async(Trigger.Request())
            self._support = (step, fut)
        end = time.monotonic() + timeout
        while time.monotonic() < end and not (fut is not None and fut.done()):
            time.sleep(min(0.01, max(timeout, 0.0)))
        if fut is None or not fut.done():
            return None
        res = fut.result()
        return None if res is None else X.Ack(bool(res.success), res.message)

    def wait_ack(self, step: int, cable: int, timeout: float):
        key = (step, ReconfigurationAck.WHOLE_STEP if cable == X.WHOLE_STEP else cable)
        msg = self.node.tasks.ack(key, timeout)
        return None if msg is None else X.Ack(bool(msg.success), msg.message)

    def publish_trajectory(self, stamp_ns: int, start_ns: int, times, q, v, a) -> None:
        node = self.node
        msg = trajectory_msg(self._time(start_ns), node.frame_id, node.joint_names, times, q, v,
                             a)
        node.tasks.publish(B.TOPIC_TRAJECTORY, msg, stamp_ns)

    def publish_setpoint(self, stamp_ns: int, position, quaternion, q, v, tension) -> None:
        node = self.node
        pose, js = setpoint_msgs(self._time(stamp_ns), node.frame_id, node.joint_names,
                                 position, quaternion, q, v, tension)
        node.tasks.publish(B.TOPIC_POSE, pose, stamp_ns, (B.TOPIC_JOINTS, js))

    def publish_markers(self, step, path, exit_points, position, rotation, configuration):
        node = self.node
        node.pub_markers.publish(node.markers.array(path, exit_points, step, position, rotation,
                                                    configuration))

    def feedback(self, step: int, path_index: int, state: str) -> None:
        self.fb.step, self.fb.path_index, self.fb.state = step, path_index, STATES[state]
        self.goal_handle.publish_feedback(self.fb)

    def flush(self) -> None:
        self.node.tasks.flush()

    def log(self, level: str, text: str) -> None:
        # one call site per severity: rclpy refuses a call site whose severity changes
        if level == 'warn':
            self.node.get_logger().warn(text)
        else:
            self.node.get_logger().info(text)
