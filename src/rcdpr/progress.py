"""Progress of the long stages: one callback type for the map, Step VII, the planners, the
verification between path points and the reconfiguration sequencing.

A stage reports :class:`Update` values to a :data:`ProgressCallback` -- a plain callable taking
one ``Update`` -- through a :class:`Tracker`, which guarantees what a consumer relies on:

* the first report of a stage has ``done = 0``, the last ``done = total`` (when the stage
  completes; a cancelled or failed stage just stops);
* ``done`` never decreases within a stage (``total`` may grow when a stage learns of more
  work, e.g. the refinements of the exact planner's ``mu5`` search, never below ``done``);
* ``eta`` is the time left [s] at the stage's mean rate so far (``nan`` while unknown).

``None`` is the no-op default everywhere (the core never prints). The front ends consume the
same updates: :class:`TerminalProgress` (the CLI: a bar on a TTY, otherwise sparse log lines,
always on stderr so that stdout stays parseable), :func:`log_reporter` (the nodes' loggers, at
a bounded rate) and :func:`fanout` (several consumers, e.g. action feedback and a logger).

Example::

    with Tracker(progress, "verification between path points", n, "samples") as t:
        for block in blocks:
            ...
            t.advance(len(block))
"""

from __future__ import annotations

import math
import sys
import threading
import time
from dataclasses import dataclass
from typing import Callable, Optional

__all__ = ["Update", "ProgressCallback", "Tracker", "fanout", "throttle", "log_reporter",
           "format_update", "TerminalProgress"]


@dataclass(frozen=True)
class Update:
    """One progress report of a stage.

    Attributes
    ----------
    stage : str
        The stage, e.g. ``"feasibility map"``, ``"Step VII selection: dominance"``.
    done, total : float
        Work done and total work of the stage, in ``unit`` (``0 <= done <= total``).
    unit : str
        What is counted (``"configurations"``, ``"path points"``, ``"samples"``).
    elapsed : float
        Time since the stage started [s].
    eta : float
        Estimated time left [s]; ``nan`` while unknown, 0 when done.
    """

    stage: str
    done: float
    total: float
    unit: str = ""
    elapsed: float = 0.0
    eta: float = float("nan")

    @property
    def fraction(self) -> float:
        """``done / total`` in [0, 1] (1 for an empty stage)."""
        return 1.0 if self.total <= 0 else min(1.0, self.done / self.total)

    @property
    def finished(self) -> bool:
        return self.done >= self.total


#: What every long stage of the core accepts as ``progress=`` (``None``: no reports).
ProgressCallback = Callable[[Update], None]


class Tracker:
    """Reports one stage to a :data:`ProgressCallback` (a no-op when it is ``None``).

    Parameters
    ----------
    callback : ProgressCallback or None
    stage : str
    total : float
        Work of the stage (>= 0), in ``unit``.
    unit : str
    done : float
        Work already done when the stage starts (a resumed map); the ETA counts only the rate
        of this run.
    clock : callable () -> float
        Monotonic time [s] (tests inject a fake one).

    Used as a context manager it reports ``done`` at entry and ``total`` at a normal exit.
    Thread safe: chunks finishing on several threads may call :meth:`advance`.
    """

    def __init__(self, callback: Optional[ProgressCallback], stage: str, total: float,
                 unit: str = "", *, done: float = 0.0, clock: Callable[[], float] = time.monotonic):
        self.callback, self.stage, self.unit, self.clock = callback, stage, unit, clock
        self.total = max(float(total), 0.0)
        self.done = self.done0 = min(max(float(done), 0.0), self.total)
        self.t0 = clock()
        self._lock = threading.Lock()
        self._sent = None                      # (done, total) of the last report

    def __enter__(self) -> "Tracker":
        self.report()
        return self

    def __exit__(self, kind, value, tb) -> None:
        if kind is None:
            self.finish()

    def report(self) -> None:
        """Send the current state (again)."""
        cb = self.callback
        if cb is None:
            return
        self._sent = (self.done, self.total)
        elapsed = self.clock() - self.t0
        new, left = self.done - self.done0, self.total - self.done
        eta = 0.0 if left <= 0 else (elapsed / new * left if new > 0 else math.nan)
        cb(Update(self.stage, self.done, self.total, self.unit, elapsed, float(eta)))

    def update(self, done: float, total: Optional[float] = None) -> None:
        """Set the work done (never below the last value) and optionally a larger total;
        reported when either changed since the last report (a stage ends once).
        """
        with self._lock:
            if total is not None:
                self.total = max(self.total, float(total))
            self.done = min(max(self.done, float(done)), self.total)
            if self._sent != (self.done, self.total):
                self.report()

    def advance(self, n: float = 1.0) -> None:
        """Add ``n`` to the work done."""
        self.update(self.done + n)

    def finish(self) -> None:
        """Report the stage complete (``done = total``)."""
        self.update(self.total)


