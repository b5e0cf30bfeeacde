"""Problem description of a reconfigurable cable-driven parallel robot (paper §2.1, §3.1-3.5, §4.1).

A problem is a YAML file (format: ``docs/problem-format.md``) with five parts:

* ``robot`` — constant design parameters (Step I, §3.1): cables, platform anchor points
  :math:`b_i^p` (eqs. 25-32), cable stiffness, tension limits (eq. 5, §4.1.1);
* ``layout`` — exit-point parametrization (Step II, §3.2): named design parameters with discrete
  value sets and exit points :math:`a_{i,c}^b` written as expressions (eqs. 33-36, 41-44);
  their product is the configuration set (Step III, §3.3), see :class:`ConfigurationSet`;
* ``task`` — platform mass, process-wrench bounds (eqs. 1-2), platform orientation and the
  pose-error thresholds (eqs. 8-9) (Step IV, §3.4);
* ``environment`` — obstacles as spheres, capsules, cylinders, boxes and triangle meshes (§3.5.3);
* ``path`` — the task path (§3.4), validated by :class:`rcdpr.path.PathSpec`.

Everything is validated with pydantic (unknown fields are rejected everywhere). Every failure is
an :class:`rcdpr.errors.ProblemError` whose ``field`` is a dotted path such as
``robot.anchors[3]`` or ``layout.parameters.v1.values[2]``.

Public contract: the configuration index order is the product of the value sets in declared
parameter order, **last parameter varying fastest** (``numpy.unravel_index(j, shape)``, C order).
"""

from __future__ import annotations

import ast
import copy
import hashlib
import keyword
import math
import os
import pathlib
import warnings
from typing import Annotated, Any, Literal, Mapping, Optional, Sequence, Union

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PlainSerializer,
    PrivateAttr,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from scipy.spatial.transform import Rotation

from rcdpr.errors import ProblemError, UnknownCaseError
from rcdpr.expr import Expression, ExpressionError

__all__ = [
    "Problem", "Robot", "Motor", "Layout", "Parameter", "BaseBox", "Task", "Orientation", "Pose",
    "Environment", "Sphere", "Capsule", "Cylinder", "Box", "Mesh", "ConfigurationSet",
    "load_problem", "parse_problem", "bundled_cases", "bundled_case_path", "problem_error",
    "DEFAULT_GRAVITY", "VALUE_TOLERANCE",
]

#: Standard gravity [m/s^2] used when a task gives no ``gravity``.
DEFAULT_GRAVITY = (0.0, 0.0, -9.80665)
#: Absolute tolerance used to compare design-parameter values (duplicates, :meth:`index_of`).
VALUE_TOLERANCE = 1e-9

_CASES_DIR = pathlib.Path(__file__).resolve().parent / "cases"
_PATH_SUFFIX = ".path.yaml"


# --------------------------------------------------------------------------------------------
# validation errors -> ProblemError
# --------------------------------------------------------------------------------------------

_OBJECT_TAGS = ("sphere", "capsule", "cylinder", "box", "mesh")


def _loc_to_str(loc: Sequence[Any]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _join(prefix: str, rel: str) -> str:
    if not rel:
        return prefix
    if not prefix:
        return rel
    return prefix + rel if rel.startswith("[") else f"{prefix}.{rel}"


def _message(err: Mapping[str, Any]) -> str:
    kind = err.get("type", "")
    ctx = err.get("ctx") or {}
    if kind == "extra_forbidden":
        return "unknown field (not part of the problem format; check the spelling)"
    if kind == "missing":
        return "required field is missing"
    if kind in ("too_short", "too_long"):
        lo, hi = ctx.get("min_length"), ctx.get("max_length")
        got = ctx.get("actual_length")
        if lo is not None and lo == hi:
            return f"expected exactly {lo} entries, got {got}"
        if kind == "too_short":
            return f"expected at least {ctx.get('min_length')} entries, got {got}"
        return f"expected at most {ctx.get('max_length')} entries, got {got}"
    if kind == "finite_number":
        return "must be a finite number, got NaN or infinity"
    if kind in ("float_parsing", "float_type", "int_parsing", "int_type"):
        return f"must be a number, got {err.get('input')!r}"
    if kind in ("greater_than", "greater_than_equal"):
        return f"must be {'>' if kind == 'greater_than' else '>='} " \
               f"{ctx.get('gt', ctx.get('ge'))}, got {err.get('input')!r}"
    return str(err.get("msg", "invalid value"))


def _items_from_validation(exc: ValidationError, prefix: str = "") -> list[tuple[str, str, type]]:
    items = []
    for err in exc.errors():
        loc = list(err.get("loc", ()))
        # a discriminated union adds the tag to the location: objects[3].capsule.radius
        loc = [p for k, p in enumerate(loc)
               if not (k > 0 and isinstance(loc[k - 1], int) and p in _OBJECT_TAGS)]
        field = _join(prefix, _loc_to_str(loc))
        cause = (err.get("ctx") or {}).get("error")
        if isinstance(cause, ProblemError):
            items.append((_join(field, cause.field), cause.problem, type(cause)))
        else:
            items.append((field, _message(err), ProblemError))
    return items


def problem_error(exc: ValidationError, prefix: str = "") -> ProblemError:
    """Convert a pydantic :class:`~pydantic.ValidationError` into a :class:`ProblemError`.

    The error's ``field`` is the dotted location of the first error (list indices in brackets,
    e.g. ``robot.anchors[3]``); the message lists the other errors too. All of them are kept
    as ``(field, problem)`` pairs in the attribute ``errors``.
    """
    items = _items_from_validation(exc, prefix) or [(prefix, "invalid value", ProblemError)]
    field, problem, cls = items[0]
    if len(items) > 1:
        more = "; ".join(f"{f}: {p}" for f, p, _ in items[1:4])
        tail = f" (and {len(items) - 4} more)" if len(items) > 4 else ""
        problem = f"{problem} [also {more}{tail}]"
    try:
        err = cls(field, problem)  # keep the subclass (e.g. PathError) of the first error
    except TypeError:
        err = ProblemError(field, problem)
    err.errors = [(f, p) for f, p, _ in items]
    return err


# --------------------------------------------------------------------------------------------
# field types
# --------------------------------------------------------------------------------------------

def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def _to_list(v: Any) -> Any:
    return v.tolist() if isinstance(v, np.ndarray) else v


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _ser(a: Any) -> Any:
    return np.asarray(a).tolist() if isinstance(a, np.ndarray) else a


FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegativeFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]


