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

"""Messages <-> core types of rcdpr_planner (plans, configurations, poses).

Public helpers (the executor imports them too):

* :func:`plan_to_msg` -- :class:`rcdpr.planning.Plan` + path -> ``rcdpr_msgs/ReconfigurationPlan``;
* :func:`plan_from_msg` -- back to a :class:`rcdpr.planning.Plan` (steps, assignment, costs) plus
  the path poses in ``plan.meta`` (``positions`` (n_P, 3) [m], ``quaternions`` (n_P, 4));
* :func:`configuration_to_msg` / :func:`configuration_from_msg` -- one configuration C_j;
* :func:`pose_to_msg`, :func:`poses_to_msgs`, :func:`poses_from_msgs` -- platform poses;
* :func:`exit_points_of_step` -- the (m, 3) exit points of a step message;
* :func:`settings_from_request` -- the :class:`rcdpr.planning.settings.PlanSettings` of a
  ``PlanReconfiguration`` request (empty fields: the defaults the ``.srv`` states);
* :func:`error_code_of` -- the one exception -> error code table of this package's services
  (the ``error_msg`` is :func:`rcdpr_ros.errors.error_message_of`).

Conventions: every index is 0-based, in the core, in plan files and in messages alike: cables
(``Plan.steps[k].changes[c].cable``, ``ExitPoint.cable``, ``ExitPointChange.cable``; the
paper's cable i is i - 1), path points, configurations and steps. Positions in metres, base
frame.

Problem descriptions and durations are converted by :mod:`rcdpr_ros.problems`.
"""

import math

from geometry_msgs.msg import Point, Pose, Quaternion
import numpy as np
from rcdpr.errors import (DeadlineExceeded, MapStoreError, PlanningError, ProblemError,
                          UnknownCaseError)
from rcdpr.app.requests import FileNotAllowedError
from rcdpr.planning import Plan
from rcdpr.planning.plan_check import PlanCheck, ReconfigurationSequence
from rcdpr.planning.steps import ExitPointChange as RcdprExitPointChange, PlanStep
from rcdpr.planning.costs import costs_from_reported, REPORTED_COSTS, reported_costs
from rcdpr.app.planning import MapFetchError, MapTimeout, MapUnavailable, UnknownMapError
from rcdpr.planning.settings import DEFAULTS, PlanSettings, SettingsError
from rcdpr.planning.verify import PlanViolationError
from rcdpr.rotations import matrix_to_quaternion, quaternion_to_matrix
from rcdpr_msgs.msg import (Configuration, ExitPoint, ExitPointChange, ReconfigurationPlan,
                            ReconfigurationStep)
from rcdpr_msgs.srv import PlanReconfiguration

#: the cost fields of ReconfigurationPlan (names and units of rcdpr.planning.costs)
REPORTED_NAMES = tuple(name for name, *_ in REPORTED_COSTS)

__all__ = ['plan_to_msg', 'plan_from_msg', 'no_plan_to_msg', 'configuration_to_msg', 'configuration_from_msg',
           'pose_to_msg', 'poses_to_msgs', 'poses_from_msgs', 'point_to_msg', 'point_from_msg',
           'exit_points_of_step', 'rotations_from_quaternions', 'settings_from_request',
           'error_code_of']


# ----------------------------------------------------------------------------- points, poses
def point_to_msg(xyz):
    """``geometry_msgs/Point`` of a 3-vector [m]."""
    x, y, z = (float(v) for v in np.asarray(xyz, dtype=float).reshape(3))
    return Point(x=x, y=y, z=z)


def point_from_msg(p):
    """The (3,) array [m] of a ``geometry_msgs/Point``."""
    return np.array([p.x, p.y, p.z])


