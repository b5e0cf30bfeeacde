"""Plan steps laid out per path point (shared by the verification, the sequencing and the
executor's trajectory).

A plan's ``steps`` (:class:`rcdpr.planning.Plan` or its JSON dictionary) are ordered point
ranges ``first .. last`` (inclusive, 0-based) with a global configuration index ``config``;
they must cover the path ``0 .. n_P - 1`` in order without gaps. The reconfiguration into step
``k >= 1`` happens at its first point (``docs/planning.md``, Step IX convention).
"""

from __future__ import annotations

import numpy as np

from rcdpr.errors import ProblemError

__all__ = ["step_table", "point_configs", "steps_of"]


def steps_of(plan) -> list:
    """The ``steps`` of a plan object or plan dictionary."""
    steps = plan.get("steps") if isinstance(plan, dict) else getattr(plan, "steps", None)
    if not isinstance(steps, (list, tuple)) or not steps:
        raise ProblemError("plan.steps", "missing or empty; a plan needs at least one step")
    return list(steps)


def step_table(steps, n_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-point step and configuration from plan steps (``first``/``last``/``config``).

    Returns
    -------
    step, config : ndarray of int, shape (n_points,)

    Raises
    ------
    ProblemError
        ``plan.steps[k]`` when a step lacks a field or the steps do not cover
        ``0 .. n_points - 1`` in order without gaps.
    """
    step = np.full(n_points, -1, dtype=np.intp)
    config = np.full(n_points, -1, dtype=np.intp)
    expected = 0
    for k, s in enumerate(steps):
        try:
            first, last, c = int(s["first"]), int(s["last"]), int(s["config"])
        except (KeyError, TypeError, ValueError):
            raise ProblemError(f"plan.steps[{k}]", "needs integer fields first, last and "
                                                   "config") from None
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