def _exact_length(n: int):
    def check(v: Any) -> Any:
        v = _to_list(v)
        if isinstance(v, (list, tuple)) and len(v) != n:
            raise ProblemError("", f"expected exactly {n} entries, got {len(v)}")
        return v
    return BeforeValidator(check)


def _vector(n: int, item: Any = FiniteFloat):
    """Type of a fixed-length vector of ``n`` numbers (exact-length error message)."""
    return Annotated[list[item], _exact_length(n), PlainSerializer(_ser)]


Vec3 = _vector(3)
Vec4 = _vector(4)
Vec6 = _vector(6)


def _scalar_or_list(v: Any) -> Any:
    """A number, or a list of finite numbers (per cable / per axis); checked entry by entry."""
    v = _to_list(v)
    if _is_number(v):
        if not math.isfinite(float(v)):
            raise ProblemError("", "must be a finite number, got NaN or infinity")
        return float(v)
    if isinstance(v, (list, tuple)):
        out = []
        for k, x in enumerate(v):
            if not _is_number(x):
                raise ProblemError(f"[{k}]", f"must be a number, got {x!r}")
            if not math.isfinite(float(x)):
                raise ProblemError(f"[{k}]", "must be a finite number, got NaN or infinity")
            out.append(float(x))
        if not out:
            raise ProblemError("", "must be a number or a non-empty list of numbers")
        return out
    raise ProblemError("", f"must be a number or a list of numbers, got {v!r}")


ScalarOrList = Annotated[Any, BeforeValidator(_scalar_or_list), PlainSerializer(_ser)]


def _entry(v: Any) -> Any:
    """An exit-point coordinate: a finite number or an arithmetic expression string."""
    if _is_number(v):
        if not math.isfinite(float(v)):
            raise ProblemError("", "must be a finite number, got NaN or infinity")
        return float(v)
    if isinstance(v, str):
        try:
            Expression(v)
        except ExpressionError as exc:
            raise ProblemError("", str(exc)) from None
        return v
    raise ProblemError("", f"must be a number or an arithmetic expression string, got {v!r}")


Entry = Annotated[Any, BeforeValidator(_entry)]
EntryVec3 = Annotated[list[Entry], _exact_length(3)]


def _per_axis(value: Any, field: str, *, positive: bool) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full(3, float(a))
    if a.shape != (3,):
        raise ProblemError(field, f"expected a number or 3 entries (x, y, z), got {a.size}")
    for k in range(3):
        if positive and not a[k] > 0:
            raise ProblemError(f"{field}[{k}]", f"must be positive, got {a[k]!r}")
    return _readonly(a)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", arbitrary_types_allowed=True,
                              validate_default=True)


def _set(model: BaseModel, name: str, value: Any) -> None:
    object.__setattr__(model, name, value)


# --------------------------------------------------------------------------------------------
# orientations and poses
# --------------------------------------------------------------------------------------------

class Orientation(_Strict):
    """A constant orientation: roll/pitch/yaw or a quaternion (default identity).

    ``rpy = [roll, pitch, yaw]`` [rad] are extrinsic rotations about x, y, z of the base frame,
    i.e. ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (ROS REP-103). ``quaternion = [x, y, z, w]``
    (scalar last, as geometry_msgs/Quaternion); it is normalized and must be non-zero.
    """

    rpy: Optional[Vec3] = None
    quaternion: Optional[Vec4] = None

    @model_validator(mode="after")
    def _check(self):
        if self.rpy is not None and self.quaternion is not None:
            raise ProblemError("quaternion", "give either rpy or quaternion, not both")
        if self.quaternion is not None:
            q = np.asarray(self.quaternion, dtype=float)
            if not np.linalg.norm(q) > 1e-9:
                raise ProblemError("quaternion", "must be non-zero (it is normalized)")
        return self

    @property
    def rotation(self) -> np.ndarray:
        """Rotation matrix ``R``, shape (3, 3)."""
        if self.quaternion is not None:
            return Rotation.from_quat(self.quaternion).as_matrix()
        if self.rpy is not None:
            return Rotation.from_euler("xyz", self.rpy).as_matrix()
        return np.eye(3)


class Pose(Orientation):
    """Placement of an object: ``position`` [m] plus an orientation (rpy or quaternion)."""

    position: Vec3 = [0.0, 0.0, 0.0]

    def apply(self, points: Any) -> np.ndarray:
        """Map points from the object frame to the world frame, shape (..., 3) -> (..., 3)."""
        p = np.asarray(points, dtype=float)
        return p @ self.rotation.T + np.asarray(self.position, dtype=float)


