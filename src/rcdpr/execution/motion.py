"""Time parameterization of a plan: platform and cable trajectories that respect speed and
acceleration limits and come to rest at every reconfiguration.

A plan (steps = ranges of path points, each with a configuration) becomes a sequence of
*runs*: straight rest-to-rest motions of the platform between two path points where it must
stop. The platform stops

* at every reconfiguration: it travels the points of step ``k-1`` and on to the first point of
  step ``k`` (the *hand-over pose*, :func:`handover_index`) in the old configuration, comes to
  rest there, the pulleys move, and step ``k`` starts from rest in the new configuration;
* at every corner of the path polyline (a direction change above ``corner_angle``, i.e. the via
  points): a polyline has no tangent at a corner, so any trajectory that follows it exactly and
  does not stop there has an infinite acceleration. We stop instead of blending: a blend of
  radius ``r`` leaves the path by up to ``r (1 / cos(theta / 2) - 1)`` at a corner of angle
  ``theta`` and the feasibility map, the plan and the 10x verification only vouch for the
  polyline itself. The price is one extra ``v / a`` (0.5 s at the defaults) per corner.

Each run is parameterized on its own with zero start and end speed by TOPP-RA
(time-optimal path parameterization, Pham & Pham, IEEE T-RO 34(3), 2018; the ``toppra``
package, pinned in requirements.txt). The geometric path of a run is
``q(s) = [s, l_1(s), ..., l_m(s)]``: the arc length ``s`` of the platform along the straight
segment and the ``m`` cable lengths at the pose ``p(s) = p_0 + s d`` (inverse kinematics of
paper §2.1, :func:`rcdpr.statics.cable_geometry`), with the exact derivatives
``l_i' = -u_i . d`` and ``l_i'' = (1 - l_i'^2) / l_i`` (``u_i`` the unit vector from the anchor
``B_i`` to the exit point ``A_i``; the segment is straight so ``p'' = 0``). Per-coordinate
velocity and acceleration bounds on ``q`` are then exactly: platform speed ``|s'| <= v_p`` and
tangential acceleration ``|s''| <= a_p`` (on a straight segment ``||p''|| = |s''|``), cable speed
``|l_i' s'| <= v_c`` and cable acceleration ``|l_i'' s'^2 + l_i' s''| <= a_c``.

Why TOPP-RA and not Ruckig: the cable lengths are a nonlinear function of the platform position,
and the platform must stay on the straight segment the plan was verified on. Ruckig plans
jerk-limited motions *in joint space* between states; interpolating the cable lengths
independently moves the platform off the segment, and a path-constrained Ruckig would need its
intermediate-waypoint feature, which the community version computes only through a cloud API
(not reachable from a cell controller). TOPP-RA takes a geometric path with per-coordinate
velocity and acceleration limits and returns the time-optimal ``s(t)``, which is exactly this
problem. Limitation: the result is acceleration-limited, not jerk-limited (accelerations step
at the switching points); a drive's own jerk filter smooths them.

Between TOPP-RA's grid points (spacing ``grid_step``) the profile is taken, as TOPP-RA
assumes, with a constant ``s''``: ``s(t)`` is piecewise quadratic and exact at any time, and
the cable quantities are recomputed from the geometry at every sample (no interpolation of
lengths). TOPP-RA's "interpolation" discretization is used (each interval's constant ``s''``
is checked at both of its ends; the "collocation" scheme, checking one end, let the cable
acceleration exceed a binding limit by 7 % between grid points in our tests). The cable limits
are given to TOPP-RA scaled by ``CABLE_MARGIN`` because they are still enforced at grid points
only; the tests check dense samples against the unscaled limits.

ROS-free; units SI; positions in the base frame F_b.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Optional

import numpy as np
from numpy.typing import ArrayLike

from rcdpr.constraints import statics
from rcdpr.errors import ProblemError, RcdprError

#: Platform speed default [m/s]: spray painting and blasting nozzles traverse at 0.3-1 m/s
#: (a spray gun at 0.2-0.3 m from the surface is moved at about 0.5 m/s for an even film;
#: blasting nozzles at a similar or lower rate); 0.5 m/s is the middle of that range.
DEFAULT_PLATFORM_SPEED = 0.5
#: Platform acceleration default [m/s^2]: reaches 0.5 m/s in 0.5 s over 0.125 m, about one
#: path-point spacing of the case study (0.11 m), so the platform is at speed after a corner
#: within one point; 1 m/s^2 is ~0.1 g, gentle for a 31.6 kg platform (inertial force 32 N
#: against its 310 N weight).
DEFAULT_PLATFORM_ACCEL = 1.0
#: Cable acceleration default [m/s^2] when no explicit limit is given. Assumption (not in the
#: paper, which gives no inertia): the drive reflects an inertia J = 3e-3 kg m^2 on the motor
#: shaft (order of magnitude of a 45 N m servo motor's rotor plus coupling, catalogue values
#: 2.5e-3 to 5e-3 kg m^2) to the cable as m_eq = J rho_R^2 / r_W^2 = 3e-3 * 100 / 0.075^2 = 53 kg.
#: Accelerating it at 2 m/s^2 takes 107 N of cable force, under 2 % of tau_max2 = 6000 N, so the
#: winch can follow this limit at any admissible tension; and it is twice the platform default,
#: so it does not restrict the platform defaults (|l''| <= a_p + v_p^2 / l).
DEFAULT_CABLE_ACCEL = 2.0
#: Fraction of the cable limits given to TOPP-RA (which enforces them at its grid points only).
CABLE_MARGIN = 0.99
#: Fraction of the platform limits given to TOPP-RA: they are exact on a straight segment, the
#: margin only absorbs the solver's tolerance (speeds came out up to 1e-8 above the bound).
PLATFORM_MARGIN = 1.0 - 1e-6
#: Direction change [rad] above which the platform stops at a path point (a corner).
DEFAULT_CORNER_ANGLE = 1e-6
#: Spacing [m] of TOPP-RA's grid along a run (at least MIN_GRID_INTERVALS intervals per run).
DEFAULT_GRID_STEP = 0.02
MIN_GRID_INTERVALS = 8

logging.getLogger("toppra").setLevel(logging.WARNING)     # toppra logs every solve at INFO


def _positive(value, field: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ProblemError(field, f"must be a number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise ProblemError(field, f"must be a positive finite number, got {value!r}")
    return v


@dataclass(frozen=True)
class MotionLimits:
    """Speed and acceleration limits of the platform and of every cable.

    Attributes
    ----------
    platform_speed, platform_accel : float
        Platform speed [m/s] and acceleration [m/s^2] bounds (task; defaults for painting /
        sandblasting, see ``DEFAULT_PLATFORM_*``).
    cable_speed, cable_accel : float
        Cable speed [m/s] and acceleration [m/s^2] bounds of every winch.
    drum_radius : float or None
        Winch drum radius ``r_W = phi_W / 2`` [m] (None without motor data: no drum angles).
    gearbox_ratio : float or None
        Gearbox ratio ``rho_R`` [-].
    """

    platform_speed: float
    platform_accel: float
    cable_speed: float
    cable_accel: float
    drum_radius: Optional[float] = None
    gearbox_ratio: Optional[float] = None

    def __post_init__(self):
        for name in ("platform_speed", "platform_accel", "cable_speed", "cable_accel"):
            object.__setattr__(self, name, _positive(getattr(self, name), f"limits.{name}"))
        for name in ("drum_radius", "gearbox_ratio"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _positive(getattr(self, name), f"limits.{name}"))

    @classmethod
    def from_problem(cls, problem, *, platform_speed=None, platform_accel=None,
                     cable_speed=None, cable_accel=None) -> "MotionLimits":
        """Limits of a problem's robot and task; any argument given overrides the derivation.

        The cable speed is the rope speed at the motor's nominal speed:
        ``v_c = omega_M [rpm] * 2 pi / 60 / rho_R * phi_W / 2`` (3000 rpm, rho_R = 10,
        phi_W = 0.15 m: ``3000 / 60 / 10 * pi * 0.15 = 2.356 m/s``; §4.1.1 motor data). The
        cable acceleration defaults to ``DEFAULT_CABLE_ACCEL`` (see its assumption).

        Raises
        ------
        ProblemError
            No ``robot.motor.nominal_speed_rpm`` and no ``cable_speed`` given; a non-positive or
            non-finite limit (field ``limits.<name>``).
        """
        motor = problem.robot.motor
        if cable_speed is None:
            if motor is None or motor.nominal_speed_rpm is None:
                raise ProblemError("robot.motor.nominal_speed_rpm",
                                   "needed to derive the cable speed limit; give the motor "
                                   "data or an explicit cable speed limit")
            cable_speed = (motor.nominal_speed_rpm / 60.0 / motor.gearbox_ratio
                           * math.pi * motor.winch_diameter)
        return cls(
            platform_speed=DEFAULT_PLATFORM_SPEED if platform_speed is None else platform_speed,
            platform_accel=DEFAULT_PLATFORM_ACCEL if platform_accel is None else platform_accel,
            cable_speed=cable_speed,
            cable_accel=DEFAULT_CABLE_ACCEL if cable_accel is None else cable_accel,
            drum_radius=None if motor is None else motor.winch_diameter / 2.0,
            gearbox_ratio=None if motor is None else motor.gearbox_ratio)

    def custom_data(self, joint_kind: str) -> dict:
        """The bag ``custom_data`` entries describing these limits (docs/executor.md)."""
        return {"rcdpr.cable_speed_limit": repr(self.cable_speed),
                "rcdpr.cable_accel_limit": repr(self.cable_accel),
                "rcdpr.platform_speed_limit": repr(self.platform_speed),
                "rcdpr.platform_accel_limit": repr(self.platform_accel),
                "rcdpr.joint_kind": joint_kind,
                "rcdpr.drum_radius": repr(self.drum_radius),
                "rcdpr.gearbox_ratio": repr(self.gearbox_ratio)}


@dataclass(frozen=True)
class Run:
    """One straight rest-to-rest motion of the platform, parameterized by TOPP-RA.

    Attributes
    ----------
    step : int
        Plan step the run belongs to (its exit points are that step's).
    first, last : int
        Path indices of the start and end point.
    start, direction : ndarray, shape (3,)
        Start position [m] and unit direction of the segment.
    length : float
        Segment length [m].
    rotation : ndarray, shape (3, 3)
        Constant platform orientation on the run.
    exit_points : ndarray, shape (m, 3)
        Exit points in use [m].
    s, sd, t : ndarray, shape (N + 1,)
        Grid of arc lengths [m], the speed ``ds/dt`` [m/s] there, and the time [s] from the
        run start at which each grid point is reached; ``sd[0] = sd[-1] = 0``.
    """

    step: int
    first: int
    last: int
    start: np.ndarray
    direction: np.ndarray
    length: float
    rotation: np.ndarray
    exit_points: np.ndarray
    s: np.ndarray
    sd: np.ndarray
    t: np.ndarray

    @property
    def duration(self) -> float:
        """Time the run takes [s]."""
        return float(self.t[-1])


@dataclass(frozen=True)
class PlanMotion:
    """The timed motion of a whole plan (see :func:`parameterize`).

    Attributes
    ----------
    limits : MotionLimits
    anchors : ndarray, shape (m, 3)
        Platform anchors ``b_i^p`` [m].
    runs : tuple of Run
        In execution order.
    step_runs : tuple of tuple of int
        Indices into ``runs`` of each step's runs (empty for a step that does not move).
    rest_points : ndarray of int, shape (n_steps,)
        Path index where each step starts at rest (the hand-over pose for ``k >= 1``).
    step_exit_points : ndarray, shape (n_steps, m, 3)
        Exit points of each step [m].
    step_rotations : ndarray, shape (n_steps, 3, 3)
        Orientation at each step's start.
    positions : ndarray, shape (n_P, 3)
        The path points [m].
    hold_times : ndarray, shape (n_steps,)
        Time at rest before each step [s] (the reconfiguration; 0 for step 0 unless given).
    step_durations : ndarray, shape (n_steps,)
        Motion time of each step [s].
    step_start : ndarray, shape (n_steps,)
        Absolute start time of each step's motion [s] (after its hold).
    """

    limits: MotionLimits
    anchors: np.ndarray
    runs: tuple
    step_runs: tuple
    rest_points: np.ndarray
    step_exit_points: np.ndarray
    step_rotations: np.ndarray
    positions: np.ndarray
    hold_times: np.ndarray
    step_durations: np.ndarray
    step_start: np.ndarray

    @property
    def n_steps(self) -> int:
        return len(self.step_runs)

    @property
    def duration(self) -> float:
        """Total task time [s]: every hold and every step's motion."""
        return float(self.step_start[-1] + self.step_durations[-1])

    @property
    def motion_time(self) -> float:
        """Time the platform moves [s] (holds excluded)."""
        return float(self.step_durations.sum())


class MotionSamples:
    """Set-points of the trajectory at a batch of times.

    Attributes
    ----------
    time : ndarray, shape (n,)
        Sample times [s] (absolute: from the task start, holds included).
    step : ndarray of int, shape (n,)
        Plan step of each sample.
    position, velocity, acceleration : ndarray, shape (n, 3)
        Platform CoM position [m], velocity [m/s], acceleration [m/s^2], base frame.
    rotation : ndarray, shape (n, 3, 3)
        Platform orientation (constant per run).
    length, cable_velocity, cable_acceleration : ndarray, shape (n, m)
        Cable lengths ``l_i`` [m] and their first two time derivatives.
    exit_points : ndarray, shape (n, m, 3)
        Exit points in use at each sample [m].
    path_index : ndarray of int, shape (n,)
        Last path point passed (by arc length along the run).
    """

    __slots__ = ("time", "step", "position", "velocity", "acceleration", "rotation", "length",
                 "cable_velocity", "cable_acceleration", "exit_points", "path_index", "_limits")

    def __init__(self, time, step, position, velocity, acceleration, rotation, length,
                 cable_velocity, cable_acceleration, exit_points, limits, path_index):
        self.time, self.step, self.path_index = time, step, path_index
        self.position, self.velocity, self.acceleration = position, velocity, acceleration
        self.rotation, self.exit_points = rotation, exit_points
        self.length, self.cable_velocity = length, cable_velocity
        self.cable_acceleration = cable_acceleration
        self._limits = limits

    def __len__(self) -> int:
        return int(self.time.shape[0])

    def joints(self, kind: str = "length") -> tuple:
        """Joint positions, velocities, accelerations, each shape (n, m).

        ``kind = "length"``: cable lengths [m, m/s, m/s^2]. ``kind = "drum_angle"``: the angle
        of the winch input shaft (the motor side of the gearbox) ``theta = rho_R l / r_W``
        [rad, rad/s, rad/s^2], zero at zero cable length, positive when paying cable out (the
        length grows); the drum itself turns ``l / r_W``. A cell adds its homing offset.

        Raises
        ------
        ProblemError
            An unknown ``kind``, or ``drum_angle`` without drum radius and gearbox ratio.
        """
        if kind == "length":
            return self.length, self.cable_velocity, self.cable_acceleration
        if kind == "drum_angle":
            lim = self._limits
            if lim.drum_radius is None or lim.gearbox_ratio is None:
                raise ProblemError("joint_kind", "drum_angle needs robot.motor (winch_diameter, "
                                   "gearbox_ratio)")
            k = lim.gearbox_ratio / lim.drum_radius
            return self.length * k, self.cable_velocity * k, self.cable_acceleration * k
        raise ProblemError("joint_kind", f"must be 'length' or 'drum_angle', got {kind!r}")


# ------------------------------------------------------------------------------ layout
def handover_index(step: np.ndarray, k: int) -> int:
    """Path index of the pose where reconfiguration ``k`` (entering step ``k``) happens.

    It is the first point of step ``k``: the platform reaches it in the old configuration and
    leaves it in the new one (see the module docstring). ``step`` is the per-point step array.
    """
    return int(np.flatnonzero(step == k)[0])


def _step_first(step: np.ndarray) -> np.ndarray:
    """First path index of each step from the per-point step array (steps 0..K-1 in order)."""
    n = step.shape[0]
    if n == 0:
        raise ProblemError("positions", "is empty; give at least one path point")
    if step[0] != 0 or np.any(np.diff(step) < 0) or np.any(np.diff(step) > 1):
        raise ProblemError("step", "must number the steps 0, 1, ... in path order without gaps")
    return np.flatnonzero(np.r_[True, np.diff(step) != 0])


def _straight_pieces(pts: np.ndarray, corner_angle: float) -> list[tuple[int, int]]:
    """Split a polyline (n, 3) into straight pieces (index pairs) at corners; drop repeats."""
    seg = np.diff(pts, axis=0)
    norm = np.linalg.norm(seg, axis=1)
    keep = np.flatnonzero(norm > 1e-12)                 # skip repeated points (zero length)
    if keep.size == 0:
        return []
    u = seg[keep] / norm[keep, None]
    cos = np.clip(np.einsum("ij,ij->i", u[1:], u[:-1]), -1.0, 1.0)
    corner = np.flatnonzero(np.arccos(cos) > corner_angle)    # between keep[j] and keep[j+1]
    bounds = [0] + [int(keep[j + 1]) for j in corner] + [pts.shape[0] - 1]
    return [(a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


# ------------------------------------------------------------------------------ TOPP-RA
class _LinePath:
    """``q(s) = [s, l_1(s), ..., l_m(s)]`` on a straight segment, for TOPP-RA."""

    def __init__(self, start, direction, length, rotation, exit_points, anchors):
        self.start, self.direction, self.L = start, direction, length
        self.rotation, self.exit_points, self.anchors = rotation, exit_points, anchors

    def __call__(self, ss, order=0):
        scalar = np.ndim(ss) == 0
        ss = np.atleast_1d(np.asarray(ss, dtype=float))
        length, lp, lpp = _cable_derivatives(self, self.anchors, ss)
        if order == 0:
            out = np.column_stack([ss, length])
        elif order == 1:
            out = np.column_stack([np.ones_like(ss), lp])
        elif order == 2:
            out = np.column_stack([np.zeros_like(ss), lpp])
        else:
            raise ValueError(f"order {order} not supported")
        return out[0] if scalar else out

    @property
    def dof(self) -> int:
        return 1 + self.exit_points.shape[0]

    @property
    def path_interval(self):
        return np.array([0.0, self.L])

    @property
    def waypoints(self):
        return None


def _cable_derivatives(seg, anchors: np.ndarray, s: np.ndarray):
    """Cable lengths and their derivatives along a straight segment at arc lengths ``s`` (n,).

    ``seg`` has ``start``, ``direction``, ``rotation``, ``exit_points`` (a :class:`Run`).
    Returns ``l, dl/ds, d2l/ds2`` of shape (n, m): ``l' = -u . d``, ``l'' = (1 - l'^2) / l``.
    """
    p = seg.start + s[:, None] * seg.direction
    g = statics.cable_geometry(seg.exit_points, p, seg.rotation, anchors)
    lp = -np.einsum("nij,j->ni", g.unit, seg.direction)
    lpp = (1.0 - lp ** 2) / g.length
    return g.length, lp, lpp


def _toppra_profile(path: _LinePath, limits: MotionLimits, grid_step: float):
    """Time-optimal rest-to-rest ``s(t)`` on a segment: grid ``s``, speeds ``sd``, times ``t``."""
    import toppra.algorithm as algo
    import toppra.constraint as con

    m = path.dof - 1
    n = max(MIN_GRID_INTERVALS, int(math.ceil(path.L / grid_step)))
    grid = np.linspace(0.0, path.L, n + 1)
    vc = CABLE_MARGIN * limits.cable_speed
    ac = CABLE_MARGIN * limits.cable_accel
    vp = PLATFORM_MARGIN * limits.platform_speed
    ap = PLATFORM_MARGIN * limits.platform_accel
    vlim = np.array([[-vp, vp]] + [[-vc, vc]] * m)
    alim = np.array([[-ap, ap]] + [[-ac, ac]] * m)
    inst = algo.TOPPRA([con.JointVelocityConstraint(vlim),
                        con.JointAccelerationConstraint(
                            alim, discretization_scheme=con.DiscretizationType.Interpolation)],
                       path, gridpoints=grid, solver_wrapper="seidel")
    out = inst.compute_parameterization(0.0, 0.0)
    sd = None if out is None else out[1]
    if sd is None or not np.all(np.isfinite(sd)):
        raise RcdprError(f"TOPP-RA found no parameterization of the segment from "
                         f"{path.start.tolist()} (length {path.L:.3f} m)")
    sd = np.maximum(np.asarray(sd, dtype=float), 0.0)
    sd[0] = sd[-1] = 0.0
    dt = 2.0 * np.diff(grid) / (sd[1:] + sd[:-1])           # constant s'' on every interval
    return grid, sd, np.r_[0.0, np.cumsum(dt)]


# ------------------------------------------------------------------------------ public
def parameterize(anchors: ArrayLike, positions: ArrayLike, rotations: ArrayLike,
                 step: ArrayLike, exit_points: ArrayLike, limits: MotionLimits,
                 hold_times: Optional[ArrayLike] = None, *,
                 corner_angle: float = DEFAULT_CORNER_ANGLE,
                 grid_step: float = DEFAULT_GRID_STEP) -> PlanMotion:
    """Time-parameterize a plan laid out per path point (as :class:`rcdpr.trajectory.Trajectory`).

    Parameters
    ----------
    anchors : array_like, shape (m, 3)
        Platform anchors ``b_i^p`` [m].
    positions : array_like, shape (n_P, 3)
        Path points [m], base frame.
    rotations : array_like, shape (n_P, 3, 3)
        Platform orientation at each point; must be constant between two stops.
    step : array_like of int, shape (n_P,)
        Plan step of each point (0, 1, ... in path order).
    exit_points : array_like, shape (n_P, m, 3)
        Exit points in use at each point [m] (constant within a step).
    limits : MotionLimits
    hold_times : array_like, shape (n_steps,), optional
        Time at rest before each step [s] (the pulley moves of its reconfiguration, e.g. from
        the sequencing); default zero.
    corner_angle : float
        Direction change [rad] above which the platform stops at a point.
    grid_step : float
        TOPP-RA grid spacing [m].

    Returns
    -------
    PlanMotion

    Raises
    ------
    ProblemError
        Bad shapes, non-finite values (naming the argument), steps out of order, an orientation
        change between two points without a stop, a negative hold time.
    RcdprError
        TOPP-RA found no parameterization (does not happen with positive limits: rest-to-rest
        motions are always feasible).
    """
    from rcdpr.constraints.validation import as_float_array

    if not isinstance(limits, MotionLimits):
        raise ProblemError("limits", f"must be a MotionLimits, got {type(limits).__name__}")
    b = as_float_array(anchors, "anchors")
    if b.ndim != 2 or b.shape[1] != 3:
        raise ProblemError("anchors", f"expected shape (m, 3), got {b.shape}")
    m = b.shape[0]
    pos = as_float_array(positions, "positions")
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise ProblemError("positions", f"expected shape (n, 3), got {pos.shape}")
    n = pos.shape[0]
    rot = as_float_array(rotations, "rotations")
    if rot.shape != (n, 3, 3):
        raise ProblemError("rotations", f"expected shape ({n}, 3, 3), got {rot.shape}")
    ep = as_float_array(exit_points, "exit_points")
    if ep.shape != (n, m, 3):
        raise ProblemError("exit_points", f"expected shape ({n}, {m}, 3), got {ep.shape}")
    st = np.asarray(step)
    if st.shape != (n,) or not np.issubdtype(st.dtype, np.integer):
        raise ProblemError("step", f"expected integers of shape ({n},), got {st.dtype} {st.shape}")
    firsts = _step_first(st)
    n_steps = firsts.shape[0]
    holds = np.zeros(n_steps) if hold_times is None else as_float_array(hold_times, "hold_times")
    if holds.shape != (n_steps,) or np.any(holds < 0):
        raise ProblemError("hold_times", f"expected {n_steps} non-negative times [s], got "
                           f"{holds.tolist()}")
    _positive(corner_angle, "corner_angle")
    _positive(grid_step, "grid_step")

    runs: list[Run] = []
    step_runs = []
    for k in range(n_steps):
        first = int(firsts[k])
        end = int(firsts[k + 1]) if k + 1 < n_steps else n - 1     # hand-over pose of k + 1
        ids = []
        for a, c in _straight_pieces(pos[first:end + 1], corner_angle):
            i0, i1 = first + a, first + c
            if np.abs(rot[i0:i1 + 1] - rot[i0]).max() > 1e-9:
                raise ProblemError("rotations", f"the orientation changes between points {i0} "
                                   f"and {i1} without a stop; the motion is at constant "
                                   f"orientation between stops")
            d = pos[i1] - pos[i0]
            L = float(np.linalg.norm(d))
            path = _LinePath(pos[i0], d / L, L, rot[i0], ep[first], b)
            s, sd, t = _toppra_profile(path, limits, grid_step)
            ids.append(len(runs))
            runs.append(Run(step=k, first=i0, last=i1, start=pos[i0].copy(), direction=d / L,
                            length=L, rotation=rot[i0].copy(), exit_points=ep[first].copy(),
                            s=s, sd=sd, t=t))
        step_runs.append(tuple(ids))
    durations = np.array([sum(runs[i].duration for i in ids) for ids in step_runs])
    start = np.cumsum(holds) + np.r_[0.0, np.cumsum(durations)[:-1]]
    return PlanMotion(limits=limits, anchors=b, runs=tuple(runs), step_runs=tuple(step_runs),
                      rest_points=firsts.astype(np.intp), step_exit_points=ep[firsts].copy(),
                      step_rotations=rot[firsts].copy(), positions=pos, hold_times=holds,
                      step_durations=durations, step_start=start)


def plan_motion(problem, plan, path=None, limits: Optional[MotionLimits] = None,
                hold_times: Optional[ArrayLike] = None, **kwargs) -> PlanMotion:
    """:func:`parameterize` a plan of ``problem`` (dict or Plan) on its path.

    ``limits`` defaults to :meth:`MotionLimits.from_problem`; ``kwargs`` go to
    :func:`parameterize`. Raises as :func:`rcdpr.trajectory.plan_trajectory` and
    :func:`parameterize`.
    """
    from rcdpr.execution.trajectory import plan_trajectory

    tr = plan_trajectory(problem, plan, path)
    lim = MotionLimits.from_problem(problem) if limits is None else limits
    return parameterize(problem.robot.anchors, tr.positions, tr.rotations, tr.step,
                        tr.exit_points, lim, hold_times, **kwargs)


def _profile_at(run: Run, tau: np.ndarray):
    """``s, s', s''`` of a run at times ``tau`` [s] from its start (clipped to the run)."""
    tau = np.clip(tau, 0.0, run.duration)
    i = np.clip(np.searchsorted(run.t, tau, side="right") - 1, 0, len(run.t) - 2)
    ds = np.diff(run.s)[i]
    u = (run.sd[i + 1] ** 2 - run.sd[i] ** 2) / (2.0 * ds)     # constant s'' on the interval
    dt = tau - run.t[i]
    sd = np.where(tau >= run.duration, 0.0, np.maximum(run.sd[i] + u * dt, 0.0))   # end: rest
    s = np.minimum(run.s[i] + run.sd[i] * dt + 0.5 * u * dt ** 2, run.s[i + 1])
    return s, sd, u


def sample_step(motion: PlanMotion, k: int, dt: float) -> MotionSamples:
    """Set-points of step ``k`` every ``dt`` seconds from its start, plus its end point.

    The first sample is at the step's start (at rest at the step's first point), the last at
    its end (at rest); ``time`` is absolute (``motion.step_start[k]`` + time in the step). A
    step that does not move gives one sample at rest.

    Raises
    ------
    ProblemError
        ``k`` out of range or ``dt`` not positive (field ``dt``).
    """
    dt = _positive(dt, "dt")
    if not 0 <= k < motion.n_steps:
        raise ProblemError("k", f"step {k} out of range (the plan has {motion.n_steps})")
    T = float(motion.step_durations[k])
    tau = np.arange(0.0, T, dt)
    if T - (tau[-1] if tau.size else -np.inf) > 1e-9 * max(T, 1.0):
        tau = np.r_[tau, T]
    if tau.size == 0:
        tau = np.zeros(1)
    lim = motion.limits
    ids = motion.step_runs[k]
    m = motion.anchors.shape[0]
    n = tau.size
    pos = np.empty((n, 3))
    vel = np.zeros((n, 3))
    acc = np.zeros((n, 3))
    rot = np.empty((n, 3, 3))
    length = np.empty((n, m))
    lv = np.zeros((n, m))
    la = np.zeros((n, m))
    ep = np.broadcast_to(motion.step_exit_points[k], (n, m, 3))
    idx = np.full(n, int(motion.rest_points[k]), dtype=np.intp)
    if not ids:
        pos[:] = motion.positions[motion.rest_points[k]]
        rot[:] = motion.step_rotations[k]
        length[:] = statics.cable_geometry(ep, pos, rot, motion.anchors).length
    else:
        bounds = np.r_[0.0, np.cumsum([motion.runs[i].duration for i in ids])]
        which = np.clip(np.searchsorted(bounds, tau, side="right") - 1, 0, len(ids) - 1)
        for j, ri in enumerate(ids):
            sel = np.flatnonzero(which == j)
            if sel.size == 0:
                continue
            run = motion.runs[ri]
            s, sd, sdd = _profile_at(run, tau[sel] - bounds[j])
            pos[sel] = run.start + s[:, None] * run.direction
            vel[sel] = sd[:, None] * run.direction
            acc[sel] = sdd[:, None] * run.direction
            rot[sel] = run.rotation
            ls, lp, lpp = _cable_derivatives(run, motion.anchors, s)
            length[sel] = ls
            lv[sel] = lp * sd[:, None]
            la[sel] = lpp * sd[:, None] ** 2 + lp * sdd[:, None]
            arc = (motion.positions[run.first:run.last + 1] - run.start) @ run.direction
            idx[sel] = run.first + np.searchsorted(arc, s + 1e-9, side="right") - 1
        # the end of the step is a stop: report rest there (not the rounding of the summed run
        # durations, nor the last interval's deceleration)
        end = np.abs(tau - T) <= 1e-12
        for arr in (vel, acc, lv, la):
            arr[end] = 0.0
    return MotionSamples(time=motion.step_start[k] + tau, step=np.full(n, k, dtype=np.intp),
                         position=pos, velocity=vel, acceleration=acc, rotation=rot,
                         length=length, cable_velocity=lv, cable_acceleration=la,
                         exit_points=np.ascontiguousarray(ep), limits=lim, path_index=idx)


def sample_plan(motion: PlanMotion, dt: float) -> list[MotionSamples]:
    """:func:`sample_step` of every step, in order (nothing is sampled during the holds)."""
    return [sample_step(motion, k, dt) for k in range(motion.n_steps)]
