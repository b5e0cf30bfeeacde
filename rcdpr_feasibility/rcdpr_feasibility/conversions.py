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

"""Messages <-> core types of the feasibility node (the only module that knows both).

* :func:`request_from_msg` turns a ``rcdpr_msgs/ProblemDescription`` (ROS terms) into the plain
  request of :func:`rcdpr.io.problem_request.build_problem`; :func:`problem_from_msg` goes all the
  way to a :class:`rcdpr.model.Problem` (bundled case, YAML inside the data directories, or ROS
  terms plus the robot description).
* :func:`summary_to_msg` summarizes a :class:`rcdpr.mapping.fmap.FeasibilityMap` (paper §3.6).
* :func:`map_to_data_msg` / :func:`map_from_data_msg` carry the map arrays for a planner on
  another machine.
* :func:`error_code_of` maps core exceptions to the error codes of the action (the one table
  of this package), :func:`error_message_of` gives the ``error_msg``.
* :func:`map_settings` turns the ``metrics`` parameter, which the planner node declares with the
  same :data:`METRICS_DESCRIPTION`, into the map settings (part of the map key).
"""

import array
import math

from builtin_interfaces.msg import Duration
import numpy as np
from rcdpr import admission
from rcdpr.app.maps import MapBusy
from rcdpr.constraints.evaluate import CONSTRAINT_BITS
from rcdpr.errors import (Cancelled, MapStoreError, plain, ProblemError, RcdprError,
                          UnknownCaseError)
from rcdpr.io.problem_request import build_problem, FileNotAllowedError, resolve_case
from rcdpr.mapping.fmap import FeasibilityMap
from rcdpr.mapping.key import MapSettings
from rcdpr_msgs.action import ComputeFeasibilityMap
from rcdpr_msgs.msg import EnvironmentObject, FeasibilityMapData, FeasibilityMapSummary
from rcdpr_msgs.msg import ProblemDescription
from shape_msgs.msg import SolidPrimitive

_PRIMITIVE_KIND = {SolidPrimitive.BOX: 'box', SolidPrimitive.SPHERE: 'sphere',
                   SolidPrimitive.CYLINDER: 'cylinder'}
_CLOSED = {ProblemDescription.CLOSED_AUTO: None, ProblemDescription.CLOSED_CYCLE: True,
           ProblemDescription.CLOSED_OPEN: False}


# ----------------------------------------------------------------------------- map settings
#: Description of the ``metrics`` parameter of the feasibility and the planner node.
METRICS_DESCRIPTION = ('where tensions / pose errors are evaluated: all, culled, or empty '
                       '= the core default (rcdpr.mapping.engine.MapSettings); planner and '
                       'feasibility node must agree (it is part of the map key)')


def map_settings(metrics):
    """Map settings of the ``metrics`` parameter (empty: the core's default).

    Both nodes build their settings here, so that equal parameters give equal map keys.
    A bad value raises ``ProblemError`` naming the parameter ``metrics``.
    """
    if not metrics:
        return MapSettings()
    try:
        return MapSettings(metrics=metrics)
    except ProblemError as exc:
        raise ProblemError('metrics', exc.problem) from None


# ----------------------------------------------------------------------------- durations
def duration_to_msg(seconds):
    """``builtin_interfaces/Duration`` of ``seconds`` (>= 0; NaN/inf/negative give zero)."""
    s = float(seconds)
    if not math.isfinite(s) or s <= 0.0:
        return Duration()
    sec = int(s)
    return Duration(sec=min(sec, 2**31 - 1), nanosec=int((s - sec) * 1e9) % 1000000000)


def duration_from_msg(msg):
    """Seconds of a ``builtin_interfaces/Duration``."""
    return msg.sec + msg.nanosec * 1e-9


# ----------------------------------------------------------------------------- problems
def _xyz(p):
    return [p.x, p.y, p.z]


def _quat(q):
    return [q.x, q.y, q.z, q.w]


def environment_object_from_msg(obj, field='environment[0]'):
    """Plain dict of one ``rcdpr_msgs/EnvironmentObject`` (see ``build_problem``)."""
    d = {'name': obj.name, 'position': _xyz(obj.pose.position),
         'orientation': _quat(obj.pose.orientation)}
    if obj.kind == EnvironmentObject.KIND_MESH:
        d.update(kind='mesh', vertices=[_xyz(v) for v in obj.mesh.vertices],
                 triangles=[list(t.vertex_indices) for t in obj.mesh.triangles])
    elif obj.kind == EnvironmentObject.KIND_CAPSULE:
        d.update(kind='capsule', dimensions=list(obj.primitive.dimensions))
    elif obj.kind == EnvironmentObject.KIND_PRIMITIVE:
        kind = _PRIMITIVE_KIND.get(obj.primitive.type)
        if kind is None:
            raise ProblemError(f'{field}.primitive.type',
                               f'unsupported SolidPrimitive type {obj.primitive.type} '
                               '(BOX, SPHERE and CYLINDER are supported)')
        d.update(kind=kind, dimensions=list(obj.primitive.dimensions))
    else:
        raise ProblemError(f'{field}.kind', f'unknown kind {obj.kind} (KIND_PRIMITIVE, '
                                            'KIND_MESH or KIND_CAPSULE)')
    return d