# --------------------------------------------------------------------------------------------
# robot (Step I, §3.1, §4.1.1)
# --------------------------------------------------------------------------------------------

class Motor(_Strict):
    """Motorization of the winches (§3.1, §4.1.1)."""

    torque: PositiveFloat                      # tau_M [N m]
    nominal_speed_rpm: Optional[PositiveFloat] = None   # omega_M [rpm], informative only
    gearbox_ratio: PositiveFloat               # rho_R [-]
    winch_diameter: PositiveFloat              # phi_W [m]

    @property
    def tension_max(self) -> float:
        """tau_max2 = 2 rho_R tau_M / phi_W [N] (§4.1.1)."""
        return 2.0 * self.gearbox_ratio * self.torque / self.winch_diameter


class Robot(_Strict):
    """Constant design parameters (Step I, §3.1).

    After validation the array attributes are read-only float arrays: ``anchors`` (m, 3) [m],
    ``stiffness`` (m,) [N/m] (``None`` for ``EA_over_length``), ``tension_min`` and
    ``tension_max`` (m,) [N].
    """

    n_cables: Optional[Annotated[int, Field(ge=1)]] = None
    anchors: Annotated[list[Vec3], Field(min_length=1), BeforeValidator(_to_list)]
    cable_diameter: PositiveFloat
    young_modulus: Optional[PositiveFloat] = None
    stiffness_model: Literal["constant", "EA_over_length"] = "constant"
    stiffness: Optional[ScalarOrList] = None
    tension_min: ScalarOrList = 0.0
    tension_max: Optional[ScalarOrList] = None
    structural_tension_max: Optional[PositiveFloat] = None
    tension_safety_factor: Optional[Annotated[float, Field(ge=1, allow_inf_nan=False)]] = None
    motor: Optional[Motor] = None

    @model_validator(mode="after")
    def _derive(self):
        anchors = np.asarray(self.anchors, dtype=float)
        m = anchors.shape[0]
        if self.n_cables is not None and self.n_cables != m:
            raise ProblemError("anchors", f"has {m} rows but n_cables is {self.n_cables}")
        _set(self, "n_cables", m)
        _set(self, "anchors", _readonly(anchors))

        # two anchor points closer than the cable diameter would make the cables collide (eq. 7)
        d = np.linalg.norm(anchors[:, None, :] - anchors[None, :, :], axis=-1)
        d[np.tril_indices(m)] = np.inf
        if np.any(d < self.cable_diameter):
            i, j = np.unravel_index(np.argmin(d), d.shape)
            raise ProblemError(
                f"anchors[{j}]", f"is {d[i, j] * 1e3:.4g} mm from robot.anchors[{i}], closer than "
                f"the cable diameter {self.cable_diameter * 1e3:.4g} mm")
        if not np.sum(anchors ** 2) > 0:
            raise ProblemError("anchors", "all anchors at the platform origin: the radius of "
                                          "gyration (eqs. 20-21) would be zero")

        def per_cable(value, name):
            a = np.asarray(value, dtype=float)
            if a.ndim == 0:
                a = np.full(m, float(a))
            if a.shape != (m,):
                raise ProblemError(name, f"expected a number or {m} entries (one per cable), "
                                         f"got {a.size}")
            return a

        if self.stiffness_model == "constant":
            if self.stiffness is None:
                raise ProblemError("stiffness", "required when stiffness_model is 'constant'")
            k = per_cable(self.stiffness, "stiffness")
            for i in range(m):
                if not k[i] > 0:
                    raise ProblemError(f"stiffness[{i}]", f"must be positive [N/m], got {k[i]!r}")
            _set(self, "stiffness", _readonly(k))
        else:
            if self.stiffness is not None:
                raise ProblemError("stiffness", "not used with stiffness_model 'EA_over_length' "
                                                "(k_i = E A / l_i); remove it")
            if self.young_modulus is None:
                raise ProblemError("young_modulus", "required when stiffness_model is "
                                                    "'EA_over_length'")

        tmin = per_cable(self.tension_min, "tension_min")
        for i in range(m):
            if tmin[i] < 0:
                raise ProblemError(f"tension_min[{i}]", f"must be >= 0 [N], got {tmin[i]!r}")

        derived = self.motor is not None or self.structural_tension_max is not None
        if self.tension_safety_factor is not None and self.structural_tension_max is None:
            raise ProblemError("tension_safety_factor", "needs structural_tension_max")
        if self.tension_max is not None:
            if derived:
                raise ProblemError("tension_max", "give either tension_max or the data it is "
                                                  "computed from (motor, structural_tension_max), "
                                                  "not both")
            tmax = per_cable(self.tension_max, "tension_max")
        elif derived:
            limits = [x for x in (self.tension_max1, self.tension_max2) if x is not None]
            tmax = np.full(m, min(limits))  # tau_max = min(tau_max1, tau_max2), eq. 5
        else:
            raise ProblemError("tension_max", "required: give tension_max, or motor and/or "
                                              "structural_tension_max")
        name = "tension_max" if self.tension_max is not None else "tension_max (computed)"
        for i in range(m):
            if not tmax[i] > 0:
                raise ProblemError(f"{name}[{i}]", f"must be positive [N], got {tmax[i]!r}")
            if not tmax[i] > tmin[i]:
                raise ProblemError(f"{name}[{i}]", f"must exceed tension_min[{i}] = {tmin[i]!r}")
        _set(self, "tension_min", _readonly(tmin))
        _set(self, "tension_max", _readonly(tmax))
        return self

    @property
    def tension_max1(self) -> Optional[float]:
        """Structural limit tau_max1 = structural_tension_max / k_s1 [N] (§3.5.1), or None."""
        if self.structural_tension_max is None:
            return None
        return self.structural_tension_max / (self.tension_safety_factor or 1.0)

    @property
    def tension_max2(self) -> Optional[float]:
        """Motor limit tau_max2 = 2 rho_R tau_M / phi_W [N] (§4.1.1), or None."""
        return None if self.motor is None else self.motor.tension_max

    @property
    def cable_area(self) -> float:
        """Cable cross-section A = pi phi_c^2 / 4 [m^2]."""
        return math.pi * self.cable_diameter ** 2 / 4.0

    @property
    def radius_of_gyration(self) -> float:
        """r_g with r_g^2 = (1/m) sum_i ||b_i^p||^2 [m], the normalization of eqs. 20-21."""
        return float(np.sqrt(np.mean(np.sum(np.asarray(self.anchors) ** 2, axis=1))))

    def cable_stiffness(self, lengths: Any) -> np.ndarray:
        """Axial stiffness k_i of every cable [N/m] (§2.3).

        Parameters
        ----------
        lengths : array_like, shape (..., m)
            Cable lengths l_i [m]; must be positive and finite for ``EA_over_length``.

        Returns
        -------
        ndarray, shape (..., m)
            ``stiffness`` broadcast (model ``constant``) or ``E A / l_i`` with
            ``A = pi phi_c^2 / 4`` (model ``EA_over_length``).
        """
        lengths = np.asarray(lengths, dtype=float)
        m = self.n_cables
        if lengths.ndim == 0 or lengths.shape[-1] != m:
            raise ProblemError("lengths", f"expected shape (..., {m}), got {lengths.shape}")
        if self.stiffness_model == "constant":
            return np.broadcast_to(self.stiffness, lengths.shape).copy()
        if not np.all(np.isfinite(lengths) & (lengths > 0)):
            raise ProblemError("lengths", "must be positive and finite [m] for the "
                                          "'EA_over_length' stiffness model")
        return self.young_modulus * self.cable_area / lengths


