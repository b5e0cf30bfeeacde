"""The motion of a reconfiguration: each pulley move as winch pay-out, pulley travel, take-up.

A reconfiguration (paper §3.9) moves the exit points of the cables that change, one cable at a
time in the statically safe order of :mod:`rcdpr.execution.sequencing`, with the platform at
rest at the hand-over pose. Each move of cable ``c`` from exit point ``A_old`` to ``A_new`` is
three motions, in this order (docs/executor.md, "A pulley move"):

(a) **pay-out**: the winch of ``c`` pays out from the taut length ``l_old = |A_old - B_c|`` to
    ``l_pay = max(l_old, l_new) + slack``; the cable goes slack, the other ``m - 1`` cables hold
    the platform (their winches hold their lengths);
(b) **pulley travel**: the pulley moves along its sliding bar from ``A_old`` to ``A_new`` in
    ``|A_new - A_old| / pulley_speed`` (the pulley controller acknowledges the end); the cable
    stays slack throughout: the distance from the pulley to ``B_c`` along the straight bar is a
    convex function of the travel, so it never exceeds ``max(l_old, l_new) < l_pay``;
(c) **take-up**: the winch reels in from ``l_pay`` to the re-tensioned length
    ``l_new = |A_new - B_c|`` at the new exit point (the length the next step's set-points
    start from).

Each winch motion is a rest-to-rest motion of one cable length under the same cable speed and
acceleration limits as the path motion (:class:`rcdpr.execution.motion.MotionLimits`, with its
margin ``CABLE_MARGIN``): the
time-optimal profile of a single coordinate with ``|l'| <= v_c``, ``|l''| <= a_c`` is the
trapezoid (triangle when ``d < v_c^2 / a_c``), which is what TOPP-RA returns for this path
(``tests/test_pulley_move.py`` compares the two); it is written in closed form here because it
is exact at any time, not only at TOPP-RA's grid points.

Statics: the cable tension of ``c`` goes from its value in the state before the move to zero
during (a), is zero during (b) and rises from zero to its value in the state after the move
during (c); the other cables keep the platform at rest. For a fixed external wrench the
tensions ``sigma`` of cable ``c`` for which the others can balance it form an interval (the
projection of a polytope), so if the state before (cable attached), the slack state (``sigma =
0``) and the state after are statically feasible, so is every state of the ramps. These are
exactly the states the sequencing checks (its slack and re-tensioned states); the LP test of
the sequencing checks the pay-out states at intermediate ``sigma`` directly.

ROS-free; SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rcdpr.constraints import statics
from rcdpr.errors import ProblemError
from rcdpr.execution.motion import CABLE_MARGIN, MotionLimits, _positive

__all__ = ["WinchRamp", "winch_ramp", "PulleyMove", "plan_moves", "sample_ramp", "move_setpoints",
           "reconfiguration_moves", "ramp_samples",
           "DEFAULT_PULLEY_SPEED", "DEFAULT_PAYOUT_SLACK"]

#: Pulley travel speed along its sliding bar [m/s]. Assumption (the paper gives no drive for the
#: pulleys, only their grid of 0.25 m on ten sliding bars, §4.1): a motorized carriage on the
#: bar covering one grid step a second; a cell with other drives sets its own (parameter
#: ``pulley_speed`` of the executor).
DEFAULT_PULLEY_SPEED = 0.25
#: Extra cable paid out beyond the longer of the two taut lengths [m]: it must exceed the
#: elastic stretch of the cable at its tension, so that the cable is really slack while its
#: pulley moves. Chosen as twice the largest stretch of the bundled robots' cables,
#: tau_max / k = 6000 N / 252,000 N/m = 0.024 m; a cell with softer cables sets its own
#: (parameter ``payout_slack``).
DEFAULT_PAYOUT_SLACK = 0.05


@dataclass(frozen=True)
class WinchRamp:
    """A rest-to-rest motion of one cable length (the time-optimal trapezoid).

    Attributes
    ----------
    start, end : float
        Cable length at the start and end [m].
    speed, accel : float
        Cable speed [m/s] and acceleration [m/s^2] limits.
    """

    start: float
    end: float
    speed: float
    accel: float

    @property
    def distance(self) -> float:
        return abs(self.end - self.start)

    @property
    def peak_speed(self) -> float:
        """Highest speed reached [m/s]: ``v_c``, or ``sqrt(d a_c)`` on a triangle."""
        return min(self.speed, math.sqrt(self.distance * self.accel))

    @property
    def duration(self) -> float:
        """Time the ramp takes [s]: ``d / v + v / a`` (trapezoid) or ``2 sqrt(d / a)``."""
        v = self.peak_speed
        return 0.0 if v == 0.0 else self.distance / v + v / self.accel

    def at(self, tau) -> tuple:
        """Length [m], velocity [m/s], acceleration [m/s^2] at times ``tau`` (n,) [s] from the
        ramp's start (clipped to the ramp; at rest before and after).
        """
        tau = np.clip(np.asarray(tau, dtype=float), 0.0, self.duration)
        d, v, a, T = self.distance, self.peak_speed, self.accel, self.duration
        sgn = 1.0 if self.end >= self.start else -1.0
        if d == 0.0:
            z = np.zeros_like(tau)
            return z + self.start, z, z
        t1 = v / a                                         # end of the acceleration
        acc = tau < t1
        dec = tau > T - t1
        s = np.where(acc, 0.5 * a * tau ** 2,
                     np.where(dec, d - 0.5 * a * (T - tau) ** 2, 0.5 * a * t1 ** 2
                              + v * (tau - t1)))
        sd = np.where(acc, a * tau, np.where(dec, a * (T - tau), v))
        sdd = np.where(acc, a, np.where(dec, -a, 0.0))
        sdd = np.where(tau >= T, 0.0, sdd)
        return self.start + sgn * np.minimum(s, d), sgn * sd, sgn * sdd


def winch_ramp(start: float, end: float, cable_speed: float, cable_accel: float) -> WinchRamp:
    """The ramp a winch runs from ``start`` to ``end`` [m] under the cable limits [m/s, m/s^2]:
    at ``CABLE_MARGIN`` of them, the margin of the path motion (a stream's stamps are rounded to
    ns, so a ramp exactly at its limits reads a hair above them over a short interval). The one
    definition, for the executor and for the report reading a bag.
    """
    return WinchRamp(float(start), float(end), CABLE_MARGIN * cable_speed,
                     CABLE_MARGIN * cable_accel)


@dataclass(frozen=True)
class PulleyMove:
    """One exit-point move of a reconfiguration (module docstring: phases a, b, c).

    Attributes
    ----------
    step : int
        Plan step the reconfiguration enters.
    position : int
        0-based position of the move in the safe order.
    cable : int
        0-based cable index.
    exit_from, exit_to : ndarray, shape (3,)
        Exit point before and after [m], base frame.
    length_before, length_payout, length_after : float
        Winch length at the start (taut at ``exit_from``), after the pay-out, and after the
        take-up (taut at ``exit_to``) [m].
    payout, takeup : WinchRamp
        Phases (a) and (c).
    travel_time : float
        Expected duration of phase (b) [s].
    """

    step: int
    position: int
    cable: int
    exit_from: np.ndarray
    exit_to: np.ndarray
    length_before: float
    length_payout: float
    length_after: float
    payout: WinchRamp
    takeup: WinchRamp
    travel_time: float

    @property
    def duration(self) -> float:
        """Expected duration of the whole move [s]: pay-out + travel + take-up."""
        return self.payout.duration + self.travel_time + self.takeup.duration


def plan_moves(anchors, pose, rotation, exit_old, exit_new, order, limits: MotionLimits, *,
               step: int = 0, pulley_speed: float = DEFAULT_PULLEY_SPEED,
               payout_slack: float = DEFAULT_PAYOUT_SLACK) -> list:
    """The :class:`PulleyMove` of each cable of ``order`` at the hand-over pose.

    Parameters
    ----------
    anchors : array_like, shape (m, 3)
        Platform anchors ``b_i^p`` [m].
    pose : array_like, shape (3,)
        Hand-over platform position [m] (at rest).
    rotation : array_like, shape (3, 3)
        Platform orientation there.
    exit_old, exit_new : array_like, shape (m, 3)
        Exit points before / after the reconfiguration [m].
    order : sequence of int
        0-based cables in moving order (:class:`rcdpr.execution.sequencing.
        ReconfigurationSequence.order`).
    limits : MotionLimits
        Cable speed and acceleration limits of the winches.
    step : int
        Plan step entered (recorded in each move).
    pulley_speed : float
        Pulley travel speed [m/s].
    payout_slack : float
        Length paid out beyond ``max(l_old, l_new)`` [m].

    Returns
    -------
    list of PulleyMove

    Raises
    ------
    ProblemError
        Bad shapes or values (naming the argument), a cable index out of range or repeated.
    """
    if not isinstance(limits, MotionLimits):
        raise ProblemError("limits", f"must be a MotionLimits, got {type(limits).__name__}")
    speed = _positive(pulley_speed, "pulley_speed")
    slack = float(payout_slack)
    if not math.isfinite(slack) or slack < 0:
        raise ProblemError("payout_slack", f"must be a non-negative length [m], got "
                                           f"{payout_slack!r}")
    b = np.asarray(anchors, dtype=float)
    m = b.shape[0]
    old = np.asarray(exit_old, dtype=float)
    new = np.asarray(exit_new, dtype=float)
    for name, a in (("exit_old", old), ("exit_new", new)):
        if a.shape != (m, 3):
            raise ProblemError(name, f"expected shape ({m}, 3), got {a.shape}")
    cables = [int(c) for c in order]
    if len(set(cables)) != len(cables) or any(not 0 <= c < m for c in cables):
        raise ProblemError("order", f"must list distinct cables of 0..{m - 1}, got {cables}")
    g = statics.cable_geometry(np.stack([old, new]), np.asarray(pose, float),
                               np.asarray(rotation, float), b)            # raises on non-finite
    l_old, l_new = g.length
    v, a = limits.cable_speed, limits.cable_accel
    moves = []
    for i, c in enumerate(cables):
        lo, ln = float(l_old[c]), float(l_new[c])
        lp = max(lo, ln) + slack
        moves.append(PulleyMove(
            step=int(step), position=i, cable=c, exit_from=old[c].copy(), exit_to=new[c].copy(),
            length_before=lo, length_payout=lp, length_after=ln,
            payout=winch_ramp(lo, lp, v, a), takeup=winch_ramp(lp, ln, v, a),
            travel_time=float(np.linalg.norm(new[c] - old[c])) / speed))
    return moves


def sample_ramp(ramp: WinchRamp, dt: float) -> tuple:
    """Times (n,) [s] every ``dt`` from the ramp's start plus its end, and the length,
    velocity and acceleration there (each (n,)); one sample at rest for a zero ramp.
    """
    dt = _positive(dt, "dt")
    T = ramp.duration
    tau = np.arange(0.0, T, dt) if T > 0 else np.zeros(1)
    if T > 0 and T - tau[-1] > 1e-3 * dt:
        tau = np.r_[tau, T]
    elif T > 0:
        tau[-1] = T                 # no sliver of an interval at the end (ns-rounded stamps)
    return (tau, *ramp.at(tau))


def move_setpoints(move: PulleyMove, held, phase: str, dt: float) -> tuple:
    """Joint set-points of one winch phase of a move, the other cables held.

    Parameters
    ----------
    move : PulleyMove
    held : array_like, shape (m,)
        Lengths of every cable during the move [m] (the moving cable's entry is replaced).
    phase : {"payout", "takeup"}
    dt : float
        Sample period [s].

    Returns
    -------
    tau : ndarray, shape (n,)
        Times from the phase's start [s].
    length, velocity, acceleration : ndarray, shape (n, m)
        [m], [m/s], [m/s^2]; zero velocity and acceleration of the held cables.
    """
    if phase not in ("payout", "takeup"):
        raise ProblemError("phase", f"must be 'payout' or 'takeup', got {phase!r}")
    tau, l, v, a = sample_ramp(getattr(move, phase), dt)
    h = np.asarray(held, dtype=float)
    n = tau.shape[0]
    L = np.tile(h, (n, 1))
    V = np.zeros_like(L)
    A = np.zeros_like(L)
    L[:, move.cable], V[:, move.cable], A[:, move.cable] = l, v, a
    return tau, L, V, A


def reconfiguration_moves(problem, layout, k: int, sequence, limits: MotionLimits,
                          **kwargs) -> list:
    """:func:`plan_moves` of the reconfiguration entering step ``k`` of a laid-out plan.

    ``layout``: a :class:`rcdpr.execution.plan_layout.PlanLayout`; ``sequence``: its
    :class:`rcdpr.execution.sequencing.ReconfigurationSequence` (None or empty: no moves);
    ``kwargs``: ``pulley_speed``, ``payout_slack``. The hand-over pose is the first point of
    step ``k`` (:func:`rcdpr.execution.motion.handover_index`).
    """
    from rcdpr.execution.motion import handover_index

    if k == 0 or sequence is None or not sequence.order:
        return []
    q = handover_index(layout.step, k)
    return plan_moves(problem.robot.anchors, layout.positions[q], layout.rotations[q],
                      layout.step_exit_points[k - 1], layout.step_exit_points[k],
                      sequence.order, limits, step=k, **kwargs)


def ramp_samples(move: PulleyMove, held, layout, exit_points, phase: str, dt: float,
                 limits: MotionLimits, pose=None):
    """One winch phase of a move as :class:`rcdpr.execution.motion.MotionSamples`, so that it
    is streamed like a step: the platform at rest at ``pose`` (3,) (default the hand-over pose
    of ``layout``; path index = the first point of ``move.step``), ``held`` (m,) the lengths of
    the other cables, ``exit_points`` (m, 3) those in use (for the markers), ``time`` from the
    phase's start.
    """
    from rcdpr.execution.motion import MotionSamples, handover_index

    q = handover_index(layout.step, move.step)
    where = layout.positions[q] if pose is None else np.asarray(pose, dtype=float)
    tau, L, V, A = move_setpoints(move, held, phase, dt)
    n = tau.shape[0]
    z3 = np.zeros((n, 3))
    ep = np.ascontiguousarray(np.broadcast_to(np.asarray(exit_points, float),
                                              (n,) + np.shape(exit_points)))
    return MotionSamples(time=tau, step=np.full(n, move.step, dtype=np.intp),
                         position=np.tile(where, (n, 1)), velocity=z3,
                         acceleration=z3.copy(),
                         rotation=np.ascontiguousarray(np.broadcast_to(layout.rotations[q],
                                                                       (n, 3, 3))),
                         length=L, cable_velocity=V, cable_acceleration=A, exit_points=ep,
                         limits=limits, path_index=np.full(n, q, dtype=np.intp))
