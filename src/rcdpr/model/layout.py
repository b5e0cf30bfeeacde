"""Exit-point parametrization and the configuration set (Steps II-III, paper §3.2-3.3, §4.1.2).

Public contract: the configuration index order is the product of the value sets in declared
parameter order, **last parameter varying fastest** (``numpy.unravel_index(j, shape)``, C order).
"""

from __future__ import annotations

import keyword
import math
from typing import Annotated, Any, Mapping, Optional

import numpy as np
from pydantic import BeforeValidator, Field, PrivateAttr, field_validator, model_validator

from rcdpr import admission
from rcdpr.errors import ProblemError
from rcdpr.model.expr import Expression
from rcdpr.model.fields import (
    VALUE_TOLERANCE,
    EntryVec3,
    FiniteFloat,
    _is_number,
    _readonly,
    _Strict,
    _to_list,
)


def _parameter_shorthand(v: Any) -> Any:
    v = _to_list(v)
    return {"values": v} if isinstance(v, (list, tuple)) else v


def _bounded_values(v: Any) -> Any:
    if hasattr(v, "__len__"):
        admission.check_count("", len(v), admission.MAX_PARAMETER_VALUES, "values")
    return v


class Parameter(_Strict):
    """One design parameter u_v with its discrete value set [u]_v (§3.2)."""

    values: Annotated[list[FiniteFloat], Field(min_length=1), BeforeValidator(_to_list),
                      BeforeValidator(_bounded_values)]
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
        n_configs = math.prod(len(p.values) for p in self.parameters.values())
        admission.check_count("parameters", n_configs, admission.MAX_CONFIGURATIONS,
                              "configurations (the product of the value counts)")
        admission.check_memory(
            "parameters", admission.estimate_configuration_bytes(n_configs, len(self.exit_points)),
            f"the configuration set ({n_configs:,} configurations)", "use fewer values")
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
