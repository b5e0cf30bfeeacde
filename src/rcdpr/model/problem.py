"""A complete problem: robot, layout, task, environment and the task path (paper §2.1, §3.1-3.5)."""

from __future__ import annotations

import ast
import os
import pathlib
from typing import Any, Mapping, Optional

import numpy as np
from pydantic import PrivateAttr, ValidationError, ValidationInfo, field_validator, model_validator

from rcdpr.errors import PathError, ProblemError
from rcdpr.model.environment import Box, Capsule, Cylinder, Environment, Sphere
from rcdpr.model.fields import _Strict, problem_error
from rcdpr.model.files import check_name, read_confined, real_path
from rcdpr.model.layout import ConfigurationSet, Layout
from rcdpr.model.robot import Robot
from rcdpr.model.task import Task
from rcdpr.parsing import MAX_YAML_BYTES, load_yaml, read_yaml_file
from rcdpr.path import Path, PathSpec, build_path

# --------------------------------------------------------------------------------------------
# path (Step IV, §3.4) — validated by rcdpr.path.PathSpec
# --------------------------------------------------------------------------------------------

def _validate_path(data: Any, where: str = ""):
    try:
        return PathSpec.model_validate(data)
    except ValidationError as exc:
        err = problem_error(exc)
    except ProblemError as exc:
        err = exc
    try:
        new = type(err)(err.field, f"{err.problem}{where}")
    except TypeError:
        new = ProblemError(err.field, f"{err.problem}{where}")
    raise new from None


# --------------------------------------------------------------------------------------------
# problem
# --------------------------------------------------------------------------------------------

