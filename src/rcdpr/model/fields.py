"""Shared pieces of the problem description: pydantic ValidationError -> ProblemError, field types.

The dotted-field error conversion (:func:`problem_error`) and the field types (finite floats,
fixed-length vectors, per-axis scalars, exit-point entries) used by every part of
:mod:`rcdpr.model`.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Mapping, Sequence

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, PlainSerializer, ValidationError

from rcdpr.errors import ProblemError
from rcdpr.model.expr import Expression, ExpressionError
from rcdpr.parsing import NOT_BOOL

#: Standard gravity [m/s^2] used when a task gives no ``gravity``.
DEFAULT_GRAVITY = (0.0, 0.0, -9.80665)
#: Absolute tolerance used to compare design-parameter values (duplicates, :meth:`index_of`).
VALUE_TOLERANCE = 1e-9

# Physical plausibility bounds: far beyond any cable robot (the largest built carry a few
# tonnes on cables of a few MN), far below where float64 products of the models overflow
# (stiffness 1e160 already gave wrong maps: K = sum k_i u_i u_i^T squares it in eq. 19).
#: Largest platform mass [kg].
MAX_MASS = 1.0e6
#: Largest magnitude of a gravity component [m/s^2] (Jupiter: 24.8).
MAX_GRAVITY = 100.0
#: Largest axial cable stiffness [N/m] (a 36 mm steel cable 0.1 m long: 2e9).
MAX_STIFFNESS = 1.0e10
#: Largest Young modulus [Pa] (carbon nanotubes: ~1e12).
MAX_YOUNG_MODULUS = 1.0e13
#: Largest cable tension, process-wrench force or moment [N, N m].
MAX_FORCE = 1.0e8
#: Largest motor torque [N m], gearbox ratio [-], winch / cable diameter [m].
MAX_TORQUE, MAX_GEARBOX_RATIO, MAX_DIAMETER = 1.0e6, 1.0e5, 100.0


def check_bound(value, field: str, hi: float, unit: str, what: str) -> None:
    """Refuse ``|value|`` (a number or an array) above the plausibility bound ``hi``, naming
    the field (``field[k]`` for the first offending entry of an array).
    """
    a = np.abs(np.asarray(value, dtype=float))
    bad = np.flatnonzero(a.ravel() > hi)
    if bad.size:
        k = int(bad[0])
        name = field if a.ndim == 0 else f"{field}[{k}]"
        raise ProblemError(name, f"{float(np.asarray(value, float).ravel()[k])!r} {unit} is not "
                                 f"a plausible {what} (at most {hi:g} {unit})")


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

def rows(v: Any, n: int, field: str, dtype: type = float) -> np.ndarray:
    """``v`` as a ``(k, n)`` array of finite numbers (``dtype`` int: of integers, as int64).

    The one conversion of a list of vectors of a request (via points, segments, mesh vertices
    and triangles); an error names ``field`` and, for a non-finite entry, its row
    (``field[i]``).
    """
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise ProblemError(field, f"expected a list of {n}-vectors, got {v!r:.200}") from None
    if a.size == 0:
        a = a.reshape(0, n)
    if a.ndim != 2 or a.shape[1] != n:
        raise ProblemError(field, f"expected shape (k, {n}), got {a.shape}")
    bad = np.argwhere(~np.isfinite(a))
    if len(bad):
        raise ProblemError(f"{field}[{int(bad[0][0])}]", f"must be finite, got {a[bad[0][0]].tolist()}")
    if dtype is int:
        if np.any(a != np.round(a)):
            raise ProblemError(field, "must be integers")
        return a.astype(np.int64)
    return a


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


# Number: booleans are refused (pydantic's lax mode would read ``true`` as 1.0)
FiniteFloat = Annotated[float, Field(allow_inf_nan=False), NOT_BOOL]
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False), NOT_BOOL]
NonNegativeFloat = Annotated[float, Field(ge=0, allow_inf_nan=False), NOT_BOOL]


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