def request_from_msg(msg):
    """The plain request (``rcdpr.io.problem_request.build_problem``) of a ProblemDescription.

    The counts are checked first (:mod:`rcdpr.admission`), before any element is converted: a
    request of 100,000 objects is refused at once instead of after building 100,000 dicts.
    """
    admission.check_count('environment', len(msg.environment), admission.MAX_OBJECTS, 'objects')
    admission.check_count('via_points', len(msg.via_points), admission.MAX_VIA_POINTS,
                          'via points')
    admission.check_count('segment_start', len(msg.segment_start), admission.MAX_SEGMENTS,
                          'segments')
    if len(msg.segment_start) != len(msg.segment_end):
        raise ProblemError('segment_end', f'has {len(msg.segment_end)} entries, segment_start '
                                          f'{len(msg.segment_start)}')
    if msg.closed not in _CLOSED:
        raise ProblemError('closed', f'must be one of CLOSED_AUTO/CYCLE/OPEN, got {msg.closed}')
    return {
        'name': msg.name or 'ros-request',
        'via_points': [_xyz(p) for p in msg.via_points],
        'via_point_names': list(msg.via_point_names) or None,
        'segments': [[int(a), int(b)] for a, b in zip(msg.segment_start, msg.segment_end)],
        'start': None if msg.start_via_point < 0 else int(msg.start_via_point),
        'closed': _CLOSED[msg.closed],
        'n_points': int(msg.n_points) or None,
        'spacing': float(msg.spacing) or None,
        'orientation': _quat(msg.orientation),
        'segment_orientations': [_quat(q) for q in msg.segment_orientation] or None,
        'position_error_max': list(msg.position_error_max) or None,
        'orientation_error_max': list(msg.orientation_error_max) or None,
        'environment': [environment_object_from_msg(o, f'environment[{k}]')
                        for k, o in enumerate(msg.environment)],
        'process_wrench_min': list(msg.process_wrench_min),
        'process_wrench_max': list(msg.process_wrench_max),
        'mass': float(msg.mass) if msg.mass != 0.0 else None,
    }


def problem_from_msg(msg, robot_description, data_dirs=()):
    """A :class:`rcdpr.model.Problem` from a ``rcdpr_msgs/ProblemDescription``.

    Parameters
    ----------
    msg : rcdpr_msgs.msg.ProblemDescription
    robot_description : dict
        ``robot``/``layout``/``task`` sections (``rcdpr.io.problem_request.load_robot_description``),
        used for a request in ROS terms.
    data_dirs : sequence of str
        Directories a ``case_name`` file may lie in (bundled cases are always allowed).
    """
    if msg.case_name:
        return resolve_case(msg.case_name, data_dirs)
    return build_problem(request_from_msg(msg), robot_description)


def problem_to_msg(problem):
    """ROS-terms ``ProblemDescription`` of a problem whose obstacles are primitives."""
    from rcdpr.io.problem_request import request_from_problem
    from geometry_msgs.msg import Point, Quaternion

    req = request_from_problem(problem)
    if req is None:
        raise ProblemError('problem', 'only problems with a path and primitive obstacles')
    msg = ProblemDescription(name=req['name'])
    msg.via_points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in req['via_points']]
    msg.via_point_names = req['via_point_names']
    msg.segment_start = [a for a, _ in req['segments']]
    msg.segment_end = [b for _, b in req['segments']]
    msg.start_via_point = -1 if req['start'] is None else req['start']
    msg.closed = {None: 0, True: 1, False: 2}[req['closed']]
    msg.n_points = int(req['n_points'] or 0)
    msg.spacing = float(req['spacing'] or 0.0)
    msg.orientation = Quaternion(x=req['orientation'][0], y=req['orientation'][1],
                                 z=req['orientation'][2], w=req['orientation'][3])
    msg.segment_orientation = [Quaternion(w=0.0) if q is None else             # all zero
                               Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])
                               for q in req['segment_orientations'] or ()]
    msg.position_error_max = [float(v) for v in req['position_error_max']]
    msg.orientation_error_max = [float(v) for v in req['orientation_error_max']]
    for o in req['environment']:
        e = EnvironmentObject(name=o['name'])
        if o['kind'] == 'capsule':
            e.kind = EnvironmentObject.KIND_CAPSULE
            e.primitive.type = SolidPrimitive.CYLINDER
        else:
            e.kind = EnvironmentObject.KIND_PRIMITIVE
            e.primitive.type = {v: k for k, v in _PRIMITIVE_KIND.items()}[o['kind']]
        e.primitive.dimensions = [float(v) for v in o['dimensions']]
        e.pose.position = Point(x=float(o['position'][0]), y=float(o['position'][1]),
                                z=float(o['position'][2]))
        q = o.get('orientation', [0.0, 0.0, 0.0, 1.0])
        e.pose.orientation = Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])
        msg.environment.append(e)
    msg.process_wrench_min = [float(v) for v in req['process_wrench_min']]
    msg.process_wrench_max = [float(v) for v in req['process_wrench_max']]
    msg.mass = float(req['mass'])
    return msg