def pose_to_msg(position, rotation=None):
    """``geometry_msgs/Pose`` of a position (3,) [m] and a rotation (3, 3) or quaternion (4,).

    ``rotation`` None means identity; a quaternion is ``[x, y, z, w]`` (geometry_msgs order).
    """
    q = np.array([0.0, 0.0, 0.0, 1.0])
    if rotation is not None:
        r = np.asarray(rotation, dtype=float)
        q = matrix_to_quaternion(r) if r.shape == (3, 3) else r.reshape(4) / np.linalg.norm(r)
    return Pose(position=point_to_msg(position),
                orientation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]),
                                       w=float(q[3])))


def poses_to_msgs(positions, rotations=None):
    """List of ``geometry_msgs/Pose`` of positions (n, 3) [m] and rotations (n, 3, 3) or None."""
    P = np.asarray(positions, dtype=float).reshape(-1, 3)
    if rotations is None:
        Q = np.tile([0.0, 0.0, 0.0, 1.0], (len(P), 1))
    else:
        Q = matrix_to_quaternion(np.asarray(rotations, dtype=float).reshape(-1, 3, 3))
    return [Pose(position=Point(x=p[0], y=p[1], z=p[2]),
                 orientation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]))
            for p, q in zip(P.tolist(), Q.tolist())]


def poses_from_msgs(poses):
    """Positions (n, 3) [m] and unit quaternions (n, 4) ``[x, y, z, w]`` of a list of Poses."""
    P = np.array([[p.position.x, p.position.y, p.position.z] for p in poses],
                 dtype=float).reshape(-1, 3)
    Q = np.array([[p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]
                  for p in poses], dtype=float).reshape(-1, 4)
    return P, Q


def rotations_from_quaternions(Q):
    """Rotation matrices (n, 3, 3) of quaternions (n, 4) ``[x, y, z, w]`` (zero = identity)."""
    return np.stack([quaternion_to_matrix(q) for q in np.asarray(Q, float).reshape(-1, 4)]) \
        if len(Q) else np.zeros((0, 3, 3))


# ----------------------------------------------------------------------------- configurations
def configuration_to_msg(configurations, index):
    """``rcdpr_msgs/Configuration`` of configuration ``index`` (0-based, public order, §3.3).

    Parameters
    ----------
    configurations : rcdpr.model.ConfigurationSet or rcdpr.io.plan_io.ArrayConfigurationSet
        Anything with ``exit_points(indices) -> (n, m, 3)`` and ``parameters(index) -> dict``.
    index : int
    """
    index = int(index)
    ep = np.asarray(configurations.exit_points(np.array([index])), dtype=float)[0]
    params = configurations.parameters(index)
    return Configuration(
        index=index, parameter_names=[str(k) for k in params],
        parameter_values=[float(v) for v in params.values()],
        exit_points=[ExitPoint(cable=i, position=point_to_msg(a)) for i, a in enumerate(ep)])


def configuration_from_msg(msg):
    """``(index, parameters {name: value}, exit_points (m, 3) [m])`` of a Configuration."""
    ep = np.zeros((len(msg.exit_points), 3))
    for e in msg.exit_points:
        ep[e.cable] = point_from_msg(e.position)
    return int(msg.index), dict(zip(msg.parameter_names, msg.parameter_values)), ep


def exit_points_of_step(step_msg):
    """The exit points (m, 3) [m] of a ``ReconfigurationStep`` (cable order 0..m-1)."""
    return configuration_from_msg(step_msg.configuration)[2]


# ----------------------------------------------------------------------------- plans
#: Step VII counts of ``Plan.selection`` (``Selection.summary``) carried by the plan message.
SELECTION_FIELDS = ('n_filtered', 'n_dominant', 'n_dominant_classes', 'n_m', 'n_covers',
                    'n_cover_configs', 'n_covers_per_class', 'n_cover_classes')


