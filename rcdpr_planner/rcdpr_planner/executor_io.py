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
"""The executor node's parameters and messages (kept out of the node: it only sequences them).

* :func:`declare_parameters`: every parameter with its descriptor (description with unit, type,
  range; the default is the declared value), validated into :class:`ExecutorSettings`;
* :func:`layout_from_msg`: a plan message validated and laid out (rcdpr.execution.plan_layout);
* :func:`open_bag`: the task's bag with every topic's type;
* message builders: the set-points of one sample (PoseStamped + JointState with the same
  stamp), a ``JointTrajectory``, the ``ExitPointMove`` of one pulley move.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from datetime import datetime, timezone

from geometry_msgs.msg import PoseStamped
from rcdpr.errors import ProblemError
from rcdpr.execution import plan_layout as PL
from rcdpr.execution import pulley_move as PM
from rcdpr.execution.bag import BagRecorder
from rcdpr.execution.motion import MotionLimits
from rcdpr.model import load_problem
from rcdpr.model.files import file_stem, output_file
from rcdpr_ros import topics as T
from rcdpr_ros.parameters import declare
from rcdpr_msgs.msg import ExitPointMove, ReconfigurationAck
from rcdpr_planner.conversions import point_to_msg, poses_from_msgs
from rclpy.duration import Duration
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

JOINT_KINDS = ('length', 'drum_angle')
#: range of the limit overrides; 0 = derive from the robot's motor data / the documented default
LIMIT_RANGE = (0.0, 1000.0)


@dataclass(frozen=True)
class ExecutorSettings:
    """The read-only parameters, resolved: problem, frame, joints, limits, trajectory topic."""

    problem: object
    frame_id: str
    joint_kind: str
    joint_names: list
    trajectory_topic: str
    limits: MotionLimits


def declare_parameters(node) -> ExecutorSettings:
    """Declare every executor parameter on ``node``; ProblemError naming a bad one."""
    problem = load_problem(declare(node, 'robot_file', 'tubular-outer', 'bundled case name or '
                                   'problem YAML path: anchors, tension bounds, motor data, '
                                   'environment [-]'))
    m = int(problem.robot.n_cables)
    frame_id = declare(node, 'frame_id', 'base', 'frame id of the base frame F_b [-]')
    declare(node, 'rate', 100.0, 'default set-point (controller) rate [Hz]; a goal may '
            'override it', range=(0.1, 10000.0), read_only=False)
    declare(node, 'ack_timeout', 10.0, 'wait for each acknowledgement of the pulley '
            'controllers [s]; on expiry the goal aborts (ACK_TIMEOUT)', range=(0.01, 3600.0),
            read_only=False)
    declare(node, 'support_timeout', 60.0, 'wait for the confirmation that the platform is '
            'supported (rcdpr/confirm_support) [s]; on expiry the goal aborts (SUPPORT_TIMEOUT)',
            range=(0.01, 3600.0), read_only=False)
    declare(node, 'pulley_speed', PM.DEFAULT_PULLEY_SPEED, 'pulley travel speed along its '
            'sliding bar, for the expected duration of a move [m/s]', range=(1e-4, 100.0),
            read_only=False)
    declare(node, 'payout_slack', PM.DEFAULT_PAYOUT_SLACK, 'cable paid out beyond the longer '
            'taut length before a pulley moves [m]', range=(0.0, 10.0), read_only=False)
    declare(node, 'bag_dir', 'bags', 'directory of the per-task rosbag2 bags [-]')
    declare(node, 'record', True, 'record a bag of every task [-]')
    declare(node, 'flush_period', 1.0, 'flush the bag at least this often while moving [s]',
            range=(0.01, 3600.0))
    declare(node, 'marker_rate', 5.0, 'maximum rate of RViz marker updates while moving [Hz]',
            range=(0.0, 1000.0))
    kind = declare(node, 'joint_kind', 'length', 'joint values of the trajectory and the '
                   'set-points: length = cable length [m]; drum_angle = winch input shaft '
                   'angle gearbox_ratio * length / drum radius [rad], positive paying out [-]',
                   constraints='length or drum_angle')
    names = declare(node, 'joint_names', [f'cable_{i}' for i in range(m)],
                    f'joint names of the {m} winches, in cable order 0..m-1 [-]')
    topic = declare(node, 'trajectory_topic', T.CABLE_TRAJECTORY, 'topic of the per-step '
                    'trajectory_msgs/JointTrajectory, e.g. a joint_trajectory_controller\'s '
                    '<controller>/joint_trajectory [-]')
    over = {k: declare(node, k, 0.0, f'{text}; 0 = {dflt}', range=LIMIT_RANGE) or None
            for k, text, dflt in (
                ('platform_speed', 'platform speed limit [m/s]', '0.5 (painting / blasting)'),
                ('platform_accel', 'platform acceleration limit [m/s^2]', '1.0'),
                ('cable_speed', 'cable speed limit [m/s]', 'motor nominal speed / gearbox * '
                 'pi * drum diameter'),
                ('cable_accel', 'cable acceleration limit [m/s^2]', '2.0 (see '
                 'rcdpr.execution.motion.DEFAULT_CABLE_ACCEL)'))}
    if kind not in JOINT_KINDS:
        raise ProblemError('joint_kind', f'must be one of {JOINT_KINDS}, got {kind!r}')
    if len(names) != m:
        raise ProblemError('joint_names', f'{len(names)} names for {m} cables')
    limits = MotionLimits.from_problem(problem, **over)
    if kind == 'drum_angle' and limits.drum_radius is None:
        raise ProblemError('joint_kind', 'drum_angle needs robot.motor (drum, gearbox)')
    return ExecutorSettings(problem=problem, frame_id=frame_id, joint_kind=kind,
                            joint_names=list(names), trajectory_topic=topic, limits=limits)


def setpoint_msgs(stamp, frame_id, names, position, quaternion, q, v, tension):
    """PoseStamped and JointState (position, velocity, effort = tension [N]) of one sample."""
    pose = PoseStamped()
    pose.header.stamp, pose.header.frame_id = stamp.to_msg(), frame_id
    pose.pose.position = point_to_msg(position)
    o = pose.pose.orientation
    o.x, o.y, o.z, o.w = (float(x) for x in quaternion)
    js = JointState(name=names, position=q.tolist(), velocity=v.tolist(),
                    effort=tension.tolist())
    js.header = pose.header
    return pose, js


def trajectory_msg(stamp, frame_id, names, times, q, v, a) -> JointTrajectory:
    """JointTrajectory starting at ``stamp``; ``times`` [s] from its first point (none = stop)."""
    msg = JointTrajectory(joint_names=names)
    msg.header.stamp, msg.header.frame_id = stamp.to_msg(), frame_id
    msg.points = [JointTrajectoryPoint(positions=qi.tolist(), velocities=vi.tolist(),
                                       accelerations=ai.tolist(),
                                       time_from_start=Duration(seconds=float(t)).to_msg())
                  for t, qi, vi, ai in zip(times, q, v, a)]
    return msg


def move_request(plan, k: int, task_id: str, stamp, frame_id, change=None, position=0,
                 n_moves=0) -> ExitPointMove:
    """The ``ExitPointMove`` of one pulley move of step ``k`` (``change``: an
    :class:`rcdpr.app.execution.Change` with its move), the ``position``-th of ``n_moves``;
    None: a request without a move (``position = NO_CHANGE``: confirm step ``k``'s
    configuration). ``configuration`` carries the exit points in use after the move.
    """
    req = ExitPointMove(task_id=task_id, step=k, n_moves=n_moves)
    req.header.stamp, req.header.frame_id = stamp.to_msg(), frame_id
    conf = copy.deepcopy(plan.steps[k].configuration)
    if change is None:
        req.position, req.cable = ExitPointMove.NO_CHANGE, ReconfigurationAck.WHOLE_STEP
    else:
        mv = change.move
        for e in conf.exit_points:
            e.position = point_to_msg(change.exit_points[e.cable])
        req.position, req.cable = int(position), int(change.cable)
        req.from_position, req.to_position = point_to_msg(change.before), \
            point_to_msg(change.after)
        if mv is not None:
            req.length_before, req.length_payout = mv.length_before, mv.length_payout
            req.length_after = mv.length_after
            req.expected_duration = Duration(seconds=mv.travel_time).to_msg()
        req.platform_supported = bool(change.supported)
    req.configuration = conf
    return req


def layout_from_msg(plan, m: int) -> PL.PlanLayout:
    """:func:`rcdpr.execution.plan_layout.layout_plan` of a ReconfigurationPlan message."""
    pos, quat = poses_from_msgs(plan.path_poses)
    steps = [(s.first_point, s.last_point, [e.cable for e in s.configuration.exit_points],
              [(e.position.x, e.position.y, e.position.z) for e in s.configuration.exit_points])
             for s in plan.steps]
    return PL.layout_plan(pos, quat, steps, len(plan.point_configuration), m)


def open_bag(bag_dir, task_id: str, topics: dict, custom_data: dict, qos: dict) -> BagRecorder:
    """A BagRecorder ``<bag_dir>/<task_id>_<UTC time>`` for ``{topic: message class}``, with the
    QoS ``{topic: QoSProfile}`` the publishers offer.
    """
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S_%fZ")
    path = output_file(bag_dir, f'{file_stem(task_id)}_{stamp}', 'task_id')
    types = {t: f'{c.__module__.split(".")[0]}/msg/{c.__name__}' for t, c in topics.items()}
    return BagRecorder(path, types, custom_data=custom_data, qos=qos)
