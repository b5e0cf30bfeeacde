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

The message (:meth:`CoverageDiagnosis.message`) has a short first line -- the points and the
constraint -- and then one line each for the objects and cables responsible (when the problem
is known: :meth:`CoverageDiagnosis.with_culprits`, from
:func:`rcdpr.constraints.diagnosis.object_collision_counts` on the unreachable points), the
thresholds that would help, and the commands that show more. :class:`NoPlanError` carries the
diagnosis itself, so that the ROS layer can send it as fields.

Settings are named with :func:`rcdpr.errors.setting`, so the message reads ``h1 = 10`` over ROS
and in Python, ``--h1 10`` on the command line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rcdpr.errors import PlanningError, setting
from rcdpr.planning.selection import clean_map, point_ranges, runs

#: at most this many point ranges / objects are listed in a message (the fields have all)
_MAX_LISTED = 6


def format_ranges(ranges) -> str:
    """``"3-9, 12"`` of inclusive point ranges ``[(3, 9), (12, 12)]`` (then ``+N more``)."""
    items = [f"{a}" if a == b else f"{a}-{b}" for a, b in ranges]
    more = len(items) - _MAX_LISTED
    return ", ".join(items[:_MAX_LISTED]) + (f" (+{more} more)" if more > 0 else "")


@dataclass(frozen=True)
class Culprit:
    """An environment object the cables hit at the unreachable points (§3.5.3).

    ``poses``: (configuration, point) pairs of those points with a cable of ``cables`` within
    ``phi_c / 2`` of it; ``only``: those colliding with no other object.
    """

    index: int
    type: str
    name: str | None
    cables: list
    poses: int
    only: int

    @property
    def label(self) -> str:
        return f"{self.name!r} ({self.type} {self.index})" if self.name else \
            f"{self.type} {self.index}"


@dataclass(frozen=True)
class CoverageDiagnosis:
    """Causes of the points Step VII leaves uncovered (inclusive 0-based point ranges).

    ``h1_max`` / ``h2_max`` are ``h1*`` / ``h2*`` of the module text (None without threshold
    points); ``failing`` is ``[(constraint, share of configurations failing it)]`` over the
    unreachable points, most frequent first (empty without ``fmap.failed``); ``culprits`` the
    objects responsible, most poses first, and ``n_poses`` the poses examined for them (filled
    by :meth:`with_culprits`); ``case`` the problem as the user named it (for the commands).
    """

    unreachable: list
    isolated: list
    thresholds: list
    h1: int
    h2: float
    h1_max: int | None
    h2_max: float | None
    failing: list
    culprits: tuple = ()
    n_poses: int = 0
    case: str = ""

    @property
    def suggestion(self) -> tuple[int | None, float | None]:
        """``(h1, h2)`` that keep every threshold point covered (None: no change needed, or
        no threshold point).
        """
        if not self.thresholds:
            return None, None
        h1, h2 = min(self.h1, self.h1_max), _floor(min(self.h2, self.h2_max))
        return (h1 if h1 < self.h1 else None), (h2 if h2 < self.h2 else None)

    @property
    def culprit_cables(self) -> list[int]:
        return sorted({c for k in self.culprits for c in k.cables})

    def headline(self) -> str:
        """The first line: the points and the constraint (or threshold) that leaves them."""
        parts = []
        if self.unreachable:
            why = f" ({self.failing[0][0]})" if self.failing else ""
            parts.append(f"{format_ranges(self.unreachable)}: no feasible configuration{why}")
        if self.isolated:
            parts.append(f"{format_ranges(self.isolated)}: feasible only at isolated points")
        if self.thresholds:
            parts.append(f"{format_ranges(self.thresholds)}: removed by "
                         f"{setting('h1', self.h1)}, {setting('h2', f'{self.h2:g}')}")
        return "no plan: path points (0-based) " + "; ".join(parts)

    def message(self) -> str:
        """The :class:`NoPlanError` text: the headline, then why, what helps, and how to see
        more (one line each).
        """
        lines = [self.headline()]
        if self.unreachable:
            if self.failing:
                lines.append("  failing there: " + ", ".join(
                    f"{name} for {100 * share:.0f} % of the configurations"
                    for name, share in self.failing))
            for k in self.culprits[:_MAX_LISTED]:
                lines.append(f"  responsible: {k.label}, hit by cable(s) "
                             f"{', '.join(map(str, k.cables))} at {k.poses} of the "
                             f"{self.n_poses} poses there ({k.only} by it alone)")
            if len(self.culprits) > _MAX_LISTED:
                lines.append(f"  responsible: {len(self.culprits) - _MAX_LISTED} more objects")
            lines.append("  no Step VII threshold helps there: change the path, the wrench "
                         "bounds, the environment or the layout")
        if self.isolated:
            lines.append("  Step VII(a) removes configurations feasible at single isolated "
                         f"points for any {setting('h1')}")
        if self.thresholds:
            h1, h2 = self.suggestion
            change = ([setting("h1", h1)] if h1 is not None else []) + \
                ([setting("h2", f"{h2:g}")] if h2 is not None else [])
            lines.append(f"  would help: {' and '.join(change)} (keeps a configuration at every "
                         "one of these points; a plan may still need a hand-over)")
        case = self.case or "CASE"
        lines.append(f"  more: rcdpr map {case} --diagnose (colliding poses per object); "
                     f"rcdpr evaluate {case} --queries Q.json --format text (one pose: per "
                     "cable the nearest object and the culprit of each violation)")
        return "\n".join(lines)

    def with_culprits(self, problem, fmap, case: str = "") -> "CoverageDiagnosis":
        """The diagnosis with the objects the cables hit at the unreachable points.

        ``fmap`` must be the map of ``problem``'s own discretized path (its ``failed`` bits);
        without environment collisions there, ``culprits`` stays empty.
        """
        from dataclasses import replace

        from rcdpr.constraints.diagnosis import object_collision_counts

        pts = np.concatenate([np.arange(a, b + 1) for a, b in self.unreachable]) \
            if self.unreachable else np.zeros(0, np.int64)
        failed = getattr(fmap, "failed", None)
        culprits, n = (), 0
        if pts.size and failed is not None and problem.environment.objects:
            path = problem.discretized_path()
            res = object_collision_counts(problem, np.asarray(failed)[:, pts],
                                          path.positions[pts], path.rotations[pts])
            n = int(np.asarray(failed).shape[0] * pts.size)
            culprits = tuple(sorted((Culprit(o["index"], o["type"], o["name"], o["cables"],
                                             o["poses"], o["only"])
                                     for o in res["objects"] if o["poses"]),
                                    key=lambda k: (-k.poses, k.index)))
        return replace(self, culprits=culprits, n_poses=n, case=case or self.case)


class NoPlanError(PlanningError):
    """Step VII leaves path points uncovered: no plan. ``diagnosis`` says why."""

    def __init__(self, diagnosis: CoverageDiagnosis):
        self.diagnosis = diagnosis
        super().__init__(diagnosis.message())

    def explained(self, problem, fmap, case: str = "") -> "NoPlanError":
        """The same error with the objects responsible (:meth:`CoverageDiagnosis.with_culprits`)."""
        return NoPlanError(self.diagnosis.with_culprits(problem, fmap, case))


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
