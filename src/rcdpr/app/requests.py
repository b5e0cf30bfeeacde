"""Problems from plain Python data: what the ROS nodes receive, without any ROS import.

A planning request describes a problem in one of two forms (``rcdpr_msgs/ProblemDescription``):

* **by reference** -- a bundled case name or a problem YAML path. :func:`resolve_case` loads it,
  resolving files *only inside* configured data directories (no path traversal, no symlink
  escape; the path and mesh files a YAML names must lie inside them too);
* **in ROS terms** -- via points and segments of the task path (§3.4), environment objects as
  solid primitives / meshes with poses (§3.5.3) and the process wrench bounds (eqs. 1-2). The
  robot (Step I, §3.1) and its layout grid (Step II-III, §3.2-3.3) come from a *robot
  description*: a YAML with the ``robot``, ``layout`` and ``task`` sections of a problem (a
  bundled case works as one). :func:`build_problem` assembles the
  :class:`rcdpr.model.Problem`.

The request is a mapping of plain values (lists or arrays, floats, ints, strings);
``rcdpr_ros.problems`` turns messages into it. Every bad value raises
:class:`rcdpr.errors.ProblemError` naming the field of the request, e.g. ``segments[2]``. No
file is written: obstacles become model objects directly, a mesh from its vertex and triangle
arrays (:meth:`rcdpr.model.Mesh.from_arrays`, bounded as a mesh file is).
"""

from __future__ import annotations

import math
import os
import pathlib
from typing import Any, Iterable, Mapping, Optional

import numpy as np

from rcdpr import admission
from rcdpr.errors import ProblemError, UnknownCaseError
from rcdpr.model import (Box, Capsule, Cylinder, Environment, Mesh, Pose, Problem, Sphere,
                         bundled_cases, load_problem, parse_problem)
from rcdpr.model.fields import rows
from rcdpr.model.files import FileNotAllowedError, inside as _inside, real_path as _real
from rcdpr.model.problem import _read_yaml
from rcdpr.rotations import matrix_to_quaternion, matrix_to_rpy, quaternion_to_matrix

__all__ = ["FileNotAllowedError", "resolve_case", "resolve_file", "load_robot_description",
           "build_problem", "path_section", "task_section", "environment", "environment_object",
           "request_from_problem", "PRIMITIVE_KINDS"]

#: Environment object kinds of a request (``kind`` field).
PRIMITIVE_KINDS = ("box", "sphere", "cylinder", "capsule", "mesh")

#: Default number of path points when neither ``n_points`` nor ``spacing`` is given (§4.1.3).
DEFAULT_N_POINTS = 500


# ------------------------------------------------------------------------------ files / cases

def resolve_file(name: str, data_dirs: Iterable[os.PathLike | str], field: str = "case") -> pathlib.Path:
    """The real path of file ``name`` if it lies inside one of ``data_dirs``.

    Parameters
    ----------
    name : str
        Absolute path, or path relative to a data directory (tried in order).
    data_dirs : iterable of path-like
        Allowed directories. Symbolic links are resolved before the check, so neither ``..``
        nor a link can leave them.
    field : str
        Field name for the error.

    Raises
    ------
    FileNotAllowedError
        The file would lie outside every data directory (or none is configured).
    UnknownCaseError
        The file lies inside a data directory but does not exist.
    """
    roots = [_real(d) for d in data_dirs if str(d)]
    if not isinstance(name, str) or not name or "\x00" in name:
        raise ProblemError(field, f"expected a non-empty file name, got {name!r}")
    if not roots:
        raise FileNotAllowedError(field, f"{name!r} is not a bundled case ({', '.join(bundled_cases())}) "
                                         "and no data directory is configured for files")
    raw = pathlib.Path(os.path.expanduser(name))
    candidates = [raw] if raw.is_absolute() else [r / raw for r in roots]
    inside = [_real(c) for c in candidates if _inside(_real(c), roots)]
    if not inside:
        raise FileNotAllowedError(field, f"{name!r} is not allowed: it lies outside the data "
                                         f"directories {[str(r) for r in roots]}")
    for c in inside:
        if c.is_file():
            return c
    raise UnknownCaseError(field, f"{name!r} is neither a bundled case ({', '.join(bundled_cases())}) "
                                  f"nor a file in the data directories {[str(r) for r in roots]}")


