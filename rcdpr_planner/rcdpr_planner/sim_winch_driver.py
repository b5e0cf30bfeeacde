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
"""Simulated winch drivers: check the streamed cable lengths against the kinematics.

Subscribes to ``rcdpr/cable_states`` (JointState: position = cable length [m], effort =
tension [N]), ``rcdpr/platform_pose`` and the latched ``rcdpr/exit_point_changes`` (the exit
points in use are those of the request's last step). For every joint state it recomputes the
cable lengths from the pose with the same stamp and the current exit points
(:func:`rcdpr.constraints.statics.cable_geometry`, paper §2.1) and counts mismatches larger than
``tolerance``; also tensions outside the robot's bounds (eq. 5). Logs a line
``winch stats: checked=N mismatches=M ...`` every ``report_period`` and at exit.
"""

from __future__ import annotations

import threading

from geometry_msgs.msg import PoseStamped
import numpy as np
from rcdpr.model import load_problem
from rcdpr.constraints.statics import cable_geometry
from rcdpr_msgs.msg import ReconfigurationPlan
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)
COMMANDS = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)


def quat_to_matrix(x, y, z, w) -> np.ndarray:
    """Rotation matrix of a unit quaternion (identity for the zero quaternion)."""
    q = np.array([x, y, z, w], dtype=float)
    n = np.linalg.norm(q)
    x, y, z, w = (q / n) if n > 0 else (0.0, 0.0, 0.0, 1.0)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


class SimWinchDriver(Node):
    """Checks every JointState against the inverse kinematics of the matching pose."""

    def __init__(self):
        super().__init__('rcdpr_sim_winch_driver')
        self.declare_parameter('robot', 'tubular-outer', ParameterDescriptor(
            description='bundled case name or problem YAML path (platform anchors)',
            read_only=True))
        self.declare_parameter('tolerance', 1e-6, ParameterDescriptor(
            description='largest accepted cable length error [m]',
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1.0)]))
        self.declare_parameter('report_period', 2.0, ParameterDescriptor(
            description='period of the stats log line [s]',
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=3600.0)]))
        problem = load_problem(self.get_parameter('robot').value)
        self.anchors = np.asarray(problem.robot.anchors, dtype=float)
        self.tau_min = np.asarray(problem.robot.tension_min, dtype=float)
        self.tau_max = np.asarray(problem.robot.tension_max, dtype=float)
        self.m = self.anchors.shape[0]
        self.tol = float(self.get_parameter('tolerance').value)
        self._lock = threading.Lock()
        self._exit_points = None
        self._previous = None
        self._poses: dict = {}                 # stamp ns -> (position (3,), rotation (3, 3))
        self._pending: dict = {}               # stamp ns -> JointState waiting for its pose
        self.checked = self.mismatches = self.tension_violations = self.unmatched = 0
        self.max_error = 0.0
        self.create_subscription(ReconfigurationPlan, 'rcdpr/exit_point_changes',
                                 self._on_request, LATCHED)
        self._streams = [
            self.create_subscription(PoseStamped, 'rcdpr/platform_pose', self._on_pose, COMMANDS),
            self.create_subscription(JointState, 'rcdpr/cable_states', self._on_joints, COMMANDS)]
        self.create_timer(float(self.get_parameter('report_period').value), self.report)
        # Poses published before DDS matched our subscriptions are lost (volatile QoS): say
        # once when both streams have a matched publisher, so callers can wait for it.
        self._connected = False
        self._connect_timer = self.create_timer(0.05, self._check_connected)
        self.get_logger().info(f'sim winch driver ready ({self.m} cables, tolerance '
                               f'{self.tol:g} m)')

    def _check_connected(self):
        if all(sub.get_publisher_count() > 0 for sub in self._streams):
            self._connect_timer.cancel()
            self._connected = True
            self.get_logger().info('sim winch driver connected to the pose and cable streams')

    @staticmethod
    def _ns(header) -> int:
        return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)

    def _on_request(self, req: ReconfigurationPlan):
        if not req.steps:
            return
        ep = np.zeros((self.m, 3))
        for e in req.steps[-1].configuration.exit_points:
            ep[int(e.cable) - 1] = (e.position.x, e.position.y, e.position.z)
        with self._lock:
            # keep the previous configuration: poses of the last step may still be queued
            # behind the new request (two topics are not ordered with respect to each other)
            self._previous = self._exit_points
            self._exit_points = ep

    def _on_pose(self, msg: PoseStamped):
        p, o = msg.pose.position, msg.pose.orientation
        key = self._ns(msg.header)
        with self._lock:
            self._poses[key] = (np.array([p.x, p.y, p.z]), quat_to_matrix(o.x, o.y, o.z, o.w))
            js = self._pending.pop(key, None)
        if js is not None:
            self._check(js)

    def _on_joints(self, msg: JointState):
        key = self._ns(msg.header)
        with self._lock:
            if key not in self._poses:
                self._pending[key] = msg          # pose not arrived yet (other topic)
                return
        self._check(msg)

    def _check(self, msg: JointState):
        key = self._ns(msg.header)
        with self._lock:
            t, rot = self._poses.pop(key)
            candidates = [e for e in (self._exit_points, self._previous) if e is not None]
            # bound the bookkeeping: drop poses / joint states older than this one (lost peers)
            for k in [k for k in self._poses if k < key]:
                del self._poses[k]
            for k in [k for k in self._pending if k < key]:
                del self._pending[k]
                self.unmatched += 1
        if not candidates or len(msg.position) != self.m:
            self.unmatched += 1
            return
        err = min(float(np.max(np.abs(np.asarray(msg.position)
                                      - cable_geometry(ep, t, rot, self.anchors).length)))
                  for ep in candidates)
        tau = np.asarray(msg.effort, dtype=float)
        self.checked += 1
        self.max_error = max(self.max_error, err)
        if err > self.tol:
            self.mismatches += 1
            self.get_logger().warn(f'cable length mismatch {err:.3g} m at stamp {key}',
                                   throttle_duration_sec=1.0)
        if tau.shape == (self.m,) and (np.any(tau < self.tau_min - 1e-6)
                                       or np.any(tau > self.tau_max + 1e-6)
                                       or not np.isfinite(tau).all()):
            self.tension_violations += 1

    def report(self):
        self.get_logger().info(
            f'winch stats: checked={self.checked} mismatches={self.mismatches} '
            f'max_error_m={self.max_error:.3g} tension_violations={self.tension_violations} '
            f'unmatched={self.unmatched + len(self._pending)}')


def main(args=None):
    rclpy.init(args=args)
    node = None
    try:
        node = SimWinchDriver()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.report()
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