# --------------------------------------------------------------------------------------------
# layout (Steps II-III, §3.2-3.3, §4.1.2)
# --------------------------------------------------------------------------------------------

def _parameter_shorthand(v: Any) -> Any:
    v = _to_list(v)
    return {"values": v} if isinstance(v, (list, tuple)) else v


class Parameter(_Strict):
    """One design parameter u_v with its discrete value set [u]_v (§3.2)."""

    values: Annotated[list[FiniteFloat], Field(min_length=1), BeforeValidator(_to_list)]
    description: str = ""
    unit: str = "m"

    @field_validator("values")
    @classmethod
    def _no_duplicates(cls, values):
        a = np.asarray(values, dtype=float)
        order = np.argsort(a, kind="stable")
        gaps = np.diff(a[order])
        close = np.nonzero(gaps <= VALUE_TOLERANCE)[0]
        if close.size:
            i, j = sorted((int(order[close[0]]), int(order[close[0] + 1])))
            raise ProblemError(f"[{j}]", f"duplicate value {a[j]!r} (same as entry {i})")
        return values


ParameterField = Annotated[Parameter, BeforeValidator(_parameter_shorthand)]


class BaseBox(_Strict):
    """Axis-aligned box of the robot base frame [m]; entries may use layout constants."""

    min: EntryVec3
    max: EntryVec3


def _check_name(name: Any, field: str) -> None:
    if not isinstance(name, str) or not name.isidentifier() or keyword.iskeyword(name):
        raise ProblemError(field, f"{name!r} is not a valid name (letters, digits, underscore; "
                                  "not starting with a digit)")


