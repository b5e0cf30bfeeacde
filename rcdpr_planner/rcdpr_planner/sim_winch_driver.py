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
"""Simulated winch drivers: check the streamed cable set-points against kinematics and limits.

Subscribes to ``rcdpr/cable_states`` (JointState: position = cable length [m] or motor-side drum
angle [rad] (parameter ``joint_kind``), velocity, effort = tension [N]), ``rcdpr/platform_pose``,
``rcdpr/cable_trajectory`` (JointTrajectory, one per step and one per winch ramp of a pulley
move) and the latched ``rcdpr/exit_point_changes`` (``ExitPointMove``: the exit points in use
after the move are its ``configuration``'s).

* **Kinematics**: for every joint state it recomputes the cable lengths from the pose with the
  same stamp and the current exit points (:func:`rcdpr.constraints.statics.cable_geometry`,
  paper §2.1) and counts mismatches larger than ``tolerance``. While the platform rests (the
  pose equals the previous one) one cable may be longer than taut: the slack cable of a pulley
  move (:mod:`rcdpr.execution.pulley_move`); no cable may ever be shorter. Also tensions outside
  the robot's bounds (eq. 5).
* **Limits, at every controller tick** (:class:`rcdpr.execution.setpoint_check.SetpointChecker`):
  reported cable speeds, the mean speed and acceleration since the previous tick against the
  winch limits, non-finite set-points, and **jumps**: a step of any cable between consecutive
  set-points above ``v_max * tick + jump_tolerance`` (``tick`` = 1 / ``stream_rate``, or the
  median stamp interval), never restarted across a reconfiguration; every point of every
  JointTrajectory likewise. The limits default to the robot's
  (``rcdpr.execution.motion.MotionLimits.from_problem``: speed from the motor's nominal speed,
  gearbox and drum; acceleration its documented default), overridable by the parameters
  ``cable_speed_limit`` / ``cable_accel_limit``.
* Every violation is logged and published on ``rcdpr/setpoint_violations``
  (``diagnostic_msgs/DiagnosticStatus``, level ERROR, ``values``: kind, stamp); the executor
  reports their count and the first one in the task result.

Logs one line every ``report_period`` and at exit, read by the demo and the executor tests::

    winch stats: checked=N mismatches=M max_error_m=E tension_violations=T unmatched=U \
ticks=K speed_violations=S accel_violations=A nonfinite=F max_speed_mps=V max_accel_mps2=W \
trajectory_points=P trajectory_violations=Q jumps=J max_step_m=X
"""

from __future__ import annotations

import math
import sys
import threading

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
import numpy as np
from rcdpr.execution.motion import MotionLimits
from rcdpr.execution.setpoint_check import SetpointChecker
from rcdpr.model import load_problem
from rcdpr.rotations import quaternion_to_matrix
from rcdpr.constraints.statics import cable_geometry
from rcdpr.errors import ProblemError
from rcdpr_ros import topics as T
from rcdpr_ros.node import serve
from rcdpr_ros.parameters import declare
from rcdpr_msgs.msg import ExitPointMove
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory


def pose_rotation(o) -> np.ndarray:
    """Rotation matrix of a pose's orientation (rcdpr.rotations); all-NaN if it is invalid.

    An invalid quaternion (non-finite, near zero) must not stop the driver: its NaN matrix makes
    the kinematics check of the matching set-point count a mismatch instead.
    """
    try:
        return quaternion_to_matrix([o.x, o.y, o.z, o.w])
    except ProblemError:
        return np.full((3, 3), np.nan)


def kinematic_error(lengths, taut, at_rest: bool) -> float:
    """Largest deviation [m] of set-point ``lengths`` (m,) from the ``taut`` lengths (m,); at
    rest the one longest excess is exempt (a slack cable whose pulley moves), a cable shorter
    than taut never is.
    """
    d = np.asarray(lengths, float) - np.asarray(taut, float)
    if not np.isfinite(d).all():
        return math.inf
    if at_rest and d.size:
        d = np.delete(d, int(np.argmax(d))) if d.max() > 0 else d
    return float(np.max(np.abs(d), initial=0.0))


