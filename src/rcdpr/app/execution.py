"""Running a reconfiguration plan: the executor's step loop behind a small port (ROS-free).

:func:`prepare_task` does every check and computation before anything moves (robot identity,
time parameterization, set-points, the order of the exit-point changes); an
:class:`ExecutionSession` then runs the task step by step through an :class:`ExecutionPort`,
which the executor node implements over ROS (messages, bag, goal handle) and a test implements
with lists and a simulated clock. The protocol is docs/executor.md ("The reconfiguration
handshake", "Motion, cancel, pause"):

* per step ``k``: the exit-point changes one cable at a time in the statically safe order, the
  platform at rest (:mod:`rcdpr.execution.reconfiguration`): per move the winch pay-out
  streamed as set-points, the request of the pulley travel and its acknowledgement, the winch
  take-up streamed; before a reconfiguration that needs the platform supported, the detour to
  the nearest verified declared support and the cell's confirmation (and the return after it);
  a step without changes (step 0) asks for the whole step to be confirmed;
* then the step's joint trajectory, published :data:`LEAD` seconds before its first point is
  due, and the set-point stream at the times the trajectory gives (stamps are the times the
  set-points are due, not when they were published);
* pause and cancel take effect only where the platform is at rest: a stop trajectory is
  published, and on resume the rest of the step, every later stamp shifted by the time held.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Protocol, Sequence

import numpy as np

from rcdpr.errors import RcdprError
from rcdpr.execution import motion as M
from rcdpr.execution import plan_layout as PL
from rcdpr.execution import pulley_move as PM
from rcdpr.execution.reconfiguration import plan_reconfiguration

#: A trajectory is published this long [s] before its first point is due (its header stamp),
#: so the controllers have it in time; the set-point stream starts then too.
LEAD = 0.005
#: Poll period [s] while waiting for an acknowledgement (cancel is checked this often).
ACK_POLL = 0.05
#: Poll period [s] while paused.
PAUSE_POLL = 0.02
#: ``cable`` of a request / acknowledgement that covers the whole step (no single change).
WHOLE_STEP = -1

# feedback states (the port maps them onto its message's constants)
RECONFIGURING, WAITING_ACK, MOVING, PAUSED = "reconfiguring", "waiting_ack", "moving", "paused"
SUPPORTING = "supporting"


class Canceled(Exception):
    """The client cancelled the task (raised at a stop of the platform or while waiting)."""


class ExecutionError(RcdprError):
    """The task stopped on the cell's side; the text says what happened and where."""


class AckTimeout(ExecutionError):
    """No acknowledgement of an exit-point change within the ack timeout (the pulley did not
    move).
    """


class ReconfigurationFailed(ExecutionError):
    """The pulley controllers reported that an exit-point change failed."""


class SupportTimeout(ExecutionError):
    """No confirmation that the platform is supported came in time (pulleys not moved)."""


class NoSupport(ExecutionError):
    """The cell declined to confirm a support (pulleys not moved)."""


@dataclass(frozen=True)
class Ack:
    """An acknowledgement of one exit-point change (or of the whole step)."""

    success: bool
    message: str = ""


@dataclass(frozen=True)
class Change:
    """One exit-point change: 0-based ``cable`` from ``before`` (3,) to ``after`` (3,) [m];
    ``exit_points`` (m, 3) [m] are those in use once it is done.
    """

    cable: int
    before: np.ndarray
    after: np.ndarray
    exit_points: np.ndarray
    move: Optional[PM.PulleyMove] = None
    supported: bool = False


@dataclass(frozen=True)
class ExecutionSettings:
    """What a task runs with: ``ack_timeout`` [s] per acknowledgement (beyond a pulley move's
    expected duration), bag ``flush_period`` [s], maximum ``marker_rate`` [Hz] while moving (0:
    no marker updates while moving), ``support_timeout`` [s] for the support confirmation.
    """

    ack_timeout: float = 10.0
    flush_period: float = 1.0
    marker_rate: float = 5.0
    support_timeout: float = 60.0