class Layout(_Strict):
    """Exit-point parametrization (Step II, §3.2) and, through it, the configuration set.

    ``exit_points[i]`` is :math:`a_{i,c}^b` (eqs. 33-36, 41-44): three numbers or expressions
    over the names of ``parameters`` and ``constants``.
    """

    constants: dict[str, FiniteFloat] = {}
    parameters: Annotated[dict[str, ParameterField], Field(min_length=1)]
    exit_points: Annotated[list[EntryVec3], Field(min_length=1)]
    base: Optional[BaseBox] = None

    @model_validator(mode="after")
    def _check_names(self):
        for name in self.constants:
            _check_name(name, f"constants.{name}")
        for name in self.parameters:
            _check_name(name, f"parameters.{name}")
            if name in self.constants:
                raise ProblemError(f"parameters.{name}", "has the same name as a constant")
        known = set(self.constants) | set(self.parameters)
        compiled = []
        for i, point in enumerate(self.exit_points):
            row = []
            for k, entry in enumerate(point):
                if isinstance(entry, str):
                    expr = Expression(entry)
                    unknown = sorted(expr.names - known)
                    if unknown:
                        raise ProblemError(
                            f"exit_points[{i}][{k}]",
                            f"unknown name {unknown[0]!r} in {entry!r}; known names: "
                            f"{', '.join(list(self.parameters) + list(self.constants))}")
                    row.append(expr)
                else:
                    row.append(float(entry))
            compiled.append(row)
        self._compiled = compiled
        if self.base is not None:
            lo = self._constant_vector(self.base.min, "base.min")
            hi = self._constant_vector(self.base.max, "base.max")
            for k in range(3):
                if not hi[k] > lo[k]:
                    raise ProblemError(f"base.max[{k}]", f"must exceed base.min[{k}] = {lo[k]!r}")
            self._base = (lo, hi)
        else:
            self._base = None
        return self

    _compiled: list = PrivateAttr(default_factory=list)
    _base: Any = PrivateAttr(default=None)

    def _constant_vector(self, entries, field) -> np.ndarray:
        out = np.empty(3)
        for k, entry in enumerate(entries):
            if isinstance(entry, str):
                expr = Expression(entry)
                unknown = sorted(expr.names - set(self.constants))
                if unknown:
                    raise ProblemError(f"{field}[{k}]", f"unknown name {unknown[0]!r} in {entry!r}"
                                                        f" (only constants may be used here)")
                out[k] = float(expr(self.constants))
            else:
                out[k] = float(entry)
            if not np.isfinite(out[k]):
                raise ProblemError(f"{field}[{k}]", "evaluates to NaN or infinity")
        return out

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(self.parameters)

    @property
    def base_bounds(self) -> Optional[tuple[np.ndarray, np.ndarray]]:
        """``(min (3,), max (3,))`` of the base box [m], or None if not given."""
        return None if self._base is None else (self._base[0].copy(), self._base[1].copy())

    def evaluate_exit_points(self, params: np.ndarray) -> np.ndarray:
        """Exit points for a batch of design-parameter vectors.

        Parameters
        ----------
        params : ndarray, shape (n, n_v)
            Design-parameter vectors x_j, columns in declared parameter order.

        Returns
        -------
        ndarray, shape (n, m, 3)
            a_{i,c}^b in the base frame [m] (eqs. 33-36 / 41-44 for the bundled cases).
        """
        params = np.asarray(params, dtype=float)
        n = params.shape[0]
        env = dict(self.constants)
        for v, name in enumerate(self.parameters):
            env[name] = params[:, v]
        out = np.empty((n, len(self._compiled), 3))
        for i, row in enumerate(self._compiled):
            for k, entry in enumerate(row):
                out[:, i, k] = entry(env) if isinstance(entry, Expression) else entry
        return out


class ConfigurationSet:
    """The configuration set of Step III (§3.3): product of the design-parameter value sets.

    Index order (public contract): product in declared parameter order, last parameter varying
    fastest, i.e. ``parameters(j)`` uses ``numpy.unravel_index(j, shape)`` in C order, the order
    of ``itertools.product(*parameter_values)``.

    Attributes
    ----------
    parameter_names : tuple of str
    parameter_values : tuple of ndarray
        Value set [u]_v of every parameter, in declared order (read-only).
    shape : tuple of int
        ``(eps_1, ..., eps_nv)``; ``n_configs = prod(shape)``.
    n_configs, n_cables : int
    """

    def __init__(self, layout: Layout):
        self._layout = layout
        self.parameter_names = tuple(layout.parameters)
        self.parameter_values = tuple(_readonly(p.values) for p in layout.parameters.values())
        self.shape = tuple(len(v) for v in self.parameter_values)
        self.n_configs = int(np.prod(self.shape, dtype=np.int64))
        self.n_cables = len(layout.exit_points)
        self._all: Optional[np.ndarray] = None
        self._distinct = None

    def __len__(self) -> int:
        return self.n_configs

    def __repr__(self) -> str:
        dims = " x ".join(f"{n}={len(v)}" for n, v in zip(self.parameter_names, self.parameter_values))
        return f"ConfigurationSet({dims}, n_configs={self.n_configs}, n_cables={self.n_cables})"

    def _indices(self, indices, field="indices") -> np.ndarray:
        idx = np.asarray(indices)
        if idx.dtype == bool or not np.issubdtype(idx.dtype, np.integer):
            if idx.size and not (np.issubdtype(idx.dtype, np.floating)
                                 and np.all(np.mod(idx, 1) == 0)):
                raise ProblemError(field, "configuration indices must be integers")
            idx = idx.astype(np.int64)
        bad = (idx < 0) | (idx >= self.n_configs)
        if np.any(bad):
            raise ProblemError(field, f"configuration index {int(idx[bad].flat[0])} out of range "
                                      f"0 .. {self.n_configs - 1}")
        return idx

    def parameter_array(self, indices: Any = None) -> np.ndarray:
        """Design-parameter vectors x_j (§3.3).

        Parameters
        ----------
        indices : int or array_like of int, shape (n,), optional
            Configuration indices; all configurations when omitted.

        Returns
        -------
        ndarray, shape (n, n_v) (or (n_v,) for a scalar index)
        """
        if indices is None:
            grids = np.meshgrid(*self.parameter_values, indexing="ij")
            return np.stack([g.ravel() for g in grids], axis=-1)
        idx = self._indices(indices)
        sub = np.unravel_index(idx, self.shape)
        return np.stack([vals[s] for vals, s in zip(self.parameter_values, sub)], axis=-1)

    def parameters(self, index: int) -> dict[str, float]:
        """The design parameters ``{name: value}`` of configuration ``index``."""
        idx = self._indices(index, "index")
        if idx.ndim != 0:
            raise ProblemError("index", "expected a single configuration index")
        return {n: float(x) for n, x in zip(self.parameter_names, self.parameter_array(idx))}

    def exit_points(self, indices: Any = None) -> np.ndarray:
        """Exit points a_{i,c}^b of configurations (eqs. 33-36 / 41-44) [m], base frame.

        Parameters
        ----------
        indices : int or array_like of int, shape (n,), optional
            Configuration indices; all configurations when omitted.

        Returns
        -------
        ndarray, shape (n, m, 3) (or (m, 3) for a scalar index); read-only when ``indices``
        is omitted.
        """
        if indices is None:
            if self._all is None:
                self._all = _readonly(self._layout.evaluate_exit_points(self.parameter_array()))
            return self._all
        idx = self._indices(indices)
        if self._all is not None:
            return self._all[idx]
        flat = idx.reshape(-1)
        out = self._layout.evaluate_exit_points(self.parameter_array(flat))
        return out.reshape(idx.shape + out.shape[1:])

    def index_of(self, params: Mapping[str, float]) -> int:
        """Configuration index of a full design-parameter assignment.

        Values are matched within :data:`VALUE_TOLERANCE` (1e-9).

        Raises
        ------
        ProblemError
            For an unknown or missing parameter name, or a value not in its value set.
        """
        if not isinstance(params, Mapping):
            raise ProblemError("parameters", "expected a mapping {name: value}")
        for name in params:
            if name not in self.parameter_names:
                raise ProblemError(f"parameters.{name}", "unknown design parameter; known: "
                                                         f"{', '.join(self.parameter_names)}")
        sub = []
        for name, vals in zip(self.parameter_names, self.parameter_values):
            if name not in params:
                raise ProblemError(f"parameters.{name}", "missing (every design parameter "
                                                         "needs a value)")
            x = params[name]
            if not _is_number(x) or not math.isfinite(float(x)):
                raise ProblemError(f"parameters.{name}", f"must be a finite number, got {x!r}")
            hit = np.nonzero(np.abs(vals - float(x)) <= VALUE_TOLERANCE)[0]
            if hit.size == 0:
                raise ProblemError(f"parameters.{name}", f"value {x!r} is not in its value set "
                                                         f"{[float(v) for v in vals]}")
            sub.append(int(hit[0]))
        return int(np.ravel_multi_index(tuple(sub), self.shape))

    def distinct_exit_points(self) -> tuple[list[np.ndarray], np.ndarray]:
        """Distinct exit-point locations of every cable over the configuration set.

        Returns
        -------
        points : list of m ndarrays, shape (u_c, 3)
            Unique locations of cable c (sorted lexicographically) [m].
        inverse : ndarray of int, shape (n_configs, m)
            ``points[c][inverse[j, c]] == exit_points()[j, c]``.
        """
        if self._distinct is None:
            a = self.exit_points()
            points, inverse = [], np.empty((self.n_configs, self.n_cables), dtype=np.int64)
            for c in range(self.n_cables):  # loop over cables only (m), not configurations
                u, inv = np.unique(a[:, c, :], axis=0, return_inverse=True)
                points.append(_readonly(u))
                inverse[:, c] = inv.reshape(-1)
            inverse.setflags(write=False)
            self._distinct = (points, inverse)
        return self._distinct


