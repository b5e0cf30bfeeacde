"""Why Step VII leaves path points uncovered, and what would cover them (the NO_PLAN hint).

A point that no configuration kept by Step VII (paper §3.7) covers has one of three causes, told
apart on the raw map ``F`` (eq. 10):

* **unreachable** -- no configuration of the layout is feasible there at all. No threshold
  helps; the task (path, wrench bounds, environment) or the layout must change. The hint names
  the constraints that fail there (share of the configurations failing each, from
  ``fmap.failed``).
* **isolated** -- configurations are feasible there only at single isolated points, which Step
  VII(a) removes whatever ``h1`` (:func:`rcdpr.planning.selection.clean_map`).
* **thresholds** -- a configuration is feasible there on a run of at least two points, but ``h1``
  or ``h2`` removes it. Then

  - ``h1* = min_i max_j len(run of C_j through P_i)`` is the largest ``h1`` that keeps, at every
    such point, the configuration with the longest run through it, and
  - ``h2* = min_i max_j p_j(h1')`` (``p_j`` of eq. 13 on the map cleaned with
    ``h1' = min(h1, h1*)``, ``j`` feasible at ``P_i`` after cleaning) the largest ``h2`` that
    keeps one of them.

  With ``h1 <= min(h1, h1*)`` and ``h2 <= min(h2, h2*)`` every such point is covered by a
  filtered configuration (lower thresholds keep a superset; a dominated configuration's
  dominator covers the same points), so the suggestion is one that works for coverage, not a
  fixed guess (the old hint suggested h1 = 10, h2 = 0.05 even when those were in use). A plan
  may still fail later for a hand-over (Corollary 2).

Settings are named with :func:`rcdpr.errors.setting`, so the message reads ``h1 = 10`` over ROS
and in Python, ``--h1 10`` on the command line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rcdpr.errors import setting
from rcdpr.planning.selection import clean_map, point_ranges, runs


@dataclass(frozen=True)
class CoverageDiagnosis:
    """Causes of the points Step VII leaves uncovered (inclusive 0-based point ranges).

    ``h1_max`` / ``h2_max`` are ``h1*`` / ``h2*`` of the module text (None without threshold
    points); ``failing`` is ``[(constraint, share of configurations failing it)]`` over the
    unreachable points, most frequent first (empty without ``fmap.failed``).
    """

    unreachable: list
    isolated: list
    thresholds: list
    h1: int
    h2: float
    h1_max: int | None
    h2_max: float | None
    failing: list

    def message(self) -> str:
        """One line for a :class:`rcdpr.errors.PlanningError`: every cause, with what to do."""
        parts = []
        if self.unreachable:
            why = ""
            if self.failing:
                why = " (" + ", ".join(f"{name} fails for {100 * share:.0f} % of them"
                                       for name, share in self.failing) + ")"
            parts.append(f"no configuration of the layout is feasible at the points "
                         f"{self.unreachable}{why}; no threshold helps there: change the path, "
                         "the wrench bounds, the environment or the layout")
        if self.isolated:
            parts.append(f"at the points {self.isolated} configurations are feasible only at "
                         "isolated single points, which Step VII(a) removes for any "
                         f"{setting('h1')}")
        if self.thresholds:
            h1 = min(self.h1, self.h1_max)
            h2 = _floor(min(self.h2, self.h2_max))
            change = [setting("h1", h1)] if h1 < self.h1 else []
            change += [setting("h2", f"{h2:g}")] if h2 < self.h2 else []
            parts.append(f"the points {self.thresholds} are feasible for configurations that "
                         f"the Step VII thresholds ({setting('h1', self.h1)}, "
                         f"{setting('h2', f'{self.h2:g}')}) remove; {' and '.join(change)} "
                         "keep(s) them")
        return "; ".join(parts)


def _floor(x: float, digits: int = 4) -> float:
    """``x`` rounded down to ``digits`` decimals (a suggested h2 must not exceed h2*)."""
    return math.floor(x * 10 ** digits + 1e-9) / 10 ** digits


def diagnose_coverage(fmap, covered, h1: int, h2: float) -> CoverageDiagnosis:
    """Why the points where ``covered`` is False are not covered after Step VII.

    Parameters
    ----------
    fmap : rcdpr.mapping.fmap.FeasibilityMap or array_like of bool, shape (n_C, n_P)
        The raw map (its ``failed`` bitmask, when present, names the failing constraints).
    covered : array_like of bool, shape (n_P,)
        Points covered by the configurations the planner kept.
    h1, h2 : the Step VII thresholds used.
    """
    f = np.asarray(getattr(fmap, "feasible", fmap), dtype=bool)
    missing = ~np.asarray(covered, dtype=bool)
    reach = f.any(axis=0)
    unreachable = missing & ~reach
    rc, start, stop = runs(f)
    length = stop - start
    keep = length >= 2
    best = np.zeros(f.shape[1], dtype=np.int64)           # longest run through each point
    for i in np.flatnonzero(missing & reach):
        inside = keep & (start <= i) & (i < stop)
        best[i] = int(length[inside].max()) if inside.any() else 0
    isolated = missing & reach & (best == 0)
    thr = missing & (best >= 2)
    h1_max = h2_max = None
    if thr.any():
        h1_max = int(best[thr].min())
        cleaned = clean_map(f, min(h1, h1_max))
        p = cleaned.sum(axis=1) / max(f.shape[1], 1)
        col = cleaned[:, thr]
        h2_max = float(np.where(col, p[:, None], -1.0).max(axis=0).min())
    failing = []
    failed = getattr(fmap, "failed", None)
    if unreachable.any() and failed is not None:
        from rcdpr.constraints.evaluate import CONSTRAINT_BITS

        sub = np.asarray(failed)[:, unreachable]
        shares = [(name, float(np.count_nonzero(sub & bit)) / sub.size)
                  for name, bit in CONSTRAINT_BITS.items()]
        failing = sorted([s for s in shares if s[1] > 0], key=lambda s: -s[1])
    return CoverageDiagnosis(unreachable=point_ranges(unreachable), isolated=point_ranges(isolated),
                             thresholds=point_ranges(thr), h1=int(h1), h2=float(h2),
                             h1_max=h1_max, h2_max=h2_max, failing=failing)