class Problem(_Strict):
    """A complete problem: robot, layout, task, environment and (optionally) the path.

    Build it with :func:`load_problem` (bundled name or YAML file) or :func:`parse_problem`
    (mapping or YAML text). ``source`` is the YAML file it came from (None otherwise);
    ``path_file`` the path file named by ``path:`` (None if inline or absent).
    """

    name: str
    description: str = ""
    robot: Robot
    layout: Layout
    task: Task
    environment: Environment = Environment()
    path: Any = None

    _source: Optional[pathlib.Path] = PrivateAttr(default=None)
    _path_file: Optional[pathlib.Path] = PrivateAttr(default=None)
    _configs: Optional[ConfigurationSet] = PrivateAttr(default=None)
    _discretized: Optional[tuple] = PrivateAttr(default=None)  # (path spec, task, Path)

    @field_validator("name", "description", mode="before")
    @classmethod
    def _text(cls, value, info: ValidationInfo):
        # strict: a YAML ``!!binary`` (bytes) or a number is not a name
        if not isinstance(value, str):
            raise ProblemError("", f"must be a text, got {type(value).__name__} {value!r:.60}")
        return check_name(value, "") if info.field_name == "name" else value

    @field_validator("path", mode="before")
    @classmethod
    def _path(cls, value, info: ValidationInfo):
        if value is None:
            return None
        if isinstance(value, (str, os.PathLike)):
            base = (info.context or {}).get("base_dir") or os.getcwd()
            file = pathlib.Path(value)
            if not file.is_absolute():
                file = pathlib.Path(base) / file
            if not file.is_file():
                # an error now, not a warning: a problem without its path failed much later
                # (map, plan) with a message that did not name the file
                what = "is not a regular file" if file.exists() else "does not exist"
                raise ProblemError("", f"path file {str(file)!r} {what}; give the path "
                                       "inline or the name of an existing path YAML file "
                                       "(relative to the problem file)")
            roots = (info.context or {}).get("data_dirs")
            if roots is not None:         # resolved once: what is checked is what is read
                file = real_path(file)
            data = _read_yaml(file, roots, "")     # pydantic prefixes "path"
            if info.context is not None:
                info.context["path_file"] = file.resolve()
            return _validate_path(data, f" (in {file.name})")
        if isinstance(value, Mapping):
            return _validate_path(dict(value))
        if isinstance(value, PathSpec):
            return value
        raise ProblemError("", "must be a mapping (the path itself) or the name of a path YAML file")

    @model_validator(mode="after")
    def _cross_check(self, info: ValidationInfo):
        m = self.robot.n_cables
        n_exit = len(self.layout.exit_points)
        if n_exit != m:
            raise ProblemError("layout.exit_points", f"has {n_exit} exit points but the robot has "
                                                     f"{m} cables (robot.anchors)")
        configs = ConfigurationSet(self.layout)
        pts = configs.exit_points()
        bad = ~np.isfinite(pts)
        if np.any(bad):
            j, i, k = (int(x) for x in np.argwhere(bad)[0])
            raise ProblemError(f"layout.exit_points[{i}][{k}]",
                               f"evaluates to NaN or infinity for {configs.parameters(j)}")
        if self.layout.base_bounds is not None:
            lo, hi = self.layout.base_bounds
            out = (pts < lo - 1e-9) | (pts > hi + 1e-9)
            if np.any(out):
                j, i, k = (int(x) for x in np.argwhere(out)[0])
                raise ProblemError(f"layout.exit_points[{i}][{k}]",
                                   f"= {pts[j, i, k]!r} lies outside layout.base "
                                   f"[{lo[k]!r}, {hi[k]!r}] for {configs.parameters(j)}")
        self._configs = configs
        if self.path is not None:  # every via point is a path point: refuse it now, at load
            names = list(self.path.via_points)
            _check_outside(self.environment, [self.path.via_points[n] for n in names],
                           lambda k: (f"path.via_points.{names[k]}", ""))
        if info is not None and info.context:
            self._path_file = info.context.get("path_file")
            src = info.context.get("source")
            self._source = pathlib.Path(src).resolve() if src else None
        return self

    @property
    def source(self) -> Optional[pathlib.Path]:
        """The YAML file this problem was loaded from (None if built in memory)."""
        return self._source

    @property
    def path_file(self) -> Optional[pathlib.Path]:
        """The path YAML file named by ``path:`` (None if inline, absent or missing)."""
        return self._path_file

    def configurations(self) -> ConfigurationSet:
        """The configuration set (Step III, §3.3), cached."""
        if self._configs is None:
            self._configs = ConfigurationSet(self.layout)
        return self._configs

    def discretized_path(self) -> Path:
        """The task path discretized into ``n_P`` poses (Step IV, §3.4), cached.

        The one Problem -> Path conversion: :func:`rcdpr.path.build_path` of ``path`` at the
        task's constant rotation (``task.rotation``; segments may override it). Its
        ``positions`` (n_P, 3) [m] and ``rotations`` (n_P, 3, 3) are read-only, since the map,
        the plans and the executor all share this one object.

        Raises
        ------
        ProblemError
            Field ``path`` if the problem defines no path.
        """
        cached = self._discretized
        # keyed by the objects it was built from, so that a copy with another path or task
        # (model_copy, copy.copy) never serves the path of the original
        if cached is not None and cached[0] is self.path and cached[1] is self.task:
            return cached[2]
        if self.path is None:
            raise ProblemError("path", "the problem defines no path; give one")
        try:
            path = build_path(self.path, np.asarray(self.task.rotation, float))
        except PathError as exc:  # fields of the path spec, relative to this problem's "path"
            raise PathError(f"path.{exc.field}" if exc.field else "path", exc.problem) from None
        _check_outside(self.environment, path.positions, lambda k: _point_field(path, k))
        for a in (path.positions, path.rotations):
            a.setflags(write=False)
        self._discretized = (self.path, self.task, path)
        return path

    def canonical(self) -> dict:
        """Stable JSON-able description of everything a feasibility map depends on.

        Contains the resolved robot (anchors, stiffness, tension limits), the layout (value
        sets, constants, normalized exit-point expressions), the task (wrench bounds, gravity,
        rotation, thresholds), the environment in the world frame (meshes by the sha256 of the
        file bytes plus scale and pose) and the path. Not the name, description or file names.
        """
        r = self.robot

        def arr(a):
            return None if a is None else np.asarray(a, dtype=float).tolist()

        def expr_text(e):
            return ast.unparse(ast.parse(e.strip(), mode="eval")) if isinstance(e, str) else float(e)

        objects = []
        for o in self.environment.objects:
            d = {"type": o.type}
            if isinstance(o, Sphere):
                d.update(center=arr(o.pose.apply(o.center)), radius=o.radius)
            elif isinstance(o, (Capsule, Cylinder)):
                d.update(p0=arr(o.pose.apply(o.p0)), p1=arr(o.pose.apply(o.p1)), radius=o.radius)
            elif isinstance(o, Box):
                d.update(center=arr(o.pose.position), rotation=arr(o.pose.rotation),
                         size=arr(o.size))
            else:
                d.update(sha256=o.sha256, scale=arr(o.scale), position=arr(o.pose.position),
                         rotation=arr(o.pose.rotation))
            objects.append(d)

        path = None if self.path is None else self.path.model_dump(mode="json")
        return {
            "format": 1,
            "robot": {
                "anchors": arr(r.anchors), "cable_diameter": r.cable_diameter,
                "young_modulus": r.young_modulus, "stiffness_model": r.stiffness_model,
                "stiffness": arr(r.stiffness), "tension_min": arr(r.tension_min),
                "tension_max": arr(r.tension_max),
            },
            "layout": {
                "parameters": {n: [float(x) for x in p.values]
                               for n, p in self.layout.parameters.items()},
                "constants": {n: float(v) for n, v in self.layout.constants.items()},
                "exit_points": [[expr_text(e) for e in row] for row in self.layout.exit_points],
            },
            "task": {
                "mass": self.task.mass, "gravity": arr(self.task.gravity),
                "process_wrench_min": arr(self.task.process_wrench_min),
                "process_wrench_max": arr(self.task.process_wrench_max),
                "rotation": arr(self.task.rotation),
                "position_error_max": arr(self.task.position_error_max),
                "orientation_error_max": arr(self.task.orientation_error_max),
            },
            "environment": objects,
            "path": path,
        }