class SimWinchDriver(Node):
    """Checks every JointState against the inverse kinematics of the matching pose."""

    def __init__(self, **kwargs):
        super().__init__('rcdpr_sim_winch_driver', **kwargs)
        declare(self, 'robot_file', 'tubular-outer', 'bundled case name or problem YAML path '
                '(anchors, tension bounds, motor data) [-]')
        declare(self, 'tolerance', 1e-6, 'largest accepted cable length error [m]',
                range=(0.0, 1.0), read_only=False)
        declare(self, 'report_period', 2.0, 'period of the stats log line [s]',
                range=(0.01, 3600.0), read_only=False)
        declare(self, 'cable_speed_limit', 0.0, 'cable speed limit [m/s]; 0 = from the robot '
                'motor data (nominal speed, gearbox, drum)', range=(0.0, 1000.0))
        declare(self, 'cable_accel_limit', 0.0, 'cable acceleration limit [m/s^2]; 0 = the '
                'robot default of rcdpr.execution.motion', range=(0.0, 10000.0))
        declare(self, 'limit_tolerance', 1e-3, 'relative excess over a limit tolerated before '
                'a tick counts as a violation [-]', range=(0.0, 1.0), read_only=False)
        declare(self, 'stream_rate', 0.0, 'nominal rate of the set-point stream for the jump '
                'test [Hz]; 0 = the median interval of the stamps', range=(0.0, 100000.0))
        declare(self, 'jump_tolerance', 1e-3, 'set-point step tolerated above cable speed limit '
                'x tick [m]', range=(0.0, 10.0))
        declare(self, 'joint_kind', 'length', 'meaning of JointState.position: "length" (cable '
                'length [m]) or "drum_angle" (motor-side angle rho_R l / r_W [rad]) [-]',
                constraints='one of length, drum_angle')
        problem = load_problem(self.get_parameter('robot_file').value)
        self.anchors = np.asarray(problem.robot.anchors, dtype=float)
        self.tau_min = np.asarray(problem.robot.tension_min, dtype=float)
        self.tau_max = np.asarray(problem.robot.tension_max, dtype=float)
        self.m = self.anchors.shape[0]
        self.tol = float(self.get_parameter('tolerance').value)
        v_lim = float(self.get_parameter('cable_speed_limit').value) or None
        a_lim = float(self.get_parameter('cable_accel_limit').value) or None
        limits = MotionLimits.from_problem(problem, cable_speed=v_lim, cable_accel=a_lim)
        self.kind = str(self.get_parameter('joint_kind').value)
        if self.kind == 'length':
            self.joint_to_length = 1.0
        elif self.kind == 'drum_angle' and limits.drum_radius and limits.gearbox_ratio:
            self.joint_to_length = limits.drum_radius / limits.gearbox_ratio
        else:
            raise ValueError(f'joint_kind must be "length" or "drum_angle" (with motor data), '
                             f'got {self.kind!r}')
        rate = float(self.get_parameter('stream_rate').value)
        self.limits = SetpointChecker(limits.cable_speed, limits.cable_accel,
                                      float(self.get_parameter('limit_tolerance').value),
                                      tick=1.0 / rate if rate > 0 else None,
                                      jump_tolerance=float(
                                          self.get_parameter('jump_tolerance').value))
        self._reported = 0                     # violation events published so far
        self._lock = threading.Lock()
        self._exit_points = None
        self._previous = None
        self._last_pose = None                 # the previous pose: at rest when equal
        self._poses: dict = {}                 # stamp ns -> (position (3,), rotation (3, 3))
        self._pending: dict = {}               # stamp ns -> JointState waiting for its pose
        self._origin_ns = None                 # stamp of the first set-point [ns]
        self.checked = self.mismatches = self.tension_violations = self.unmatched = 0
        self.max_error = 0.0
        self.create_subscription(ExitPointMove, T.EXIT_POINT_CHANGES, self._on_request,
                                 T.LATCHED)
        self.pub_violations = self.create_publisher(DiagnosticStatus, T.SETPOINT_VIOLATIONS,
                                                    T.CHECKS)
        self._streams = [
            self.create_subscription(PoseStamped, T.PLATFORM_POSE, self._on_pose, T.CHECKS),
            self.create_subscription(JointState, T.CABLE_STATES, self._on_joints, T.CHECKS)]
        self.create_subscription(JointTrajectory, T.CABLE_TRAJECTORY, self._on_trajectory,
                                 T.CHECKS)
        self.create_timer(float(self.get_parameter('report_period').value), self.report)
        # Poses published before DDS matched our subscriptions are lost (volatile QoS): say
        # once when both streams have a matched publisher, so callers can wait for it.
        self._connected = False
        self._connect_timer = self.create_timer(0.05, self._check_connected)
        self.get_logger().info(
            f'sim winch driver ready ({self.m} cables, tolerance {self.tol:g} m, cable limits '
            f'{limits.cable_speed:.4g} m/s, {limits.cable_accel:.4g} m/s^2, joints: {self.kind})')

    def _check_connected(self):
        if all(sub.get_publisher_count() > 0 for sub in self._streams):
            self._connect_timer.cancel()
            self._connected = True
            self.get_logger().info('sim winch driver connected to the pose and cable streams')

    @staticmethod
    def _ns(header) -> int:
        return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)

    def _on_request(self, req: ExitPointMove):
        if len(req.configuration.exit_points) != self.m:
            self.get_logger().warn(f'exit-point move with {len(req.configuration.exit_points)} '
                                   f'exit points ignored ({self.m} cables)')
            return
        ep = np.zeros((self.m, 3))
        for e in req.configuration.exit_points:
            ep[int(e.cable)] = (e.position.x, e.position.y, e.position.z)
        with self._lock:
            # keep the previous configuration: set-points of the pay-out (at the old exit
            # point) may still be queued behind the request (topics are not ordered)
            self._previous = self._exit_points
            self._exit_points = ep

    def _on_pose(self, msg: PoseStamped):
        p, o = msg.pose.position, msg.pose.orientation
        key = self._ns(msg.header)
        with self._lock:
            self._poses[key] = (np.array([p.x, p.y, p.z]), pose_rotation(o))
            js = self._pending.pop(key, None)
        if js is not None:
            self._check(js)

    def _on_trajectory(self, msg: JointTrajectory):
        pts = msg.points
        t = [p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in pts]

        def rows(field):
            out = np.full((len(pts), self.m), np.nan)
            for i, p in enumerate(pts):
                v = getattr(p, field)
                if len(v) == self.m:
                    out[i] = np.asarray(v) * self.joint_to_length
                elif len(v):
                    out[i] = np.inf                    # wrong size: flagged as non-finite
            return out

        with self._lock:
            bad = self.limits.trajectory(t, rows('positions'), rows('velocities'),
                                         rows('accelerations'))
        if bad:
            self.get_logger().warn(f'{bad} of {len(pts)} trajectory points violate the cable '
                                   f'limits: {self.limits.stats.events[-1]}')

    def _on_joints(self, msg: JointState):
        key = self._ns(msg.header)
        with self._lock:
            # seconds since the first set-point, from integer ns: a float of epoch seconds
            # (~1.8e9 s) resolves only ~0.24 us, 2 % of the ~12 us interval before a winch
            # ramp's last sample, enough to fake an acceleration over the limit
            if self._origin_ns is None:
                self._origin_ns = key
            t = (key - self._origin_ns) * 1e-9
            ok = self.limits.tick(t, np.asarray(msg.position) * self.joint_to_length,
                                  np.asarray(msg.velocity) * self.joint_to_length,
                                  msg.effort)
            st = self.limits.stats
            events = list(st.recent)[-min(st.flagged - self._reported, len(st.recent)):] \
                if st.flagged > self._reported else []
            self._reported = st.flagged
        if not ok:
            self.get_logger().warn(f'set-point violation: {self.limits.stats.events[-1]}'
                                   if self.limits.stats.events else
                                   f'non-finite set-point at stamp {key}',
                                   throttle_duration_sec=1.0)
            for text in events or [f'non-finite set-point at stamp {key}']:
                self.pub_violations.publish(DiagnosticStatus(
                    level=DiagnosticStatus.ERROR, name=self.get_fully_qualified_name(),
                    message=text, hardware_id='cable_states',
                    values=[KeyValue(key='stamp_ns', value=str(key))]))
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
        lengths = np.asarray(msg.position) * self.joint_to_length
        with self._lock:
            rest = self._last_pose is not None and np.array_equal(self._last_pose[0], t) \
                and np.array_equal(self._last_pose[1], rot)
            self._last_pose = (t, rot)
        err = min(kinematic_error(lengths, cable_geometry(ep, t, rot, self.anchors).length, rest)
                  for ep in candidates)
        err = err if math.isfinite(err) else math.inf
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
        with self._lock:
            limits = self.limits.stats.line()
        self.get_logger().info(
            f'winch stats: checked={self.checked} mismatches={self.mismatches} '
            f'max_error_m={self.max_error:.3g} tension_violations={self.tension_violations} '
            f'unmatched={self.unmatched + len(self._pending)} {limits}')


def main(args=None):
    # one thread, as rclpy.spin; the last stats line at exit
    return serve(SimWinchDriver, 'sim_winch_driver', threads=1, finish=SimWinchDriver.report,
                 args=args)


if __name__ == '__main__':
    sys.exit(main())