def fanout(*callbacks: Optional[ProgressCallback]) -> Optional[ProgressCallback]:
    """One callback calling each of ``callbacks`` (``None`` entries skipped; ``None`` if none)."""
    cbs = [c for c in callbacks if c is not None]
    if not cbs:
        return None
    if len(cbs) == 1:
        return cbs[0]

    def call(u: Update) -> None:
        for c in cbs:
            c(u)
    return call


def throttle(callback: ProgressCallback, period: float,
             clock: Callable[[], float] = time.monotonic) -> ProgressCallback:
    """Forward at most one update per ``period`` [s], plus the first and the last
    (``done = total``) of every stage, so that a consumer (a log, a topic) sees a bounded rate
    but every start and completion.
    """
    last: dict = {}
    lock = threading.Lock()

    def call(u: Update) -> None:
        now = clock()
        with lock:
            t = last.get(u.stage)
            if not (t is None or u.finished or now - t >= period):
                return
            last[u.stage] = now
        callback(u)
    return call


def _duration(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    s = max(0.0, s)
    if s < 60:
        return f"{s:.0f} s" if s >= 10 else f"{s:.1f} s"
    if s < 3600:
        return f"{int(s // 60)} min {int(s % 60):02d} s"
    return f"{int(s // 3600)} h {int(s % 3600 // 60):02d} min"


def format_update(u: Update) -> str:
    """``"feasibility map: 270 / 540 configurations (50 %), 12 s elapsed, about 12 s left"``."""
    num = (lambda x: f"{x:,.0f}") if float(u.total).is_integer() else (lambda x: f"{x:,.3g}")
    text = (f"{u.stage}: {num(u.done)} / {num(u.total)}{' ' + u.unit if u.unit else ''} "
            f"({100 * u.fraction:.0f} %), {_duration(u.elapsed)} elapsed")
    if u.finished:
        return text + ", done"
    return text + (f", about {_duration(u.eta)} left" if math.isfinite(u.eta) else "")


def log_reporter(log: Callable[[str], None], period: float = 5.0, min_seconds: float = 1.0,
                 clock: Callable[[], float] = time.monotonic) -> ProgressCallback:
    """A callback writing :func:`format_update` lines to ``log`` (e.g. a node logger's
    ``info``): nothing for the first ``min_seconds`` [s] of a stage (short stages stay
    silent), then at most one line every ``period`` [s] per stage, and the stage's end.
    """
    lines = throttle(lambda u: log(format_update(u)), period, clock)

    def call(u: Update) -> None:
        if u.elapsed >= min_seconds:
            lines(u)
    return call


def _count(x: float):
    """``x`` as an int when it is whole (tqdm shows ``3/8``, not ``3.0/8.0``)."""
    return int(x) if float(x).is_integer() else float(x)


class TerminalProgress:
    """The CLI's consumer: a bar per stage on ``stream`` when it is a terminal, otherwise
    :func:`log_reporter` lines every ``period`` [s]; nothing with ``enabled=False``. Stages
    shorter than ``min_seconds`` [s] show nothing.

    Call it with updates (it is a :data:`ProgressCallback`); :meth:`close` ends the open bar.
    Everything goes to ``stream`` (default stderr), never to stdout.
    """

    def __init__(self, stream=None, *, enabled: bool = True, period: float = 10.0,
                 min_seconds: float = 1.0):
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(isatty and isatty())
        self.lines = log_reporter(lambda s: print(s, file=self.stream, flush=True), period,
                                  min_seconds)
        self.min_seconds = min_seconds
        self._bar = None
        self._stage = None

    def __call__(self, u: Update) -> None:
        if not self.enabled:
            return
        if not self.tty:
            self.lines(u)
            return
        if u.stage != self._stage:
            self.close()
            self._stage = u.stage
        if self._bar is None:
            if u.elapsed < self.min_seconds:
                return                       # a short stage draws no bar
            from tqdm import tqdm

            self._bar = tqdm(total=_count(u.total), desc=u.stage,
                             unit=f" {u.unit}" if u.unit else "it", file=self.stream,
                             leave=True, dynamic_ncols=True,
                             bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt}{unit} "
                                        "[{elapsed}<{remaining}]")
            self._bar.start_t -= u.elapsed     # the stage's own elapsed time, not the bar's
        if _count(u.total) != self._bar.total:
            self._bar.total = _count(u.total)
        self._bar.n = _count(u.done)
        self._bar.refresh()
        if u.finished:
            self.close()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        self._stage = None

    def __enter__(self) -> "TerminalProgress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
