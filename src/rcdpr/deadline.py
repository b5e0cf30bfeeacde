"""Deadlines and cancellation of long computations ("every long computation
cancellable, with its own deadline").

Every long computation of the core takes a ``should_cancel`` callable -- the map engine
(:func:`rcdpr.mapping.engine.compute_map`, between chunks), Step VII
(:func:`rcdpr.planning.selection.select_configurations`), both planners (the exact planner
between blocks of DP rows, i.e. path points, the paper planner between its stages) and the
verification between path points -- and polls it at those points: when it returns True the
computation raises :class:`rcdpr.errors.Cancelled`. A callable may also raise itself;
:class:`Deadline` does, with a :class:`rcdpr.errors.DeadlineExceeded` naming its stage, so one
object is both a stage's time limit and the caller's cancel flag.
"""

from __future__ import annotations

import math
import time
from typing import Callable, Optional

from rcdpr.errors import Cancelled, DeadlineExceeded, ProblemError


class Deadline:
    """A stage's time limit (and an outer cancel flag) as a ``should_cancel`` callable.

    Parameters
    ----------
    stage : str
        Named in the error, e.g. ``"Step VII selection"``.
    seconds : float or None
        Time allowed from construction [s], finite and > 0; ``None`` or 0: no limit.
    knob : str
        What sets ``seconds`` (a node parameter), named in the error.
    should_cancel : callable () -> bool, optional
        An outer cancel flag (node shutdown, a cancelled goal), polled too.

    Calling it returns False, or raises :class:`DeadlineExceeded` (time is up) or
    :class:`Cancelled` (``should_cancel()`` is True).
    """

    def __init__(self, stage: str, seconds: Optional[float] = None, knob: str = "",
                 should_cancel: Optional[Callable[[], bool]] = None):
        if seconds is not None and (isinstance(seconds, bool) or not math.isfinite(seconds)
                                    or seconds < 0):
            raise ProblemError(knob or "deadline", f"must be a finite time >= 0 [s] (0: none), "
                                                   f"got {seconds!r}")
        self.stage, self.knob = stage, knob
        self.seconds = float(seconds) if seconds else None
        self.end = None if self.seconds is None else time.monotonic() + self.seconds
        self._outer = should_cancel

    def __call__(self) -> bool:
        if self._outer is not None and self._outer():
            raise Cancelled(f"{self.stage}: cancelled")
        if self.end is not None and time.monotonic() > self.end:
            raise DeadlineExceeded(self.stage, self.seconds, self.knob)
        return False


def poll(should_cancel: Optional[Callable[[], bool]], stage: str) -> None:
    """Raise :class:`Cancelled` naming ``stage`` when ``should_cancel()`` is True (or let it
    raise its own error); nothing when it is None.
    """
    if should_cancel is not None and should_cancel():
        raise Cancelled(f"{stage}: cancelled")
