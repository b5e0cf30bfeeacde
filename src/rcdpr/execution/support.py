"""Supported reconfigurations: the detour to a declared support and back (ROS-free).

When no order of the pulley moves keeps the platform up (:mod:`rcdpr.execution.sequencing`,
level ``"none"``: "platform must be supported"), the executor must not move the pulleys with
the platform hanging on the cables. The task declares *supports*: positions of the platform
CoM where it can rest on something (a parking fixture, the floor under the path). Before such a
reconfiguration (entering step ``k`` at the hand-over pose ``q``):

1. the nearest declared support ``s`` whose detour verifies is chosen: the straight segment
   ``q -> s`` is checked with the old configuration and ``s -> q`` with the new one, at
   samples at most ``spacing`` apart (both ends included), with the kernels of the map
   (:func:`rcdpr.constraints.evaluate.evaluate_poses`: capacity margin of eq. 19, cable
   interference, environment collision, pose error), every constraint the map enforces;
2. the platform travels ``q -> s`` (a rest-to-rest run of :mod:`rcdpr.execution.motion`, the
   old exit points, the same limits);
3. the cell confirms that the platform rests on the support (the executor waits, with a
   timeout that aborts the task with the pulleys not moved);
4. the pulleys move (:mod:`rcdpr.execution.pulley_move`) with the platform at ``s``;
5. the platform returns ``s -> q`` with the new exit points, and step ``k`` starts from rest.

Without a verified support the executor stays at ``q`` and asks for the confirmation there
(the operator may support the platform otherwise, e.g. with a crane); it never moves the pulleys
of an unsupported platform silently. Choosing the *nearest* support (Euclidean distance of the
CoM) is our rule: the detour is the shortest; the ones rejected are reported with the reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from rcdpr.errors import ProblemError
from rcdpr.execution import motion as M

__all__ = ["SupportDetour", "plan_support", "DEFAULT_SPACING"]

#: Largest spacing [m] of the verification samples along a detour (the map's path points are
#: ~0.11 m apart and the plan verification checks 10 samples an interval, ~1 cm; 2 cm here).
DEFAULT_SPACING = 0.02


@dataclass(frozen=True)
class SupportDetour:
    """The support chosen for one reconfiguration and the motions to it and back.

    Attributes
    ----------
    step : int
        Plan step the reconfiguration enters.
    handover : ndarray, shape (3,)
        Hand-over position [m] (where the platform leaves the path and returns).
    support : ndarray, shape (3,) or None
        The chosen support position [m]; None: no verified support (ask at the hand-over pose).
    approach, back : MotionSamples or None
        ``handover -> support`` with the old exit points and ``support -> handover`` with the
        new ones, times from each run's start.
    rejected : list of (ndarray (3,), str)
        Supports that were nearer or not chosen, and why.
    """

    step: int
    handover: np.ndarray
    support: Optional[np.ndarray]
    approach: object = None
    back: object = None
    rejected: list = field(default_factory=list)

    @property
    def pose(self) -> np.ndarray:
        """Where the pulleys move: the support, else the hand-over pose."""
        return self.handover if self.support is None else self.support

    @property
    def duration(self) -> float:
        """Planned travel time of the detour [s] (both runs)."""
        return sum(float(s.time[-1] - s.time[0]) for s in (self.approach, self.back)
                   if s is not None)


def _supports(supports) -> np.ndarray:
    a = np.asarray(supports if supports is not None else np.zeros((0, 3)), dtype=float)
    a = a.reshape(-1, 3) if a.size else np.zeros((0, 3))
    if not np.isfinite(a).all():
        raise ProblemError("supports", "contain non-finite positions")
    return a


def _leg_violation(problem, config: int, a, b, rotation, spacing, settings) -> Optional[str]:
    """None if the straight leg ``a -> b`` in ``config`` meets every constraint, else why."""
    from rcdpr.constraints.evaluate import CONSTRAINT_BITS, evaluate_poses

    n = max(2, int(math.ceil(np.linalg.norm(b - a) / spacing)) + 1)
    f = np.linspace(0.0, 1.0, n)[:, None]
    pos = a + f * (b - a)
    ev = evaluate_poses(problem, np.full(n, int(config)), pos,
                        np.broadcast_to(rotation, (n, 3, 3)), settings=settings)
    bad = np.flatnonzero(ev.failed != 0)
    if not bad.size:
        return None
    j = int(bad[0])
    names = [k for k, bit in CONSTRAINT_BITS.items() if ev.failed[j] & bit]
    return (f"{', '.join(names)} violated at {np.round(pos[j], 3).tolist()} "
            f"(configuration {int(config)}, {j} of {n - 1} samples along)")


def _run(anchors, a, b, rotation, exit_points, limits, dt, k, q):
    """Rest-to-rest samples of the straight run ``a -> b`` (times from its start)."""
    pos = np.stack([a, b])
    mo = M.parameterize(anchors, pos, np.stack([rotation, rotation]), np.zeros(2, np.intp),
                        np.stack([exit_points, exit_points]), limits)
    s = M.sample_step(mo, 0, dt)
    s.step[:] = k
    s.path_index[:] = q
    return s


def plan_support(problem, layout, k: int, configs, supports, limits: M.MotionLimits,
                 dt: float, *, settings=None, spacing: float = DEFAULT_SPACING) -> SupportDetour:
    """Choose the support of the reconfiguration entering step ``k`` and plan the detour.

    Parameters
    ----------
    problem : rcdpr.model.Problem
    layout : rcdpr.execution.plan_layout.PlanLayout
    k : int
        Step entered (``>= 1``).
    configs : (int, int)
        Configuration indices of steps ``k - 1`` and ``k`` (the map's constraints are
        evaluated with them).
    supports : array_like, shape (s, 3)
        Declared support positions of the platform CoM [m], base frame (may be empty).
    limits : MotionLimits
    dt : float
        Sample period of the detour runs [s].
    settings : rcdpr.constraints.evaluate.ConstraintSettings, optional
        The constraints the map enforces; default all four.
    spacing : float
        Largest spacing of the verification samples [m].

    Returns
    -------
    SupportDetour

    Raises
    ------
    ProblemError
        Non-finite supports, a bad step.
    """
    if not 1 <= k < layout.n_steps:
        raise ProblemError("k", f"reconfiguration into step {k}: the plan has steps 1.."
                                f"{layout.n_steps - 1}")
    q = M.handover_index(layout.step, k)
    handover, rot = layout.positions[q], layout.rotations[q]
    cand = _supports(supports)
    order = np.argsort(np.linalg.norm(cand - handover, axis=1), kind="stable")
    old, new = layout.step_exit_points[k - 1], layout.step_exit_points[k]
    rejected = []
    for i in order:
        s = cand[i]
        if np.linalg.norm(s - handover) < 1e-9:
            why = None                          # resting at the hand-over pose itself
        else:
            why = (_leg_violation(problem, configs[0], handover, s, rot, spacing, settings)
                   or _leg_violation(problem, configs[1], s, handover, rot, spacing, settings))
        if why is not None:
            rejected.append((s.copy(), why))
            continue
        if np.linalg.norm(s - handover) < 1e-9:
            return SupportDetour(k, handover.copy(), s.copy(), None, None, rejected)
        b = problem.robot.anchors
        return SupportDetour(k, handover.copy(), s.copy(),
                             _run(b, handover, s, rot, old, limits, dt, k, q),
                             _run(b, s, handover, rot, new, limits, dt, k, q), rejected)
    return SupportDetour(k, handover.copy(), None, None, None, rejected)