def resolve_case(case_name: str, data_dirs: Iterable[os.PathLike | str] = ()) -> Problem:
    """Load a bundled case or a problem YAML that lies inside ``data_dirs``.

    The path file and the mesh files the YAML names must lie inside the data directories too
    (bundled cases are always allowed, with their own files). They are checked **before** they
    are opened (:func:`_confine_named_files`): a file outside is refused as "not allowed",
    whether it exists or not, and nothing of it is read (the path file's key
    names were quoted in the error, a mesh error told whether an outside file existed).

    Raises
    ------
    UnknownCaseError, FileNotAllowedError, ProblemError
    """
    if case_name in bundled_cases():
        return load_problem(case_name)
    data_dirs = list(data_dirs)
    file = resolve_file(case_name, data_dirs, "case_name")
    roots = [_real(d) for d in data_dirs if str(d)]
    data = _read_yaml(file, roots, "case_name")  # opened once, confined (no link race)
    _confine_named_files(data, file.parent, roots, case_name)
    problem = parse_problem(data if data is not None else {}, source=file, data_dirs=roots)
    # the model resolves the names as _confine_named_files did; checked again, never trusted
    named = [("path", problem.path_file)]
    named += [(f"environment.objects[{k}].file", o.path)
              for k, o in enumerate(problem.environment.objects) if isinstance(o, Mesh)]
    for field, f in named:
        if f is not None and not _inside(_real(f), roots):
            raise _not_allowed(field, f, case_name)
    return problem


def _not_allowed(field: str, name, case_name: str) -> FileNotAllowedError:
    # the name as written and nothing about the file: not whether it exists, nor its content
    return FileNotAllowedError(field, f"{str(name)!r} (named by {case_name!r}) is not allowed: "
                                      "it lies outside the data directories")


def _confine_named_files(data, base: pathlib.Path, roots, case_name: str) -> None:
    """Refuse, before anything opens them, the files a problem mapping names outside ``roots``.

    ``path: FILE`` and ``environment.objects[k].file`` (any object that has one) are resolved
    as the model resolves them -- relative to ``base``, the YAML's directory -- with symbolic
    links followed (``os.path.realpath``, which opens nothing).
    """
    if not isinstance(data, Mapping):
        return                                  # the model reports the shape
    named = []
    if isinstance(data.get("path"), str):
        named.append(("path", data["path"]))
    env = data.get("environment")
    objects = env.get("objects") if isinstance(env, Mapping) else None
    if isinstance(objects, list):
        admission.check_count("environment.objects", len(objects), admission.MAX_OBJECTS,
                              "objects")
        named += [(f"environment.objects[{k}].file", o["file"]) for k, o in enumerate(objects)
                  if isinstance(o, Mapping) and isinstance(o.get("file"), str)]
    for field, name in named:
        if "\x00" in name or not _inside(_real(base / name), roots):
            raise _not_allowed(field, name, case_name)


def load_robot_description(source, data_dirs: Iterable[os.PathLike | str] = ()) -> dict:
    """The ``robot``, ``layout`` and ``task`` sections of a robot description.

    Parameters
    ----------
    source : str or mapping
        A bundled case name, a YAML file (inside ``data_dirs`` when given, else any path: the
        robot description is node configuration, not request data) or the mapping itself.

    Returns
    -------
    dict
        ``{"robot": ..., "layout": ..., "task": ...}`` (``task`` may be empty; it provides the
        defaults of mass, gravity, orientation and pose-error limits).
    """
    if isinstance(source, Mapping):
        data = dict(source)
    else:
        text = os.fspath(source)
        if text in bundled_cases():
            from rcdpr.model import bundled_case_path
            file = bundled_case_path(text)
        else:
            dirs = list(data_dirs)
            file = resolve_file(text, dirs, "robot_file") if dirs else _real(text)
            if not file.is_file():
                raise UnknownCaseError("robot_file", f"{text!r} is neither a bundled "
                                                            "case nor an existing file")
        data = _read_yaml(file) or {}
    if not isinstance(data, Mapping):
        raise ProblemError("robot_file", "must be a mapping with robot and layout")
    for key in ("robot", "layout"):
        if key not in data:
            raise ProblemError(f"robot_file.{key}", "is missing")
    return {"robot": data["robot"], "layout": data["layout"], "task": dict(data.get("task") or {})}