def plan_to_msg(plan, configurations, positions, rotations=None, *, task_id='', map_id='',
                robot_id='', frame_id='base', stamp=None):
    """``rcdpr_msgs/ReconfigurationPlan`` of a plan (paper §3.10, Table 2).

    Parameters
    ----------
    plan : rcdpr.planning.Plan
        Its ``steps`` (first/last point, config, changes with 0-based cables), ``assignment``
        (n_P,), ``costs`` (``mu1`` .. ``mu5``, ``n_reconfigurations``) and ``settings`` (the
        ``h1``, ``h2`` recorded in the message; 0 and NaN when the plan has none).
    configurations : ConfigurationSet
        Source of each step's exit points and parameters.
    positions : array_like, shape (n_P, 3)
        Path points P_i [m], base frame (``rcdpr.path.Path.positions``).
    rotations : array_like, shape (n_P, 3, 3), optional
        Platform orientations (``Path.rotations``); default identity.
    task_id, map_id, frame_id : str
    robot_id : str
        Identity of the robot the plan was made for (``rcdpr.execution.plan_layout.robot_id``);
        the executor refuses a plan whose ``robot_id`` is not its own.
    stamp : builtin_interfaces/Time, optional
    """
    s = plan.settings
    msg = ReconfigurationPlan(task_id=str(task_id), map_id=str(map_id), robot_id=str(robot_id),
                              objective=str(plan.objective), planner=str(plan.planner),
                              objective_value=float(plan.objective_value),
                              h1=0 if s is None else s.h1,
                              h2=float('nan') if s is None else s.h2,
                              budget=-1 if plan.budget is None else int(plan.budget),
                              budget_kind='' if plan.budget is None else
                              str(plan.budget_kind or ''))
    msg.header.frame_id = frame_id
    if stamp is not None:
        msg.header.stamp = stamp
    check = plan.check
    for k, step in enumerate(plan.steps):
        s = ReconfigurationStep(first_point=step.first, last_point=step.last,
                                configuration=configuration_to_msg(configurations, step.config))
        for ch in step.changes or ():
            s.changes.append(ExitPointChange(cable=ch.cable,
                                             from_position=point_to_msg(ch.from_position),
                                             to_position=point_to_msg(ch.to_position)))
        _sequence_to_msg(None if check is None else check.sequence_of(k), s)
        msg.steps.append(s)
    _verification_to_msg(check, msg)
    for name in SELECTION_FIELDS:
        setattr(msg, name, int((plan.selection or {}).get(name, 0)))
    msg.path_poses = poses_to_msgs(positions, rotations)
    msg.point_configuration = [int(a) for a in np.asarray(plan.assignment).reshape(-1)]
    costs = plan.costs
    msg.n_reconfigurations = int(costs.get('n_reconfigurations', max(len(plan.steps) - 1, 0)))
    for name, v in reported_costs(costs).items():     # the message's names and units
        if name in REPORTED_NAMES:
            setattr(msg, name, float('nan') if v is None else float(v))
    return msg


def no_plan_to_msg(diagnosis, msg):
    """Fill a ``NoPlanReason`` from a :class:`rcdpr.planning.coverage.CoverageDiagnosis`."""
    def flat(ranges):
        return [int(x) for r in ranges for x in r]

    msg.unreachable_points = flat(diagnosis.unreachable)
    msg.isolated_points = flat(diagnosis.isolated)
    msg.threshold_points = flat(diagnosis.thresholds)
    msg.failing_constraints = [name for name, _ in diagnosis.failing]
    msg.failing_shares = [float(share) for _, share in diagnosis.failing]
    msg.culprit_objects = [k.name or f'{k.type} {k.index}' for k in diagnosis.culprits]
    msg.culprit_object_indices = [int(k.index) for k in diagnosis.culprits]
    msg.culprit_poses = [int(k.poses) for k in diagnosis.culprits]
    msg.culprit_cables = [int(c) for c in diagnosis.culprit_cables]
    h1, h2 = diagnosis.suggestion
    msg.suggested_h1 = int(h1 or 0)
    msg.suggested_h2 = float('nan') if h2 is None else float(h2)
    msg.more = diagnosis.message().splitlines()[-1].strip().removeprefix('more: ')
    return msg