# --------------------------------------------------------------------------------------------
# task (Step IV, §3.4, §3.5.4, §4.1.3)
# --------------------------------------------------------------------------------------------

class Task(_Strict):
    """Task data: mass, wrench bounds (eqs. 1-2), orientation, pose-error thresholds (eqs. 8-9).

    After validation ``gravity`` (3,), ``process_wrench_min`` / ``process_wrench_max`` (6,)
    [N, N m] and ``position_error_max`` [m] / ``orientation_error_max`` [rad] (3,) are
    read-only arrays. ``rotation`` is the (3, 3) matrix of ``orientation``.
    """

    mass: PositiveFloat
    gravity: Vec3 = list(DEFAULT_GRAVITY)
    process_wrench_min: Vec6 = [0.0] * 6
    process_wrench_max: Vec6 = [0.0] * 6
    orientation: Orientation = Orientation()
    position_error_max: ScalarOrList
    orientation_error_max: ScalarOrList

    @model_validator(mode="after")
    def _derive(self):
        lo = np.asarray(self.process_wrench_min, dtype=float)
        hi = np.asarray(self.process_wrench_max, dtype=float)
        for k in range(6):
            if lo[k] > hi[k]:
                raise ProblemError(f"process_wrench_max[{k}]",
                                   f"{hi[k]!r} is below process_wrench_min[{k}] = {lo[k]!r}")
        _set(self, "gravity", _readonly(self.gravity))
        _set(self, "process_wrench_min", _readonly(lo))
        _set(self, "process_wrench_max", _readonly(hi))
        _set(self, "position_error_max",
             _per_axis(self.position_error_max, "position_error_max", positive=True))
        _set(self, "orientation_error_max",
             _per_axis(self.orientation_error_max, "orientation_error_max", positive=True))
        return self

    @property
    def rotation(self) -> np.ndarray:
        """Constant platform orientation R, shape (3, 3)."""
        return self.orientation.rotation

    def weight_wrench(self) -> np.ndarray:
        """Weight wrench w_g = [m g; 0] [N, N m], shape (6,) (moment zero about the CoM)."""
        return np.concatenate([self.mass * np.asarray(self.gravity), np.zeros(3)])

    def process_wrench_vertices(self) -> np.ndarray:
        """Vertices of the process-wrench box of eqs. 1-2 (weight excluded), shape (n_pv, 6).

        Components with ``min == max`` collapse, so the box has ``2 ** n_free`` vertices, in
        ``itertools.product`` order over the components (min before max).
        """
        lo, hi = np.asarray(self.process_wrench_min), np.asarray(self.process_wrench_max)
        axes = [np.array([lo[k]]) if lo[k] == hi[k] else np.array([lo[k], hi[k]]) for k in range(6)]
        grids = np.meshgrid(*axes, indexing="ij")
        return np.stack([g.ravel() for g in grids], axis=-1)

    def required_wrench_vertices(self) -> np.ndarray:
        """Vertices of the required wrench set [w_e]_r: w_g + process vertices, shape (n_v, 6).

        This is the hyper-rectangle tested for inclusion in the available wrench set (eq. 6).
        """
        return self.weight_wrench() + self.process_wrench_vertices()