def _vec(v, n: int, field: str) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise ProblemError(field, f"expected {n} numbers, got {v!r}") from None
    if a.shape != (n,):
        raise ProblemError(field, f"expected {n} numbers, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ProblemError(field, f"must be finite, got {a.tolist()}")
    return a


def _pose(obj: Mapping, field: str) -> Pose:
    pos = _vec(obj.get("position", (0.0, 0.0, 0.0)), 3, f"{field}.position")
    R = quaternion_to_matrix(obj.get("orientation", (0.0, 0.0, 0.0, 0.0)), f"{field}.orientation")
    return Pose(position=pos.tolist(), quaternion=matrix_to_quaternion(R).tolist())


def _dims(obj: Mapping, n: int, field: str) -> np.ndarray:
    d = np.asarray(obj.get("dimensions", ()), dtype=float).reshape(-1)
    if len(d) < n:
        raise ProblemError(f"{field}.dimensions", f"needs {n} values, got {len(d)}")
    d = d[:n]
    if not np.all(np.isfinite(d)) or not np.all(d > 0):
        raise ProblemError(f"{field}.dimensions", f"must be finite and > 0, got {d.tolist()}")
    return d


# ------------------------------------------------------------------------------ request parts

def environment_object(obj: Mapping, field: str):
    """The model object (:mod:`rcdpr.model.environment`) of one request object.

    SolidPrimitive conventions: a box of full edges ``dimensions[:3]`` centred at the pose, a
    sphere of radius ``dimensions[0]``, a cylinder / capsule of height ``dimensions[0]`` and
    radius ``dimensions[1]`` along the object z axis, centred at the pose; a mesh of
    ``vertices`` / ``triangles`` in the object frame (:meth:`rcdpr.model.Mesh.from_arrays`).
    """
    if not isinstance(obj, Mapping):
        raise ProblemError(field, "must be a mapping")
    kind = obj.get("kind")
    if kind not in PRIMITIVE_KINDS:
        raise ProblemError(f"{field}.kind", f"must be one of {list(PRIMITIVE_KINDS)}, got {kind!r}")
    pose = _pose(obj, f"{field}.pose")
    name = str(obj["name"]) if obj.get("name") else None
    if kind == "box":
        return Box(type="box", name=name, pose=pose, size=_dims(obj, 3, field).tolist())
    if kind == "sphere":
        return Sphere(type="sphere", name=name, pose=pose, radius=float(_dims(obj, 1, field)[0]))
    if kind in ("cylinder", "capsule"):
        h, r = _dims(obj, 2, field)
        return (Cylinder if kind == "cylinder" else Capsule)(
            type=kind, name=name, pose=pose, p0=[0.0, 0.0, -h / 2], p1=[0.0, 0.0, h / 2],
            radius=float(r))
    return Mesh.from_arrays(obj.get("vertices", ()), obj.get("triangles", ()), name=name,
                            pose=pose, field=field)


def environment(objects) -> Environment:
    """The :class:`rcdpr.model.Environment` of a request's ``environment`` list."""
    # counted before converting each object (100,000 spheres took 78 s here)
    admission.check_count("environment", len(objects or ()), admission.MAX_OBJECTS, "objects")
    return Environment(objects=[environment_object(o, f"environment[{k}]")
                                for k, o in enumerate(objects or ())])


def _via_points(request: Mapping) -> tuple[list, np.ndarray]:
    """``(names, points (k, 3))`` of the request's via points."""
    pts = rows(request.get("via_points", ()), 3, "via_points")
    if len(pts) < 2:
        raise ProblemError("via_points", f"at least two via points are needed, got {len(pts)}")
    names = list(request.get("via_point_names") or [f"N{k}" for k in range(len(pts))])
    if len(names) != len(pts):
        raise ProblemError("via_point_names", f"has {len(names)} names for {len(pts)} via points")
    if len(set(names)) != len(names) or not all(isinstance(n, str) and n for n in names):
        raise ProblemError("via_point_names", "must be distinct non-empty strings")
    return names, pts


def _segments(request: Mapping, names: list) -> list:
    """The request's segments as pairs of via point names."""
    segs = rows(request.get("segments", ()), 2, "segments", dtype=int)
    if len(segs) == 0:
        raise ProblemError("segments", "at least one segment is needed")
    bad = np.argwhere((segs < 0) | (segs >= len(names)))
    if len(bad):
        i, c = (int(x) for x in bad[0])
        raise ProblemError(f"segments[{i}]", f"via point index {int(segs[i, c])} out of range "
                                             f"[0, {len(names)})")
    return [[names[a], names[b]] for a, b in segs]


def _sampling(request: Mapping) -> dict:
    """``{"n_points": ...}`` or ``{"spacing": ...}`` of the path (default 500 points)."""
    n_points, spacing = request.get("n_points"), request.get("spacing")
    if n_points:
        return {"n_points": int(n_points)}
    if spacing:
        if not (isinstance(spacing, (int, float)) and math.isfinite(spacing) and spacing > 0):
            raise ProblemError("spacing", f"must be a finite distance > 0 [m], got {spacing!r}")
        return {"spacing": float(spacing)}
    return {"n_points": DEFAULT_N_POINTS}


def path_section(request: Mapping) -> dict:
    """The problem's ``path`` (:class:`rcdpr.path.PathSpec` fields) of a request."""
    names, pts = _via_points(request)
    path = {"via_points": {n: p.tolist() for n, p in zip(names, pts)},
            "segments": _segments(request, names)}
    overrides = _segment_orientations(request.get("segment_orientations"), path["segments"])
    if overrides:
        path["orientations"] = overrides
    start = request.get("start")
    if start is not None:
        if isinstance(start, bool) or not isinstance(start, (int, np.integer)) or not 0 <= start < len(pts):
            raise ProblemError("start", f"via point index {start!r} out of range [0, {len(pts)})")
        path["start"] = names[int(start)]
    closed = request.get("closed")
    if closed is not None:
        path["closed"] = bool(closed)
    path.update(_sampling(request))
    return path


def _error_limits(request: Mapping, key: str):
    """A pose-error limit of eqs. 8-9 (one or three, > 0) of the request, or None."""
    v = request.get(key)
    if v is None or not len(v):
        return None
    lim = np.asarray(v, dtype=float).reshape(-1)
    if len(lim) not in (1, 3):
        raise ProblemError(key, f"expected 1 or 3 limits, got {len(lim)}")
    bad = np.flatnonzero(~(np.isfinite(lim) & (lim > 0)))
    if len(bad):
        raise ProblemError(f"{key}[{int(bad[0])}]", f"must be finite and > 0, got "
                                                    f"{float(lim[bad[0]])}")
    return float(lim[0]) if len(lim) == 1 else lim.tolist()


def task_section(request: Mapping, task: Optional[Mapping] = None) -> dict:
    """The problem's ``task``: the robot description's ``task`` with the request's values."""
    task = dict(task or {})
    if request.get("orientation") is not None:
        R = quaternion_to_matrix(request["orientation"], "orientation")
        task["orientation"] = {"quaternion": matrix_to_quaternion(R).tolist()}
    for key in ("process_wrench_min", "process_wrench_max"):
        if request.get(key) is not None:
            task[key] = _vec(request[key], 6, key).tolist()
    for key in ("position_error_max", "orientation_error_max"):
        lim = _error_limits(request, key)
        if lim is not None:
            task[key] = lim
    mass = request.get("mass")
    if mass is not None:
        if not (isinstance(mass, (int, float)) and math.isfinite(mass) and mass > 0):
            raise ProblemError("mass", f"must be a finite mass > 0 [kg], got {mass!r}")
        task["mass"] = float(mass)
    return task


def build_problem(request: Mapping[str, Any], robot_description: Mapping[str, Any]) -> Problem:
    """A :class:`rcdpr.model.Problem` from a request in ROS terms plus a robot description.

    The request's fields are checked here, each error naming its field; the obstacles become
    model objects (meshes from their arrays, no file); the path and the task are handed to the
    problem as its ``path`` and ``task`` sections, validated by the model as a problem file's
    are (errors ``path.*`` / ``task.*``).

    Parameters
    ----------
    request : mapping
        ``via_points`` : (k, 3) [m], base frame, at least 2.
        ``via_point_names`` : k names, optional (default ``N0``, ``N1``, ...).
        ``segments`` : (s, 2) int, 0-based indices into ``via_points``, at least 1.
        ``start`` : int or None, index of the first via point.
        ``closed`` : bool or None (None: the shorter of cycle and open trail).
        ``n_points`` : int or None; ``spacing`` : float [m] or None (neither: 500 points).
        ``orientation`` : quaternion ``[x, y, z, w]``, all zero = identity (default: the robot
        description's task orientation).
        ``segment_orientations`` : list of s quaternions ``[x, y, z, w]`` or None (one per
        segment; an all-zero one or None = ``orientation``): the platform orientation on that
        segment and its repeats (``path.orientations``, paper §3.4).
        ``position_error_max`` [m] / ``orientation_error_max`` [rad] : 1 or 3 limits of eqs.
        8-9, or None / empty (the robot description's).
        ``environment`` : list of objects ``{kind: box|sphere|cylinder|capsule|mesh, name,
        dimensions (SolidPrimitive order) [m], vertices (n, 3) [m], triangles (t, 3) int,
        position (3,) [m], orientation (4,)}``.
        ``process_wrench_min`` / ``process_wrench_max`` : (6,) [N, N m], weight excluded.
        ``mass`` : float [kg] or None (default: the robot description's).
        ``name`` : str, optional.
    robot_description : mapping
        ``robot``, ``layout`` and ``task`` sections (:func:`load_robot_description`).

    Returns
    -------
    Problem

    Raises
    ------
    ProblemError
        With the request field (``via_points[2]``, ``segments[0]``, ``environment[1].dimensions``)
        or the problem field (``path.*``, ``task.*``) that is wrong.
    """
    if not isinstance(request, Mapping):
        raise ProblemError("problem", "must be a mapping")
    path = path_section(request)
    task = task_section(request, robot_description.get("task"))
    env = environment(request.get("environment"))
    return parse_problem({"name": str(request.get("name") or "ros-request"),
                          "robot": robot_description["robot"],
                          "layout": robot_description["layout"],
                          "task": task, "environment": env, "path": path})


def _segment_orientations(quats, segments) -> list:
    """``path.orientations`` entries (roll/pitch/yaw) of per-segment quaternions (None: none)."""
    if quats is None or len(quats) == 0:
        return []
    if len(quats) != len(segments):
        raise ProblemError("segment_orientations", f"has {len(quats)} entries for "
                                                   f"{len(segments)} segments (give none or one "
                                                   "per segment)")
    out = []
    for k, q in enumerate(quats):
        if q is None or not np.any(np.asarray(q, dtype=float)):
            continue                             # all zero: the constant orientation
        R = quaternion_to_matrix(q, f"segment_orientations[{k}]")
        out.append({"segment": list(segments[k]), "rpy": matrix_to_rpy(R).tolist()})
    return out


def request_from_problem(problem: Problem) -> Optional[dict]:
    """The ROS-terms request of a problem whose environment has only primitives (or None).

    Inverse of :func:`build_problem` for the path, the wrench bounds and capsule/sphere/box/
    cylinder obstacles; used by tests and by clients that hold a problem file.
    """
    spec = problem.path
    if spec is None:
        return None
    names = list(spec.via_points)
    env = []
    for o in problem.environment.objects:
        if o.type == "mesh":
            return None
        d = {"kind": o.type, "name": o.name or ""}
        if o.type == "sphere":
            d.update(dimensions=[o.radius], position=o.pose.apply(o.center).tolist())
        elif o.type == "box":
            d.update(dimensions=list(map(float, o.size)), position=list(o.pose.position),
                     orientation=matrix_to_quaternion(o.pose.rotation).tolist())
        else:
            p0, p1 = o.pose.apply(o.p0), o.pose.apply(o.p1)
            axis = p1 - p0
            h = float(np.linalg.norm(axis))
            from scipy.spatial.transform import Rotation
            rot, _ = Rotation.align_vectors([axis / h], [[0.0, 0.0, 1.0]])
            d.update(dimensions=[h, o.radius], position=((p0 + p1) / 2).tolist(),
                     orientation=matrix_to_quaternion(rot.as_matrix()).tolist())
        env.append(d)
    return {"name": problem.name, "via_points": [list(spec.via_points[n]) for n in names],
            "via_point_names": names,
            "segments": [[names.index(a), names.index(b)] for a, b in spec.segments],
            "start": names.index(spec.start) if spec.start else None, "closed": spec.closed,
            "n_points": spec.n_points, "spacing": spec.spacing,
            "orientation": matrix_to_quaternion(problem.task.rotation).tolist(),
            "segment_orientations": _override_quaternions(spec),
            "position_error_max": np.asarray(problem.task.position_error_max).tolist(),
            "orientation_error_max": np.asarray(problem.task.orientation_error_max).tolist(),
            "environment": env, "mass": float(problem.task.mass),
            "process_wrench_min": problem.task.process_wrench_min.tolist(),
            "process_wrench_max": problem.task.process_wrench_max.tolist()}


def _override_quaternions(spec) -> Optional[list]:
    """One quaternion per segment of ``spec`` (None where the task orientation holds), or None."""
    if not spec.orientations:
        return None
    from rcdpr.rotations import rpy_to_matrix

    by_segment = {frozenset(o.segment): o.rpy for o in spec.orientations}
    out = []
    for a, b in spec.segments:
        rpy = by_segment.get(frozenset((a, b)))
        out.append(None if rpy is None else matrix_to_quaternion(rpy_to_matrix(rpy)).tolist())
    return out
