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

"""Problem descriptions and durations as messages: what both node packages receive.

* :func:`request_from_msg` turns a ``rcdpr_msgs/ProblemDescription`` (ROS terms) into the plain
  request of :func:`rcdpr.app.requests.build_problem`; :func:`problem_from_msg` goes all the
  way to a :class:`rcdpr.model.Problem` (bundled case, YAML inside the data directories, or ROS
  terms plus the robot description); :func:`problem_to_msg` the other way (primitives only).
* :func:`duration_to_msg` / :func:`duration_from_msg`: ``builtin_interfaces/Duration``.
"""

import math

import numpy as np
from builtin_interfaces.msg import Duration
from rcdpr import admission
from rcdpr.errors import ProblemError
from rcdpr.app.requests import build_problem, resolve_case
from rcdpr.model.mesh_file import check_triangles
from rcdpr_msgs.msg import EnvironmentObject, ProblemDescription
from shape_msgs.msg import SolidPrimitive

_PRIMITIVE_KIND = {SolidPrimitive.BOX: 'box', SolidPrimitive.SPHERE: 'sphere',
                   SolidPrimitive.CYLINDER: 'cylinder'}
_CLOSED = {ProblemDescription.CLOSED_AUTO: None, ProblemDescription.CLOSED_CYCLE: True,
           ProblemDescription.CLOSED_OPEN: False}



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



def _xyz(p):
    return [p.x, p.y, p.z]


def _quat(q):
    return [q.x, q.y, q.z, q.w]


def environment_object_from_msg(obj, field='environment[0]'):
    """Plain dict of one ``rcdpr_msgs/EnvironmentObject`` (see ``build_problem``)."""
    d = {'name': obj.name, 'position': _xyz(obj.pose.position),
         'orientation': _quat(obj.pose.orientation)}
    if obj.kind == EnvironmentObject.KIND_MESH:
        # counted from the message's array length, then stacked into (n, 3) arrays: no
        # per-triangle Python lists (1 M of them took ~6 s and ~200 MB more)
        check_triangles(f'{field}.mesh.triangles', len(obj.mesh.triangles))
        d.update(kind='mesh',
                 vertices=np.array([_xyz(v) for v in obj.mesh.vertices], float).reshape(-1, 3),
                 triangles=np.array([t.vertex_indices for t in obj.mesh.triangles],
                                    np.int64).reshape(-1, 3))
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
    """The plain request (``rcdpr.app.requests.build_problem``) of a ProblemDescription.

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
        ``robot``/``layout``/``task`` sections (``rcdpr.app.requests.load_robot_description``),
        used for a request in ROS terms.
    data_dirs : sequence of str
        Directories a ``case_name`` file may lie in (bundled cases are always allowed).
    """
    if msg.case_name:
        return resolve_case(msg.case_name, data_dirs)
    return build_problem(request_from_msg(msg), robot_description)


def problem_to_msg(problem):
    """ROS-terms ``ProblemDescription`` of a problem whose obstacles are primitives."""
    from rcdpr.app.requests import request_from_problem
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