def settings_from_request(request):
    """The :class:`PlanSettings` of a ``PlanReconfiguration`` request.

    Empty fields take the defaults, as the ``.srv`` documents: objective ``''``, planner
    ``''``, budget_kind ``''``, ``h1 = 0`` and ``h2 = NaN`` mean the default; ``budget = -1``
    means none. Every field of ``rcdpr plan``'s settings flags has its request field here
    (``--budget-kind`` is ``budget_kind``).

    Raises
    ------
    SettingsError
        Naming the field (``budget`` below -1, ``h2`` outside [0, 1], ...).
    """
    if request.budget < -1:
        raise SettingsError('budget', f'must be >= 0, or -1 for none, got {request.budget}')
    return PlanSettings(objective=request.objective or DEFAULTS.objective,
                        planner=request.planner or DEFAULTS.planner,
                        h1=int(request.h1) or DEFAULTS.h1,
                        h2=DEFAULTS.h2 if math.isnan(request.h2) else float(request.h2),
                        budget=None if request.budget < 0 else int(request.budget),
                        budget_kind=request.budget_kind or DEFAULTS.budget_kind)


def _finite(x, none):
    """``x`` if it is finite, else ``none`` (a plan file writes non-finite values as null)."""
    return float(x) if math.isfinite(x) else none


def _sequence_to_msg(seq, step_msg):
    """Reconfiguration sequence of a plan step (``plan.check``) into its message.

    The step's ``changes`` are already in the moving order.
    """
    if seq is None:
        return
    step_msg.sequence_margins = [_finite(x, float('nan')) for x in seq.margins]
    step_msg.sequence_min_margin = _finite(seq.min_margin, float('inf'))
    step_msg.sequence_wrench = str(seq.wrench)
    step_msg.platform_must_be_supported = bool(seq.supported)


def _verification_to_msg(check, msg):
    """Verification between the path points (``plan.check.verification``) into the plan."""
    v = None if check is None else check.verification
    if v is None:
        return
    at = v.worst_margin_at
    msg.verify_refine = int(v.refine)
    msg.verify_worst_margin = _finite(v.worst_margin, -float('inf'))
    msg.verify_worst_interval = int(at.interval)
    msg.verify_worst_fraction = float(at.fraction)
    msg.violations = [f"{x.constraint}: {x.n_samples} samples from interval "
                      f"{x.first.interval} at {x.first.fraction:.2f} to interval "
                      f"{x.last.interval} at {x.last.fraction:.2f}, worst "
                      f"{_finite(x.value, float('nan'))} at interval {x.worst.interval} at "
                      f"{x.worst.fraction:.2f} (C{x.worst.config})"
                      for x in v.violations]
    msg.n_supported = int(check.n_supported)


# ----------------------------------------------------------------------------- errors
#: exception -> name of its error code, first match wins; a response type without that name
#: (GetConfiguration has no PLAN_VIOLATION) takes the next name of the entry, then UNKNOWN.
#: The numbers are the interfaces' (unique across rcdpr_msgs; table in docs/ros.md).
_CODES = ((FileNotAllowedError, ('FILE_NOT_ALLOWED', 'UNKNOWN_CASE')),
          (UnknownCaseError, ('UNKNOWN_CASE',)),
          (SettingsError, ('INVALID_PARAMETER',)),
          (ProblemError, ('INVALID_PROBLEM',)),
          (PlanViolationError, ('PLAN_VIOLATION', 'NO_PLAN')),
          (PlanningError, ('NO_PLAN',)),
          (UnknownMapError, ('UNKNOWN_MAP',)),
          (MapTimeout, ('TIMEOUT',)),
          (DeadlineExceeded, ('TIMEOUT',)),          # a stage's deadline (rcdpr.deadline)
          (MapUnavailable, ('FEASIBILITY_UNAVAILABLE',)),
          (MapFetchError, ('MAP_FAILED',)),
          (MapStoreError, ('MAP_FAILED',)))