class ExecutionPort(Protocol):
    """What a session needs of the cell. Stamps are nanoseconds of the port's clock (ROS time
    for the node); ``monotonic`` / ``sleep`` pace the stream [s].
    """

    ack_topic: str  # where acknowledgements come from (named in the timeout message)

    def now_ns(self) -> int: ...

    def monotonic(self) -> float: ...

    def sleep(self, seconds: float) -> None: ...

    def cancel_requested(self) -> bool: ...

    def paused(self) -> bool: ...

    def publish_plan(self, stamp_ns: int) -> None: ...

    def request_change(self, step: int, change: Optional[Change], stamp_ns: int) -> None:
        """Publish the request of step ``step``'s ``change`` (None: the whole step)."""

    def wait_ack(self, step: int, cable: int, timeout: float) -> Optional[Ack]:
        """The acknowledgement of (step, cable) if it came or comes within ``timeout`` [s]."""

    def request_support(self, step: int, where: str) -> None:
        """Ask the cell to confirm that the platform is supported (``where``: a description)."""

    def wait_support(self, step: int, timeout: float) -> Optional[Ack]:
        """The cell's answer to :meth:`request_support` if it came within ``timeout`` [s]."""

    def publish_trajectory(self, stamp_ns: int, start_ns: int, times, q, v, a) -> None:
        """Joint trajectory starting at ``start_ns``: ``times`` (n,) [s] from its first point,
        joint positions / velocities / accelerations (n, m); n = 0 means stop.
        """

    def publish_setpoint(self, stamp_ns: int, position, quaternion, q, v, tension) -> None:
        """Platform pose (position (3,) [m], quaternion x, y, z, w) and cable states (m,)."""

    def publish_markers(self, step: int, path, exit_points, position, rotation,
                        configuration: int) -> None:
        """Markers of step ``step``: ``path`` (n, 3) [m], ``exit_points`` (m, 3) [m], the
        platform at ``position`` (3,) [m] / ``rotation`` (3, 3), the configuration index.
        """

    def feedback(self, step: int, path_index: int, state: str) -> None: ...

    def flush(self) -> None: ...

    def log(self, level: str, text: str) -> None: ...


@dataclass(frozen=True)
class Task:
    """A plan ready to run: its layout, motion, per-step set-points, exit-point changes and
    configuration index per step.
    """

    layout: PL.PlanLayout
    motion: M.PlanMotion
    setpoints: list
    changes: list
    configurations: Sequence[int]
    joint_kind: str
    reconfigurations: Sequence = ()

    @property
    def sequences(self) -> list:
        """The ReconfigurationSequence of every step (None for step 0), for the bag."""
        return [q for q, _ in self.changes]


def prepare_task(problem, plan_robot_id: str, layout: PL.PlanLayout, configurations,
                 limits: M.MotionLimits, dt: float, joint_kind: str = "length", *,
                 supports=None, pulley_speed: float = PM.DEFAULT_PULLEY_SPEED,
                 payout_slack: float = PM.DEFAULT_PAYOUT_SLACK, constraints=None) -> Task:
    """Every check and computation before anything moves; raises a ProblemError to refuse.

    ``configurations``: the configuration index of each step; ``dt`` the set-point period [s];
    ``supports`` (s, 3) [m]: declared support positions; ``pulley_speed`` [m/s] and
    ``payout_slack`` [m]: :func:`rcdpr.execution.pulley_move.plan_moves`; ``constraints``: the
    :class:`rcdpr.constraints.evaluate.ConstraintSettings` checked on a support detour (default
    all four).
    """
    PL.check_robot(plan_robot_id, problem)
    configs = [int(c) for c in configurations]
    try:
        motion, sps = PL.task_setpoints(problem, layout, limits, dt, joint_kind)
        changes = [PL.change_steps(problem, layout, k) for k in range(layout.n_steps)]
        recs = [None if seq is None or not moves else plan_reconfiguration(
            problem, layout, k, seq, configs[k - 1:k + 1], limits, dt, supports=supports,
            settings=constraints, pulley_speed=pulley_speed, payout_slack=payout_slack)
            for k, (seq, moves) in enumerate(changes)]
    except (OverflowError, FloatingPointError) as exc:
        # finite but huge values (a pose at 1e308 m) overflow in the time parameterization
        raise PL.NonFiniteSetpointError("plan", f"its values are too large to be executed "
                                        f"({type(exc).__name__}); nothing moved") from None
    return Task(layout=layout, motion=motion, setpoints=sps, changes=changes,
                configurations=configs, joint_kind=joint_kind, reconfigurations=recs)


