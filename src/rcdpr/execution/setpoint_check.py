"""Check of a cable set-point stream against the winch limits, tick by tick (ROS-free).

What the simulated winch driver runs on every controller tick (``rcdpr/cable_states``) and on
every ``rcdpr/cable_trajectory`` point; independent of how the executor computed the stream.

Per tick, with the cable lengths ``L`` [m] and, if the stream fills them, velocities ``v``
[m/s] (joint values already converted to cable length):

* **non-finite**: any NaN/inf in ``L``, ``v`` or the efforts is counted (``nonfinite``), and the
  tick is not used for differences;
* **speed**: ``|v_i| <= v_max`` for the reported velocity, and the mean speed since the previous
  tick ``|l_i(t_k) - l_i(t_{k-1})| / dt <= v_max``. The mean over an interval never exceeds the
  largest speed inside it, so a violation of the second test is a true violation whatever the
  profile between ticks (it is what catches a stream that jumps from point to point with empty
  velocities: speed = spacing x rate);
* **acceleration**: the mean acceleration since the previous tick ``|v_i(t_k) - v_i(t_{k-1})| /
  dt <= a_max`` (from the reported velocities; if the stream has none, from the second
  difference of the lengths over the last three ticks, a weighted mean of the acceleration);
* **jumps**: the step of any cable between two consecutive set-points must not exceed
  ``v_max * tick + jump_tolerance``, with ``tick`` the stream's nominal period (given, or the
  median of the last 64 stamp intervals). Unlike the mean speed it does not grow with the time
  between the two set-points: a stream that pauses (a pulley move) and resumes 1.25 m further
  is a jump a winch cannot follow, however long the pause. It is never restarted, not even
  across a reconfiguration: the winch pays out and takes up continuously
  (:mod:`rcdpr.execution.pulley_move`);
* the speed and acceleration differences may be restarted by the caller: it passes the
  configuration each tick belongs to (``segment``) and a change restarts them.

A tick violates a limit when a value exceeds it by more than ``rel_tol`` (relative): the
executor's trajectory is time-optimal, so it runs *at* its limits, and the differences carry
the ns rounding of the stamps (1e-7 relative at 100 Hz). Times ``t`` are seconds from a
near origin (the winch driver: since its first set-point, from integer ns): a float of
epoch seconds resolves only ~0.24 us, which on the few-us interval before a ramp's last
sample is a percent of error in the differences.

Trajectory points (``JointTrajectory``: positions, velocities, accelerations per point, with
``time_from_start``) are checked the same way: reported velocities and accelerations against
the limits, non-finite values, and the mean speed between consecutive points.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Optional

import numpy as np


@dataclass
class SetpointStats:
    """Counters of :class:`SetpointChecker` (what the winch driver logs): ``events`` keeps the
    first ``max_events`` violation texts, ``recent`` the last 20, ``flagged`` counts them all.
    """

    ticks: int = 0
    speed_violations: int = 0
    accel_violations: int = 0
    nonfinite: int = 0
    max_speed: float = 0.0
    max_accel: float = 0.0
    trajectory_points: int = 0
    trajectory_violations: int = 0
    jumps: int = 0
    max_step: float = 0.0
    first_violation: Optional[str] = None
    events: list = field(default_factory=list)
    flagged: int = 0
    recent: deque = field(default_factory=lambda: deque(maxlen=20))

    def line(self) -> str:
        """``key=value`` summary (the winch driver's ``setpoint stats`` log line)."""
        return (f"ticks={self.ticks} speed_violations={self.speed_violations} "
                f"accel_violations={self.accel_violations} nonfinite={self.nonfinite} "
                f"max_speed_mps={self.max_speed:.4g} max_accel_mps2={self.max_accel:.4g} "
                f"trajectory_points={self.trajectory_points} "
                f"trajectory_violations={self.trajectory_violations} jumps={self.jumps} "
                f"max_step_m={self.max_step:.4g}")


class SetpointChecker:
    """Counts limit violations and non-finite values of a cable set-point stream.

    Parameters
    ----------
    speed_limit : float
        Cable speed bound ``v_max`` [m/s] (``inf``: not checked).
    accel_limit : float
        Cable acceleration bound ``a_max`` [m/s^2] (``inf``: not checked).
    rel_tol : float
        Relative excess tolerated before a value counts as a violation [-].
    max_events : int
        How many violation descriptions :attr:`SetpointStats.events` keeps.
    tick : float, optional
        Nominal period of the stream [s] for the jump test; default the median of the last
        64 stamp intervals (the test starts after 3 intervals).
    jump_tolerance : float
        Step [m] tolerated above ``v_max * tick`` (the stamps' ns rounding, a drive's
        position resolution); 1 mm by default.
    """

    def __init__(self, speed_limit: float, accel_limit: float, rel_tol: float = 1e-3,
                 max_events: int = 20, tick: Optional[float] = None,
                 jump_tolerance: float = 1e-3):
        self.v_max = float(speed_limit)
        self.a_max = float(accel_limit)
        self.rel_tol = float(rel_tol)
        self.max_events = int(max_events)
        self.tick_period = None if not tick else float(tick)
        self.jump_tol = float(jump_tolerance)
        self.stats = SetpointStats()
        self._hist: list = []          # [(t [s], L (m,), v (m,) or None)] of the segment, <= 2
        self._segment = None
        self._last = None              # (t, L) of the last finite tick, across segments
        self._intervals: deque = deque(maxlen=64)

    def nominal_tick(self) -> Optional[float]:
        """The stream period used by the jump test [s] (None: not known yet)."""
        if self.tick_period is not None:
            return self.tick_period
        return float(np.median(self._intervals)) if len(self._intervals) >= 3 else None

    def _jump(self, t: float, L: np.ndarray) -> None:
        if self._last is not None and self._last[1].shape == L.shape:
            t1, l1 = self._last
            if t > t1:
                self._intervals.append(t - t1)
            step = np.abs(L - l1)
            i = int(np.argmax(step)) if step.size else 0
            big = float(step[i]) if step.size else 0.0
            self.stats.max_step = max(self.stats.max_step, big)
            tick = self.nominal_tick()
            if tick is not None and big > self.v_max * tick + self.jump_tol:
                self.stats.jumps += 1
                self._flag("jump", f"t={t:.4f} s: cable {i} set-point stepped {big:.4g} m "
                                   f"since the previous one > v_max x tick + tolerance = "
                                   f"{self.v_max:.4g} x {tick:.4g} + {self.jump_tol:.4g} m")
        self._last = (t, L)

    def _flag(self, kind: str, where: str) -> None:
        if kind == "speed":
            self.stats.speed_violations += 1
        elif kind == "accel":
            self.stats.accel_violations += 1
        elif kind == "trajectory":
            self.stats.trajectory_violations += 1
        self.stats.flagged += 1
        self.stats.recent.append(where)
        if self.stats.first_violation is None:
            self.stats.first_violation = where
        if len(self.stats.events) < self.max_events:
            self.stats.events.append(where)

    def _over(self, value: float, limit: float) -> bool:
        return value > limit * (1.0 + self.rel_tol)

    def tick(self, t: float, lengths, velocities=None, efforts=None, segment=None) -> bool:
        """Check one tick at time ``t`` [s]; returns True if it violated nothing.

        ``lengths`` (m,) [m]; ``velocities`` (m,) [m/s] or empty/None when the stream does not
        fill them; ``efforts`` (m,) [N] (only checked for finiteness); ``segment``: any
        hashable naming the configuration (differences restart when it changes).
        """
        st = self.stats
        st.ticks += 1
        L = np.asarray(lengths, dtype=float).ravel()
        v = None if velocities is None or len(velocities) == 0 else \
            np.asarray(velocities, dtype=float).ravel()
        arrays = [L] + ([v] if v is not None else []) + (
            [np.asarray(efforts, dtype=float)] if efforts is not None and len(efforts) else [])
        if not all(np.isfinite(a).all() for a in arrays):
            st.nonfinite += 1
            self._hist = []
            return False
        before = st.speed_violations + st.accel_violations + st.jumps
        self._jump(t, L)
        if segment != self._segment:
            self._hist, self._segment = [], segment
        if v is not None:
            speed = float(np.max(np.abs(v), initial=0.0))
            st.max_speed = max(st.max_speed, speed)
            if self._over(speed, self.v_max):
                self._flag("speed", f"t={t:.4f} s: reported cable speed {speed:.4g} m/s > "
                                    f"{self.v_max:.4g} m/s")
        if self._hist:
            t1, l1, v1 = self._hist[-1]
            dt = t - t1
            if dt > 0:
                mean_speed = float(np.max(np.abs(L - l1) / dt, initial=0.0))
                st.max_speed = max(st.max_speed, mean_speed)
                if self._over(mean_speed, self.v_max):
                    self._flag("speed", f"t={t:.4f} s: cable moved at {mean_speed:.4g} m/s on "
                                        f"average since the last tick > {self.v_max:.4g} m/s")
                acc = None
                if v is not None and v1 is not None:
                    acc = float(np.max(np.abs(v - v1) / dt, initial=0.0))
                elif v is None and len(self._hist) == 2:
                    t0, l0, _ = self._hist[0]
                    d0, d1 = t1 - t0, dt
                    if d0 > 0:
                        a = 2.0 * ((L - l1) / d1 - (l1 - l0) / d0) / (d0 + d1)
                        acc = float(np.max(np.abs(a), initial=0.0))
                if acc is not None:
                    st.max_accel = max(st.max_accel, acc)
                    if self._over(acc, self.a_max):
                        self._flag("accel", f"t={t:.4f} s: cable acceleration {acc:.4g} m/s^2 "
                                            f"> {self.a_max:.4g} m/s^2")
        self._hist = (self._hist + [(t, L, v)])[-2:]
        return st.speed_violations + st.accel_violations + st.jumps == before

    def trajectory(self, times, positions, velocities=None, accelerations=None) -> int:
        """Check the points of one trajectory; returns the number of violating points.

        ``times`` (k,) [s] (``time_from_start``); ``positions`` (k, m) [m]; ``velocities`` and
        ``accelerations`` (k, m) or None / rows of NaN where a point left them empty.
        """
        st = self.stats
        t = np.asarray(times, dtype=float).ravel()
        p = np.asarray(positions, dtype=float).reshape(len(t), -1)
        bad = 0
        for k in range(len(t)):
            st.trajectory_points += 1
            what = []
            rows = [("position", p[k])]
            for name, arr in (("velocity", velocities), ("acceleration", accelerations)):
                if arr is not None:
                    row = np.asarray(arr, dtype=float).reshape(len(t), -1)[k]
                    if row.size and not np.isnan(row).all():
                        rows.append((name, row))
            if not all(np.isfinite(r).all() for _, r in rows):
                st.nonfinite += 1
                what.append("non-finite value")
            for name, row in rows:
                if name == "velocity" and self._over(float(np.nanmax(np.abs(row))), self.v_max):
                    what.append(f"velocity {np.nanmax(np.abs(row)):.4g} m/s")
                if name == "acceleration" and self._over(float(np.nanmax(np.abs(row))),
                                                         self.a_max):
                    what.append(f"acceleration {np.nanmax(np.abs(row)):.4g} m/s^2")
            if k and t[k] > t[k - 1]:
                mean = float(np.max(np.abs(p[k] - p[k - 1])) / (t[k] - t[k - 1]))
                if self._over(mean, self.v_max):
                    what.append(f"mean speed {mean:.4g} m/s since the previous point")
            if what:
                bad += 1
                self._flag("trajectory", f"trajectory point {k} (t={t[k]:.4f} s): "
                                         + ", ".join(what))
        return bad