#: settings fields whose errors are INVALID_OBJECTIVE (``cost``: the planner's name for it)
_OBJECTIVE_FIELDS = ('objective', 'cost')


def error_code_of(exc, response=PlanReconfiguration.Response):
    """Error code of ``exc`` in ``response``, the one exception -> code table of this package.

    ``response`` is the PlanReconfiguration or the GetConfiguration response type.
    """
    if isinstance(exc, SettingsError) and exc.field in _OBJECTIVE_FIELDS and \
            hasattr(response, 'INVALID_OBJECTIVE'):
        return response.INVALID_OBJECTIVE
    for cls, names in _CODES:
        if isinstance(exc, cls):
            for name in names:
                if hasattr(response, name):
                    return getattr(response, name)
            break
    return response.UNKNOWN


def plan_from_msg(msg):
    """:class:`rcdpr.planning.Plan` of a ``ReconfigurationPlan`` message.

    Steps (:class:`rcdpr.planning.steps.PlanStep`) get ``first``, ``last``, ``config``,
    ``parameters``, ``changes`` (0-based cables, positions [m]) and ``exit_points`` ((m, 3)
    [m]); the reconfiguration sequences the message carries go into ``plan.check`` (without a
    verification: the message has only its summary). ``meta`` holds ``task_id``, ``map_id``,
    ``robot_id``, ``frame_id``, ``positions`` (n_P, 3) [m], ``quaternions`` (n_P, 4), ``h1``
    and ``h2``.
    """
    steps, seqs = [], []
    for s in msg.steps:
        index, params, ep = configuration_from_msg(s.configuration)
        steps.append(PlanStep(
            first=int(s.first_point), last=int(s.last_point), config=index, parameters=params,
            changes=tuple(RcdprExitPointChange(int(c.cable),
                                               tuple(point_from_msg(c.from_position).tolist()),
                                               tuple(point_from_msg(c.to_position).tolist()))
                          for c in s.changes),
            exit_points=tuple(tuple(a) for a in ep.tolist())))
        seqs.append(ReconfigurationSequence(      # the fields the message has, else None
            order=tuple(int(c.cable) for c in s.changes),
            margins=tuple(float(x) for x in s.sequence_margins),
            min_margin=float(s.sequence_min_margin), wrench=s.sequence_wrench,
            supported=bool(s.platform_must_be_supported), task_min_margin=None, search=None)
            if s.sequence_wrench else None)
    seqs = seqs[1:]
    while seqs and seqs[-1] is None:
        seqs.pop()
    check = PlanCheck(None, tuple(seqs), tuple(st.first for st in steps[1:1 + len(seqs)])) \
        if seqs else None
    positions, quats = poses_from_msgs(msg.path_poses)
    costs = costs_from_reported({name: getattr(msg, name) for name in REPORTED_NAMES})
    costs['n_reconfigurations'] = int(msg.n_reconfigurations)
    return Plan(planner=msg.planner, objective=msg.objective,
                assignment=np.asarray(msg.point_configuration, dtype=np.int64),
                steps=tuple(steps), costs=costs, objective_value=float(msg.objective_value),
                budget=None if msg.budget < 0 else int(msg.budget),
                budget_kind=msg.budget_kind or None,
                selection={name: int(getattr(msg, name)) for name in SELECTION_FIELDS}
                if msg.n_m else {},
                meta={'task_id': msg.task_id, 'map_id': msg.map_id, 'robot_id': msg.robot_id,
                      'frame_id': msg.header.frame_id, 'positions': positions,
                      'quaternions': quats, 'h1': int(msg.h1),
                      'h2': float(msg.h2) if math.isfinite(msg.h2) else None},
                check=check)
