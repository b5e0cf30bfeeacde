"""A reconfiguration as the executor runs it: support detour, pulley moves, winch ramps.

:func:`plan_reconfiguration` puts together, for the reconfiguration entering step ``k``, what
the executor streams and requests (computed before anything moves, with the rest of the task):

* the statically safe order (:mod:`rcdpr.execution.sequencing`, given);
* if no order keeps the platform up (``sequence.supported``): the detour to the nearest
  verified declared support and back (:mod:`rcdpr.execution.support`), the pulleys then move
  at the support pose; without one, at the hand-over pose after the cell confirmed a support;
* per move (:mod:`rcdpr.execution.pulley_move`): the pay-out and take-up ramps sampled at the
  controller period as set-points (``StepSetpoints`` without tensions: the moving cable is
  slack, the winches hold position), the other cables held at their current lengths.

The set-points are continuous from the last one of step ``k - 1`` to the first of step ``k``:
every step between consecutive set-points is at most ``v_c dt`` (tested).

ROS-free.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from rcdpr.constraints import statics
from rcdpr.execution import motion as M
from rcdpr.execution import pulley_move as PM
from rcdpr.execution.plan_layout import StepSetpoints
from rcdpr.execution.support import SupportDetour, plan_support
from rcdpr.execution.trajectory import cable_states

__all__ = ["Reconfiguration", "plan_reconfiguration"]


@dataclass(frozen=True)
class Reconfiguration:
    """Everything the executor needs to carry out one reconfiguration.

    Attributes
    ----------
    step : int
        Step entered.
    sequence : rcdpr.execution.sequencing.ReconfigurationSequence
    detour : SupportDetour or None
        Only when ``sequence.supported``.
    moves : list of PulleyMove
        In the sequence's order, at ``pose``.
    ramps : list of (StepSetpoints, StepSetpoints)
        Pay-out and take-up set-points of each move (times from the ramp's start).
    exit_points : list of (ndarray (m, 3), ndarray (m, 3))
        Exit points in use during each move's pay-out (before it) and take-up (after it).
    pose : ndarray, shape (3,)
        Where the pulleys move [m]: the support, else the hand-over pose.
    detour_tensions : (ndarray (n, m), ndarray (n', m)) or (None, None)
        Min-norm tensions [N] along the detour's approach and return runs.
    """

    step: int
    sequence: object
    detour: Optional[SupportDetour]
    moves: list
    ramps: list
    exit_points: list
    pose: np.ndarray
    detour_tensions: tuple = (None, None)

    @property
    def supported(self) -> bool:
        return bool(self.sequence.supported)

    @property
    def planned_time(self) -> float:
        """Planned duration [s]: the detour, every ramp and every pulley travel."""
        return (0.0 if self.detour is None else self.detour.duration) + \
            sum(mv.duration for mv in self.moves)


def _ramp_setpoints(samples) -> StepSetpoints:
    return StepSetpoints(samples=samples, tensions=np.zeros((len(samples), 0)))


def plan_reconfiguration(problem, layout, k: int, sequence, configs, limits: M.MotionLimits,
                         dt: float, *, supports=None, settings=None,
                         pulley_speed: float = PM.DEFAULT_PULLEY_SPEED,
                         payout_slack: float = PM.DEFAULT_PAYOUT_SLACK) -> Reconfiguration:
    """Plan the reconfiguration entering step ``k`` (module docstring).

    Parameters
    ----------
    problem : rcdpr.model.Problem
    layout : rcdpr.execution.plan_layout.PlanLayout
    k : int
        Step entered (``>= 1``).
    sequence : ReconfigurationSequence
        Its safe order (:func:`rcdpr.execution.plan_layout.change_steps`).
    configs : (int, int)
        Configuration indices of steps ``k - 1`` and ``k``.
    limits : MotionLimits
    dt : float
        Set-point period [s].
    supports : array_like, shape (s, 3), optional
        Declared supports [m] (only used when the platform must be supported).
    settings : ConstraintSettings, optional
        The map's constraints, checked on a support detour.
    pulley_speed, payout_slack : float
        As :func:`rcdpr.execution.pulley_move.plan_moves`.
    """
    q = M.handover_index(layout.step, k)
    detour = None
    if sequence.supported:
        detour = plan_support(problem, layout, k, configs, supports, limits, dt,
                              settings=settings)
    pose = layout.positions[q] if detour is None else detour.pose
    rot = layout.rotations[q]
    old, new = layout.step_exit_points[k - 1], layout.step_exit_points[k]
    moves = PM.plan_moves(problem.robot.anchors, pose, rot, old, new, sequence.order, limits,
                          step=k, pulley_speed=pulley_speed, payout_slack=payout_slack)
    held = statics.cable_geometry(old, pose, rot, problem.robot.anchors).length.copy()
    current = old.copy()
    ramps, eps = [], []
    for mv in moves:
        before = current.copy()
        current[mv.cable] = new[mv.cable]
        pay = PM.ramp_samples(mv, held, layout, before, "payout", dt, limits, pose=pose)
        held = pay.length[-1].copy()
        take = PM.ramp_samples(mv, held, layout, current.copy(), "takeup", dt, limits,
                               pose=pose)
        held = take.length[-1].copy()
        ramps.append((_ramp_setpoints(pay), _ramp_setpoints(take)))
        eps.append((before, current.copy()))
    tens = tuple(None if run is None else
                 cable_states(problem, run.exit_points, run.position, run.rotation).tensions
                 for run in ((None, None) if detour is None else (detour.approach, detour.back)))
    return Reconfiguration(step=k, sequence=sequence, detour=detour, moves=moves, ramps=ramps,
                           exit_points=eps, pose=np.array(pose, dtype=float),
                           detour_tensions=tens)