class ExecutionSession:
    """Runs one :class:`Task` through a port; ``steps_done`` and ``last_point`` say how far it
    got (also after an exception).
    """

    def __init__(self, task: Task, port: ExecutionPort,
                 settings: ExecutionSettings = ExecutionSettings()):
        self.task, self.port, self.settings = task, port, settings
        self.steps_done, self.last_point = 0, 0
        self.reconfiguration_time = 0.0        # [s] spent in reconfigurations (port clock)
        self._step, self._path_index, self._state = 0, 0, RECONFIGURING

    def _feedback(self, state: Optional[str] = None) -> None:
        if state is not None:
            self._state = state
        self.port.feedback(self._step, self._path_index, self._state)

    def run(self) -> None:
        """Run every step; raises :class:`Canceled` or an :class:`ExecutionError`."""
        task, port = self.task, self.port
        lay = task.layout
        port.publish_plan(port.now_ns())
        for k in range(lay.n_steps):
            self._step, self._path_index = k, int(lay.first[k])
            self._feedback(RECONFIGURING)
            seq, moves = task.changes[k]
            if seq is not None and seq.supported:
                port.log("warn", f"step {k}: no order keeps the platform up: the platform must "
                         f"be supported during this reconfiguration")
            rec = task.reconfigurations[k] if task.reconfigurations else None
            if rec is not None:
                self._reconfigure(k, rec, moves)
            else:
                for cable, before, after, eps in moves:
                    self._change(k, Change(cable, before, after, eps))
            if not moves:
                self._change(k, None)
            port.flush()
            first = int(lay.first[k])
            port.publish_markers(k, lay.positions, lay.step_exit_points[k],
                                 lay.positions[first], lay.rotations[first],
                                 task.configurations[k])
            self._stream(k, task.setpoints[k])
            self.steps_done = k + 1
            port.flush()

    def _reconfigure(self, k: int, rec, moves) -> None:
        """The reconfiguration entering step ``k``: support detour, per move pay-out, request
        and ack, take-up; the time spent is added to :attr:`reconfiguration_time`.
        """
        port = self.port
        t0 = port.monotonic()
        try:
            if rec.supported:
                self._support(k, rec)
            for (cable, before, after, eps), mv, (pay, take) in zip(moves, rec.moves,
                                                                  rec.ramps):
                self._stream(k, pay, RECONFIGURING)
                self._change(k, Change(cable, before, after, eps, mv, rec.supported))
                self._stream(k, take, RECONFIGURING)
            if rec.detour is not None and rec.detour.back is not None:
                port.log("info", f"step {k}: returning from the support to the path")
                self._stream(k, PL.StepSetpoints(rec.detour.back, rec.detour_tensions[1]),
                             SUPPORTING)
        finally:
            self.reconfiguration_time += port.monotonic() - t0

    def _support(self, k: int, rec) -> None:
        """Go to the support (if one verified) and wait for the cell's confirmation."""
        port, d = self.port, rec.detour
        self._feedback(SUPPORTING)
        if d.support is not None:
            port.log("info", f"step {k}: the platform must be supported: going to the support "
                     f"at {np.round(d.support, 3).tolist()} m ({d.duration:.1f} s there and "
                     f"back)")
            if d.approach is not None:
                self._stream(k, PL.StepSetpoints(d.approach, rec.detour_tensions[0]),
                             SUPPORTING)
            where = f"at the support {np.round(d.support, 3).tolist()} m"
        else:
            why = "; ".join(f"{np.round(s, 3).tolist()}: {r}" for s, r in d.rejected) or \
                "none declared"
            port.log("warn", f"step {k}: the platform must be supported and no declared support "
                     f"is reachable ({why}); holding at the hand-over pose and asking for a "
                     f"support confirmation")
            where = "at the hand-over pose (no declared support reachable)"
        port.request_support(k, where)
        timeout = self.settings.support_timeout
        deadline = port.monotonic() + timeout
        ack = port.wait_support(k, 0.0)
        while ack is None:
            if port.cancel_requested():
                raise Canceled()
            if port.monotonic() >= deadline:
                raise SupportTimeout(f"step {k}: no confirmation that the platform is supported "
                                     f"{where} within {timeout:g} s; the pulleys were not moved")
            ack = port.wait_support(k, ACK_POLL)
        if not ack.success:
            raise NoSupport(f"step {k}: the cell did not confirm a support {where}: "
                            f"{ack.message or '(no reason given)'}; the pulleys were not moved")
        port.log("info", f"step {k}: support confirmed {where}")

    def _change(self, k: int, change: Optional[Change]) -> None:
        """Request one exit-point change (None: the whole step) and wait for its ack."""
        port = self.port
        port.request_change(k, change, port.now_ns())
        what = "configuration" if change is None else f"cable {change.cable}"
        port.log("info", f"step {k}: requested {what} (configuration "
                 f"{self.task.configurations[k]})")
        self._feedback(WAITING_ACK)
        timeout = self.settings.ack_timeout + (
            change.move.travel_time if change is not None and change.move is not None else 0.0)
        deadline = port.monotonic() + timeout
        cable = WHOLE_STEP if change is None else change.cable
        ack = port.wait_ack(k, cable, 0.0)
        while ack is None:
            if port.cancel_requested():
                raise Canceled()
            if port.monotonic() >= deadline:
                raise AckTimeout(f"step {k}: no acknowledgement of the {what} change on "
                                 f"{port.ack_topic} within {timeout:g} s; "
                                 + ("nothing moved" if change is None or change.move is None
                                    else f"the pulley did not move, its cable paid out to "
                                    f"{change.move.length_payout:.3f} m"))
            ack = port.wait_ack(k, cable, ACK_POLL)
        if not ack.success:
            raise ReconfigurationFailed(f"step {k}: the pulley controllers reported a failure "
                                        f"({what}): {ack.message or '(no reason given)'}")

    def _trajectory(self, sp, j0: int, stamp_ns: int) -> None:
        """Publish at ``stamp_ns`` the step's trajectory from sample ``j0`` on, starting
        :data:`LEAD` later (none left: a stop, effective at once).
        """
        s = sp.samples
        left = j0 < len(s)
        t0 = s.time[j0] if left else 0.0
        start = stamp_ns + int(LEAD * 1e9) if left else stamp_ns
        self.port.publish_trajectory(stamp_ns, start, s.time[j0:] - t0,
                                     *(x[j0:] for x in s.joints(self.task.joint_kind)))

    def _hold(self, sp, j: int) -> float:
        """At a stop (sample ``j``): honour cancel and pause; returns the time held [s]."""
        port = self.port
        if not (port.cancel_requested() or port.paused()):
            return 0.0
        t0 = port.monotonic()
        self._trajectory(sp, len(sp.samples), port.now_ns())       # the controllers hold
        resume = self._state
        self._feedback(PAUSED)
        while port.paused() and not port.cancel_requested():
            port.sleep(PAUSE_POLL)
        if port.cancel_requested():
            raise Canceled()
        self._state = resume
        self._trajectory(sp, j, port.now_ns())                     # the rest of the step
        return port.monotonic() - t0 + LEAD

    def _stream(self, k: int, sp, state: str = MOVING) -> None:
        """Stream step ``k``'s set-points at their times (feedback ``state``); hold only where
        the platform and every cable rest.
        """
        port, lay, cfg = self.port, self.task.layout, self.settings
        s = sp.samples
        q, v, _ = s.joints(self.task.joint_kind)
        quat = lay.quaternions[s.path_index]
        rest = np.all(s.velocity == 0, axis=1) & np.all(s.cable_velocity == 0, axis=1)
        if port.cancel_requested():
            raise Canceled()
        t0 = port.now_ns()
        self._trajectory(sp, 0, t0)
        self._state = state
        start = port.monotonic() + LEAD - s.time[0]
        # stamps in integer ns on the port clock: a float of epoch seconds resolves only
        # ~0.24 us, a percent of the few-us interval before a winch ramp's last sample
        ros_start = t0 + int(round((LEAD - s.time[0]) * 1e9))          # [ns]
        last_flush = last_marker = port.monotonic()
        for j in range(len(s)):
            delay = start + s.time[j] - port.monotonic()
            if delay > 0:
                port.sleep(delay)
            port.publish_setpoint(ros_start + int(round(s.time[j] * 1e9)), s.position[j],
                                  quat[j], q[j], v[j], sp.tensions[j])
            if j == 0 or s.path_index[j] != self._path_index or j == len(s) - 1:
                self._path_index = self.last_point = int(s.path_index[j])
                self._feedback()
            t = port.monotonic()
            if cfg.marker_rate > 0 and t - last_marker >= 1.0 / cfg.marker_rate:
                port.publish_markers(k, lay.positions, s.exit_points[j], s.position[j],
                                     s.rotation[j], self.task.configurations[k])
                last_marker = t
            if t - last_flush >= cfg.flush_period:
                port.flush()
                last_flush = t
            if rest[j]:                                # at rest: pause / cancel take effect
                held = self._hold(sp, j)
                start, ros_start = start + held, ros_start + int(round(held * 1e9))
