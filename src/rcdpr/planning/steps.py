"""Plan steps: the typed records of a plan, and their layout per path point (shared by the
verification, the sequencing and the executor's trajectory).

A plan's ``steps`` (:class:`PlanStep`, in :class:`rcdpr.planning.Plan`) are ordered point
ranges ``first .. last`` (inclusive, 0-based) with a global configuration index ``config``;
they must cover the path ``0 .. n_P - 1`` in order without gaps. The reconfiguration into step
``k >= 1`` happens at its first point (``docs/planning.md``, Step IX convention); its
:class:`ExitPointChange` list says which exit points ``A_i`` move (paper §3.8, eq. 17).

In a plan file (``plan.json``, :meth:`PlanStep.to_dict`) a step is ``{"first", "last",
"config", "parameters", "changes": [{"cable", "from", "to"}, ...]}``; :func:`steps_of`
converts such dictionaries once, where a plan dictionary enters.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from rcdpr.errors import ProblemError

__all__ = ["ExitPointChange", "PlanStep", "step_table", "point_configs", "steps_of"]


def _xyz(v, field: str) -> tuple:
    try:
        out = tuple(float(x) for x in v)
    except (TypeError, ValueError):
        out = ()
    if len(out) != 3:
        raise ProblemError(field, f"must be a 3-vector [m], got {v!r}")
    return out


@dataclass(frozen=True)
class ExitPointChange:
    """One exit point moved by a reconfiguration: cable ``cable`` goes from ``A_i,j`` to ``A_i,k``.

    Attributes
    ----------
    cable : int
        0-based cable index (the paper's cable ``i`` is ``i - 1``).
    from_position, to_position : tuple of float, shape (3,)
        Exit point before and after [m], base frame (the names of ``rcdpr_msgs/ExitPointChange``).
    """

    cable: int
    from_position: tuple
    to_position: tuple

    def to_dict(self) -> dict:
        """``{"cable", "from", "to"}`` of a plan file."""
        return {"cable": self.cable, "from": list(self.from_position),
                "to": list(self.to_position)}

    @classmethod
    def from_dict(cls, d, field: str = "change") -> "ExitPointChange":
        """The change of a plan file's ``{"cable", "from", "to"}``; errors name ``field``."""
        if not isinstance(d, dict) or not {"cable", "from", "to"} <= set(d):
            raise ProblemError(field, "needs the fields cable, from and to")
        return cls(_int(d["cable"], f"{field}.cable"), _xyz(d["from"], f"{field}.from"),
                   _xyz(d["to"], f"{field}.to"))


def _int(v, field: str) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise ProblemError(field, f"must be an integer, got {v!r}")
    return int(v)


@dataclass(frozen=True)
class PlanStep:
    """One step of a plan: the path points ``first .. last`` travelled with configuration ``config``.

    Attributes
    ----------
    first, last : int
        First and last path point (inclusive, 0-based).
    config : int
        Global configuration index ``j`` of ``C_j`` (0-based, public order, §3.3).
    parameters : dict of str to float, or None
        Design parameters ``u_v`` of the configuration (§3.3); None when the plan was made
        without the configuration set.
    changes : tuple of ExitPointChange, or None
        Exit-point changes needed to *enter* the step (empty for the first step), in the order
        the executor makes them once the plan is checked (``PlanCheck.annotate``); None without
        the configuration set.
    exit_points : tuple of tuple of float, shape (m, 3), or None
        The configuration's exit points [m], cable order; only in a plan read back from a
        ``ReconfigurationPlan`` message (the planner's plans look them up by ``config``).
    """

    first: int
    last: int
    config: int
    parameters: Optional[dict] = None
    changes: Optional[tuple] = None
    exit_points: Optional[tuple] = None

    def to_dict(self) -> dict:
        """The step of a plan file (``exit_points`` only when the step has them)."""
        d = {"first": self.first, "last": self.last, "config": self.config,
             "parameters": None if self.parameters is None else dict(self.parameters)}
        if self.exit_points is not None:
            d["exit_points"] = [list(a) for a in self.exit_points]
        d["changes"] = None if self.changes is None else [c.to_dict() for c in self.changes]
        return d

    @classmethod
    def from_dict(cls, d, field: str = "plan.steps[0]") -> "PlanStep":
        """The step of a plan file or dictionary; errors name ``field``.

        ``parameters``, ``changes`` and ``exit_points`` are optional (None when missing);
        other keys (a step's ``sequence``, see :meth:`rcdpr.planning.Plan.from_dict`) are
        ignored here.
        """
        try:
            first, last, config = (_int(d[k], field) for k in ("first", "last", "config"))
        except (KeyError, TypeError, ProblemError):
            raise ProblemError(field, "needs integer fields first, last and config") from None
        par = d.get("parameters")
        if par is not None:
            if not isinstance(par, dict):
                raise ProblemError(f"{field}.parameters", "must be a mapping name -> value")
            par = {str(k): float(v) for k, v in par.items()}
        ch = d.get("changes")
        if ch is not None:
            if not isinstance(ch, (list, tuple)):
                raise ProblemError(f"{field}.changes", "must be a list")
            ch = tuple(ExitPointChange.from_dict(c, f"{field}.changes[{i}]")
                       for i, c in enumerate(ch))
        ep = d.get("exit_points")
        if ep is not None:
            ep = tuple(_xyz(a, f"{field}.exit_points[{i}]") for i, a in enumerate(ep))
        return cls(first, last, config, par, ch, ep)


def steps_of(plan) -> tuple:
    """The steps (:class:`PlanStep`) of a plan object or plan dictionary.

    A dictionary's steps (``{"first", "last", "config", ...}``) are converted here, once.
    """
    steps = plan.get("steps") if isinstance(plan, dict) else getattr(plan, "steps", None)
    if not isinstance(steps, (list, tuple)) or not steps:
        raise ProblemError("plan.steps", "missing or empty; a plan needs at least one step")
    return tuple(s if isinstance(s, PlanStep) else PlanStep.from_dict(s, f"plan.steps[{k}]")
                 for k, s in enumerate(steps))


def step_table(steps, n_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-point step and configuration from plan steps (:class:`PlanStep`).

    Returns
    -------
    step, config : ndarray of int, shape (n_points,)

    Raises
    ------
    ProblemError
        ``plan.steps[k]`` when the steps do not cover ``0 .. n_points - 1`` in order without
        gaps.
    """
    step = np.full(n_points, -1, dtype=np.intp)
    config = np.full(n_points, -1, dtype=np.intp)
    expected = 0
    for k, s in enumerate(steps):
        first, last, c = s.first, s.last, s.config
        if first != expected or last < first or last >= n_points:
            raise ProblemError(f"plan.steps[{k}]", f"covers points {first}..{last}; steps must "
                               f"cover 0..{n_points - 1} in order without gaps (expected first "
                               f"= {expected})")
        step[first:last + 1] = k
        config[first:last + 1] = c
        expected = last + 1
    if expected != n_points:
        raise ProblemError("plan.steps", f"cover points 0..{expected - 1} of {n_points}")
    return step, config


def point_configs(problem, plan, path=None):
    """Configuration of every path point of a plan, validated against the problem.

    Parameters
    ----------
    problem : rcdpr.model.Problem
    plan : rcdpr.planning.Plan or dict
    path : object with ``positions`` (n_P, 3) and ``rotations`` (n_P, 3, 3), optional
        The discretized path of the plan; default the problem's own.

    Returns
    -------
    config : ndarray of int, shape (n_P,)
    path : the resolved path (``positions`` [m], ``rotations``)

    Raises
    ------
    ProblemError
        Steps that do not cover the path in order, a configuration index out of range.
    """
    from rcdpr.mapping.key import resolve_path

    path = resolve_path(problem, path)
    _, config = step_table(steps_of(plan), len(path.positions))
    n_c = problem.configurations().n_configs
    bad = np.flatnonzero((config < 0) | (config >= n_c))
    if bad.size:
        raise ProblemError("plan.steps", f"configuration {int(config[bad[0]])} at point "
                                         f"{int(bad[0])} out of range 0..{n_c - 1}")
    return config, path