def _check_outside(env: Environment, points, field_of) -> None:
    """PathError naming the first point that lies strictly inside an obstacle.

    The platform reference point (the CoM, §2.1) of a task pose cannot be inside a solid: such a
    pose is no task, and every cable of it would be reported as colliding only much later, as
    an unreachable path point. Checked once for the via points (at load) and once for the
    discretized path (:meth:`Problem.discretized_path`); a point on the surface is allowed.

    Parameters
    ----------
    env : Environment
    points : array_like, shape (n, 3)
        World-frame points [m].
    field_of : callable(k) -> (str, str)
        Dotted field of point ``k`` and a note on where it is (may be empty).
    """
    if not env.objects:
        return
    x = np.asarray(points, dtype=float).reshape(-1, 3)
    inside = env.first_inside(x)
    bad = np.flatnonzero(inside >= 0)
    if bad.size:
        k = int(bad[0])
        field, note = field_of(k)
        more = f" ({bad.size - 1} more points are inside obstacles)" if bad.size > 1 else ""
        raise PathError(field, f"the platform point {np.round(x[k], 6).tolist()} m{note} lies "
                               f"inside {env.label(int(inside[k]))}; move it out of the "
                               f"obstacle{more}")


def _point_field(path: Path, k: int) -> tuple[str, str]:
    """Field ``path.points[k]`` of a discretized path point and the segment it lies on."""
    if path.is_via[k]:
        name = next(n for n, ks in path.via_indices.items() if k in ks)
        return f"path.points[{k}]", f" (via point {name})"
    a, b = path.segments[int(path.segment[k])]
    return f"path.points[{k}]", f" (on segment [{a}, {b}])"


def _read_yaml(file: pathlib.Path, data_dirs=None, field: Optional[str] = None) -> Any:
    """Read and parse a YAML file; with ``data_dirs`` (resolved directories) the file must lie
    inside them and is opened once by its resolved path (:func:`rcdpr.model.files.read_confined`).
    """
    if data_dirs is not None:
        raw = read_confined(file, data_dirs, str(file) if field is None else field,
                            max_bytes=MAX_YAML_BYTES)
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ProblemError(str(file), f"cannot read: {exc}") from None
        return _parse_yaml(text, str(file))
    return read_yaml_file(file, str(file))


def _parse_yaml(text: str, where: str) -> Any:
    """YAML text -> data, strictly (duplicate keys, nesting and alias expansion bounded)."""
    return load_yaml(text, where)
