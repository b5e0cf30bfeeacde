"""A simulated clock for fake ExecutionPorts (``rcdpr.app.execution``) in tests without ROS.

``sleep`` advances the clock instead of waiting, so the times and stamps a session produces are
exact; a port that simulates a wait (an acknowledgement, a pulley travelling) advances ``t``.
"""

from __future__ import annotations


class SimClock:
    """The clock part of an ExecutionPort: ``now_ns``, ``monotonic`` and ``sleep`` on one
    simulated time ``t`` [s], starting at ``t0``."""

    def __init__(self, t0: float = 1000.0):
        self.t = float(t0)

    def now_ns(self) -> int:
        """The time stamp [ns] of the clock's time."""
        return int(round(self.t * 1e9))

    def monotonic(self) -> float:
        """The clock's time [s]."""
        return self.t

    def sleep(self, seconds: float) -> None:
        """Advance the clock by ``seconds`` [s] at once."""
        self.t += seconds