# --------------------------------------------------------------------------------------------
# environment (Step IV, §3.5.3)
# --------------------------------------------------------------------------------------------

class _Object(_Strict):
    name: Optional[str] = None
    pose: Pose = Pose()


class Sphere(_Object):
    """Sphere of ``radius`` [m] centred at ``center`` (object frame)."""

    type: Literal["sphere"]
    center: Vec3 = [0.0, 0.0, 0.0]
    radius: PositiveFloat


class Capsule(_Object):
    """Capsule (segment ``p0``-``p1`` swept by a ball of ``radius``) [m], object frame."""

    type: Literal["capsule"]
    p0: Vec3
    p1: Vec3
    radius: PositiveFloat


class Cylinder(_Object):
    """Finite cylinder with flat ends, axis ``p0``-``p1`` (object frame), ``radius`` [m]."""

    type: Literal["cylinder"]
    p0: Vec3
    p1: Vec3
    radius: PositiveFloat

    @model_validator(mode="after")
    def _length(self):
        if not np.linalg.norm(np.subtract(self.p1, self.p0)) > 0:
            raise ProblemError("p1", "must differ from p0 (a cylinder needs a length)")
        return self


class Box(_Object):
    """Box of full edge lengths ``size`` [m], centred at the pose position."""

    type: Literal["box"]
    size: _vector(3, PositiveFloat)


class Mesh(_Object):
    """Triangle mesh from ``file`` (relative to the problem file), scaled then posed.

    Loaded with trimesh at validation time; ``sha256`` is the digest of the file bytes.
    """

    type: Literal["mesh"]
    file: str
    scale: Union[PositiveFloat, _vector(3, PositiveFloat)] = 1.0

    _resolved: Optional[pathlib.Path] = PrivateAttr(default=None)
    _sha256: str = PrivateAttr(default="")
    _local: Any = PrivateAttr(default=None)

    @model_validator(mode="after")
    def _load(self, info: ValidationInfo):
        import trimesh

        base = (info.context or {}).get("base_dir") if info is not None else None
        path = pathlib.Path(self.file)
        if not path.is_absolute():
            path = pathlib.Path(base or os.getcwd()) / path
        if not path.is_file():
            raise ProblemError("file", f"mesh file {str(path)!r} does not exist")
        data = path.read_bytes()
        try:
            mesh = trimesh.load(path, force="mesh")
        except Exception as exc:  # trimesh raises many types for unreadable files
            raise ProblemError("file", f"cannot read mesh {str(path)!r}: {exc}") from None
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise ProblemError("file", f"{str(path)!r} contains no triangles")
        if not np.all(np.isfinite(mesh.vertices)):
            raise ProblemError("file", f"{str(path)!r} has non-finite vertices")
        mesh = mesh.copy()
        mesh.apply_scale(self.scale if _is_number(self.scale) else np.asarray(self.scale))
        self._resolved = path.resolve()
        self._sha256 = hashlib.sha256(data).hexdigest()
        self._local = mesh
        return self

    @property
    def path(self) -> Optional[pathlib.Path]:
        return self._resolved

    @property
    def sha256(self) -> str:
        return self._sha256

    def world_mesh(self):
        """The mesh in the world frame (a new :class:`trimesh.Trimesh`)."""
        mesh = self._local.copy()
        T = np.eye(4)
        T[:3, :3] = self.pose.rotation
        T[:3, 3] = self.pose.position
        mesh.apply_transform(T)
        return mesh


EnvironmentObject = Annotated[Union[Sphere, Capsule, Cylinder, Box, Mesh],
                              Field(discriminator="type")]


