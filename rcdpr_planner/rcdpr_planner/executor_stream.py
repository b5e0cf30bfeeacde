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
"""Running one step of a plan on the executor node: its exit-point changes one at a time with
their acks, its JointTrajectory, the set-points at their times, and pause / cancel at the
platform's stops (docs/executor.md, "The reconfiguration handshake", "Motion, cancel, pause").
"""

from __future__ import annotations

import time

import numpy as np
from rcdpr.execution import bag as B
from rcdpr_msgs.action import ExecutePlan
from rcdpr_msgs.msg import ReconfigurationAck
from rclpy.duration import Duration
from rclpy.time import Time
from rcdpr_planner.executor_io import change_request, setpoint_msgs, trajectory_msg

R, F = ExecutePlan.Result, ExecutePlan.Feedback
#: A trajectory is published this long [s] before its first point is due (its header stamp),
#: so the controllers have it in time; the set-point stream starts then too.
LEAD = 0.005


class Canceled(Exception):
    """The client cancelled the goal (raised at a stop of the platform)."""


class Abort(Exception):
    """Stop the task with an ExecutePlan error code."""

    def __init__(self, code: int, msg: str):
        super().__init__(msg)
        self.code = code


class StepRunner:
    """Runs steps for an executor node (its publishers, bag, acks, parameters, pause flag)."""

    def __init__(self, node):
        self.node = node

    def _trajectory(self, k: int, sp, j0: int, stamp) -> None:
        """Publish at ``stamp`` step ``k``'s JointTrajectory from sample ``j0`` on, starting
        ``LEAD`` later (none left: a stop, effective at once).
        """
        node, s = self.node, sp.samples
        t0 = s.time[j0] if j0 < len(s) else 0.0
        start = stamp + Duration(seconds=LEAD) if j0 < len(s) else stamp
        msg = trajectory_msg(start, node.frame_id, node.joint_names, s.time[j0:] - t0,
                             *(x[j0:] for x in s.joints(node.joint_kind)))
        node.publish_recorded(B.TOPIC_TRAJECTORY, msg, stamp.nanoseconds)

    def _hold(self, goal_handle, k, sp, j, fb) -> float:
        """At a stop (sample ``j``): honour cancel and pause; returns the time held [s]."""
        node = self.node
        if not (goal_handle.is_cancel_requested or node.paused.is_set()):
            return 0.0
        t0 = time.monotonic()
        self._trajectory(k, sp, len(sp.samples), node.get_clock().now())  # controllers hold
        fb.state = F.STATE_PAUSED
        goal_handle.publish_feedback(fb)
        while node.paused.is_set() and not goal_handle.is_cancel_requested:
            time.sleep(0.02)
        if goal_handle.is_cancel_requested:
            raise Canceled()
        fb.state = F.STATE_MOVING
        self._trajectory(k, sp, j, node.get_clock().now())                # the rest of the step
        return time.monotonic() - t0 + LEAD

    def stream(self, goal_handle, k: int, sp, lay, fb, result) -> None:
        """Stream step ``k``'s set-points at their times; hold only where the platform rests.

        ``sp``: the step's :class:`rcdpr.execution.plan_layout.StepSetpoints`; ``lay``: the
        plan's layout; ``fb`` / ``result``: the goal's feedback and result, updated.
        """
        node, s = self.node, sp.samples
        q, v, _ = s.joints(node.joint_kind)
        quat, rest = lay.quaternions[s.path_index], np.all(s.velocity == 0, axis=1)
        if goal_handle.is_cancel_requested:
            raise Canceled()
        # a set-point's stamp is the time it is due (the trajectory time from the step's start,
        # plus any hold), not when Python got round to publishing it
        t0 = node.get_clock().now()
        self._trajectory(k, sp, 0, t0)
        fb.state, start = F.STATE_MOVING, time.monotonic() + LEAD - s.time[0]
        ros_start = t0.nanoseconds * 1e-9 + LEAD - s.time[0]             # [s], ROS clock
        flush_p = node.get_parameter('flush_period').value
        marker_p = node.get_parameter('marker_rate').value
        config = goal_handle.request.plan.steps[k].configuration.index
        last_flush = last_marker = time.monotonic()
        for j in range(len(s)):
            delay = start + s.time[j] - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            now = Time(nanoseconds=int(round((ros_start + s.time[j]) * 1e9)),
                       clock_type=t0.clock_type)
            pose, js = setpoint_msgs(now, node.frame_id, node.joint_names, s.position[j],
                                     quat[j], q[j], v[j], sp.tensions[j])
            node.publish_recorded(B.TOPIC_POSE, pose, now.nanoseconds,
                                  (B.TOPIC_JOINTS, js))
            if j == 0 or s.path_index[j] != fb.path_index or j == len(s) - 1:
                fb.path_index = result.last_point = int(s.path_index[j])
                goal_handle.publish_feedback(fb)
            t = time.monotonic()
            if marker_p > 0 and t - last_marker >= 1.0 / marker_p:
                node.pub_markers.publish(node.markers.array(
                    lay.positions, s.exit_points[j], k, s.position[j], s.rotation[j], config))
                last_marker = t
            if t - last_flush >= flush_p:
                node.flush_bag()
                last_flush = t
            if rest[j]:                                # at rest: pause / cancel take effect
                held = self._hold(goal_handle, k, sp, j, fb)
                start, ros_start = start + held, ros_start + held

    def request_change(self, goal_handle, plan, task_id, k, cable, frm, to, after, fb):
        """Publish one exit-point change (cable -1: the whole step) and wait for its ack."""
        node = self.node
        now = node.get_clock().now()
        req = change_request(plan, k, task_id, now, node.frame_id,
                             None if cable < 0 else (cable, frm, to, after))
        node.publish_recorded(B.TOPIC_REQUEST, req, now.nanoseconds)
        what = f'cable {cable}' if cable >= 0 else 'configuration'
        node.get_logger().info(f'step {k}: requested {what} (configuration '
                               f'{plan.steps[k].configuration.index})')
        fb.state = F.STATE_WAITING_ACK
        goal_handle.publish_feedback(fb)
        deadline = time.monotonic() + node.get_parameter('ack_timeout').value
        key = (k, cable if cable >= 0 else ReconfigurationAck.WHOLE_STEP)
        with node.ack_cv:
            while key not in node.acks:
                if goal_handle.is_cancel_requested:
                    raise Canceled()
                if time.monotonic() >= deadline:
                    raise Abort(R.ACK_TIMEOUT, f'step {k}: no acknowledgement of the {what} '
                                f'change on {node.sub_ack.topic_name} within '
                                f'{node.get_parameter("ack_timeout").value:g} s; nothing moved')
                node.ack_cv.wait(0.05)
            ack = node.acks[key]
        if not ack.success:
            raise Abort(R.RECONFIGURATION_FAILED, f'step {k}: the pulley controllers reported a '
                        f'failure ({what}): {ack.message or "(no reason given)"}')