# ----------------------------------------------------------------------------- maps
def summary_to_msg(fmap, seconds=0.0):
    """``FeasibilityMapSummary`` of a map (counts over all n_C * n_P poses, §3.6)."""
    failed = np.asarray(fmap.failed)
    feasible = np.asarray(fmap.feasible, dtype=bool)
    meta = fmap.meta or {}

    def count(name):
        return int(np.count_nonzero(failed & CONSTRAINT_BITS[name])) if name in CONSTRAINT_BITS \
            else 0

    return FeasibilityMapSummary(
        map_id=str(fmap.key or ''), case_name=str(meta.get('case') or ''),
        n_configs=int(fmap.n_configs), n_points=int(fmap.n_points),
        feasible_fraction=float(feasible.mean()) if feasible.size else 0.0,
        n_wrench_infeasible=count('wrench_feasibility'),
        n_cable_interference=count('cable_interference'),
        n_environment_collision=count('environment_collision'),
        n_pose_error=count('pose_error'),
        n_configs_covering_all=int(np.count_nonzero(feasible.all(axis=1))),
        n_points_uncovered=int(np.count_nonzero(~feasible.any(axis=0))),
        from_cache=bool(meta.get('cache_hit', False)), compute_time=duration_to_msg(seconds))


def _wire_dtype(dtype):
    """The dtype of a map field in ``FeasibilityMapData`` (booleans travel as uint8)."""
    return np.dtype(np.uint8) if dtype == np.bool_ else np.dtype(dtype)


def map_to_data_msg(fmap):
    """``FeasibilityMapData`` carrying the arrays of ``fmap`` (C order, exact float64).

    The fields are those of ``FeasibilityMap.FIELDS`` (the message has one array each).
    """
    msg = FeasibilityMapData(map_id=str(fmap.key or ''), n_configs=int(fmap.n_configs),
                             n_points=int(fmap.n_points))
    for name, dtype in FeasibilityMap.FIELDS.items():
        w = _wire_dtype(dtype)
        setattr(msg, name, array.array(w.char, np.ascontiguousarray(getattr(fmap, name),
                                                                    dtype=w).tobytes()))
    return msg


def map_from_data_msg(msg):
    """The :class:`rcdpr.mapping.fmap.FeasibilityMap` of a ``FeasibilityMapData``.

    None when the message carries no arrays; :class:`rcdpr.errors.MapStoreError` when an
    array does not have ``n_configs * n_points`` values.
    """
    n = msg.n_configs * msg.n_points
    if n == 0 or len(msg.feasible) == 0:
        return None
    shape = (msg.n_configs, msg.n_points)
    arrays = {}
    for name, dtype in FeasibilityMap.FIELDS.items():
        a = np.frombuffer(memoryview(getattr(msg, name)).cast('B'), dtype=_wire_dtype(dtype))
        if a.size != n:
            raise MapStoreError(f'map data {name} has {a.size} values, expected {n}')
        arrays[name] = a.reshape(shape).astype(dtype)
    return FeasibilityMap(**arrays, key=msg.map_id, meta={'transferred': True})


# ----------------------------------------------------------------------------- errors
_R = ComputeFeasibilityMap.Result


#: exception -> error code of the action result, first match wins
_CODES = ((FileNotAllowedError, _R.FILE_NOT_ALLOWED), (UnknownCaseError, _R.UNKNOWN_CASE),
          (ProblemError, _R.INVALID_PROBLEM), (Cancelled, _R.CANCELLED),
          (MapStoreError, _R.COMPUTE_FAILED), (MapBusy, _R.BUSY))


def error_code_of(exc, default=_R.UNKNOWN):
    """Error code of the ComputeFeasibilityMap result for an exception.

    ``default`` when the table has none: ``UNKNOWN``, or ``COMPUTE_FAILED`` for a failure
    inside the map engine.
    """
    return next((code for cls, code in _CODES if isinstance(exc, cls)), default)


def error_message_of(exc):
    """``error_msg`` of ``exc``: its text; unexpected failures are prefixed by their type.

    Settings in a core message are named as request fields (``h1 = 10``, not the CLI's
    ``--h1 10``; :meth:`rcdpr.errors.RcdprError.render`), and numpy scalar reprs
    (``np.float64(-3.5)``) become plain numbers (:func:`rcdpr.errors.plain`), whatever raised.
    """
    if isinstance(exc, RcdprError):
        return exc.render('field')
    return plain(f'{type(exc).__name__}: {exc}')