class Environment(_Strict):
    """Obstacles of the workspace (§3.5.3); the accessors return world-frame arrays."""

    objects: list[EnvironmentObject] = []

    def _of(self, kind):
        return [o for o in self.objects if isinstance(o, kind)]

    def spheres(self) -> tuple[np.ndarray, np.ndarray]:
        """``center (n, 3)`` [m], ``radius (n,)`` [m]."""
        objs = self._of(Sphere)
        c = np.array([o.pose.apply(o.center) for o in objs]).reshape(-1, 3)
        return c, np.array([o.radius for o in objs], dtype=float)

    def _segments(self, kind):
        objs = self._of(kind)
        p0 = np.array([o.pose.apply(o.p0) for o in objs]).reshape(-1, 3)
        p1 = np.array([o.pose.apply(o.p1) for o in objs]).reshape(-1, 3)
        return p0, p1, np.array([o.radius for o in objs], dtype=float)

    def capsules(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``p0 (n, 3)``, ``p1 (n, 3)`` segment end points [m], ``radius (n,)`` [m]."""
        return self._segments(Capsule)

    def cylinders(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``p0 (n, 3)``, ``p1 (n, 3)`` centres of the flat ends [m], ``radius (n,)`` [m]."""
        return self._segments(Cylinder)

    def boxes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``center (n, 3)`` [m], ``rotation (n, 3, 3)`` (box to world), ``half_extents (n, 3)``."""
        objs = self._of(Box)
        c = np.array([o.pose.position for o in objs], dtype=float).reshape(-1, 3)
        R = np.array([o.pose.rotation for o in objs], dtype=float).reshape(-1, 3, 3)
        h = np.array([o.size for o in objs], dtype=float).reshape(-1, 3) / 2.0
        return c, R, h

    def meshes(self) -> list:
        """Triangle meshes (:class:`trimesh.Trimesh`) already transformed to the world frame."""
        return [o.world_mesh() for o in self._of(Mesh)]


# --------------------------------------------------------------------------------------------
# path (Step IV, §3.4) — validated by rcdpr.path.PathSpec
# --------------------------------------------------------------------------------------------

def _path_spec_class():
    try:
        from rcdpr.path import PathSpec
    except ModuleNotFoundError as exc:
        if exc.name != "rcdpr.path":
            raise
        return None
    return PathSpec


def _validate_path(data: Any, where: str = ""):
    PathSpec = _path_spec_class()
    if PathSpec is None:
        return copy.deepcopy(data)  # rcdpr.path not written yet: keep the raw mapping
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
                # The bundled path files are written separately; a problem without its path is
                # still usable for everything but the map, so warn instead of failing.
                warnings.warn(f"path: file {str(file)!r} does not exist; path set to None",
                              RuntimeWarning, stacklevel=2)
                if info.context is not None:
                    info.context["path_file"] = None
                return None
            data = _read_yaml(file)
            if info.context is not None:
                info.context["path_file"] = file.resolve()
            return _validate_path(data, f" (in {file.name})")
        if isinstance(value, Mapping):
            return _validate_path(dict(value))
        PathSpec = _path_spec_class()
        if PathSpec is not None and isinstance(value, PathSpec):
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

        path = self.path
        if path is not None and hasattr(path, "model_dump"):
            path = path.model_dump(mode="json")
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
            "path": _jsonable(path),
        }


def _jsonable(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return x


# --------------------------------------------------------------------------------------------
# loading
# --------------------------------------------------------------------------------------------

def _read_yaml(file: pathlib.Path) -> Any:
    try:
        text = file.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ProblemError(str(file), "file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ProblemError(str(file), f"cannot read: {exc}") from None
    return _parse_yaml(text, str(file))


def _parse_yaml(text: str, where: str) -> Any:
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        what = getattr(exc, "problem", None) or str(exc)
        raise ProblemError(where, f"YAML syntax error{at}: {what}") from None


def parse_problem(data: Union[Mapping[str, Any], str], *, base_dir: Union[str, os.PathLike, None] = None,
                  source: Union[str, os.PathLike, None] = None) -> Problem:
    """Validate a problem given as a mapping or as YAML text.

    Parameters
    ----------
    data : mapping or str
        The problem (YAML text is parsed with ``yaml.safe_load``).
    base_dir : path-like, optional
        Directory that relative mesh and path files are resolved against (default: the
        directory of ``source``, else the current directory).
    source : path-like, optional
        The file the data came from (reported by :attr:`Problem.source`).

    Raises
    ------
    ProblemError
        With the dotted field name of the first error.
    """
    where = str(source) if source is not None else "problem"
    if isinstance(data, str):
        data = _parse_yaml(data, where)
    if not isinstance(data, Mapping):
        raise ProblemError(where, "the problem must be a YAML mapping with the keys name, robot, "
                                  "layout, task, environment, path")
    if base_dir is None and source is not None:
        base_dir = pathlib.Path(source).resolve().parent
    context = {"base_dir": str(base_dir) if base_dir is not None else None,
               "source": str(source) if source is not None else None}
    try:
        return Problem.model_validate(dict(data), context=context)
    except ValidationError as exc:
        raise problem_error(exc) from None


def bundled_cases() -> list[str]:
    """Names of the bundled problems (``rcdpr/cases/*.yaml`` without the ``*.path.yaml``)."""
    names = [p.name[:-5] for p in _CASES_DIR.iterdir()
             if p.name.endswith(".yaml") and not p.name.endswith(_PATH_SUFFIX)]
    return sorted(names)


def bundled_case_path(name: str) -> pathlib.Path:
    """File of a bundled case (raises :class:`UnknownCaseError`)."""
    if name not in bundled_cases():
        raise UnknownCaseError("case", f"unknown case {name!r}; bundled cases: "
                                       f"{', '.join(bundled_cases())}")
    return _CASES_DIR / f"{name}.yaml"


def load_problem(case: Union[str, os.PathLike]) -> Problem:
    """Load a bundled case by name (``"tubular-outer"``) or a problem YAML file.

    Raises
    ------
    UnknownCaseError
        If ``case`` is neither a bundled name nor an existing file.
    ProblemError
        For a YAML syntax error or an invalid problem (dotted field name).
    """
    text = os.fspath(case)
    if not isinstance(case, os.PathLike) and text in bundled_cases():
        file = bundled_case_path(text)
    else:
        file = pathlib.Path(text).expanduser()
        if not file.is_file():
            raise UnknownCaseError("case", f"{text!r} is neither a bundled case nor an existing "
                                           f"file; bundled cases: {', '.join(bundled_cases())}")
    data = _read_yaml(file)
    return parse_problem(data if data is not None else {}, source=file)
