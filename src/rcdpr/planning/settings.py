"""The settings of one planning request: objective, planner, Step VII thresholds, budget.

:class:`PlanSettings` is the one place where the planning defaults are defined. The ``rcdpr
plan`` flags, the planner node's request defaults, the cell controller, :func:`rcdpr.planning.plan`
and the documentation comments of ``rcdpr_msgs/srv/PlanReconfiguration.srv`` take them from
here (``tests/test_planning_settings.py`` checks that the ``.srv`` states the same defaults).

Defaults, and where they come from:

* ``objective = "mu1"``: the number of exit-point changes (eq. 17), the paper's main criterion;
* ``planner = "paper"``: Steps VII-X as published (:mod:`rcdpr.planning`);
* ``h1 = 20``, ``h2 = 0.25``: the Step VII thresholds of the case study (§4.2.1);
* ``budget = None`` (no budget), ``budget_kind = "changes"`` (exit-point changes, eq. 17).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from rcdpr.errors import ProblemError

#: the planners of :func:`rcdpr.planning.plan`
PLANNERS = ("paper", "exact")
#: what a budget counts: exit-point changes (eq. 17) or reconfigurations
BUDGET_KINDS = ("changes", "reconfigurations")


def _is_int(v) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, np.integer))


class SettingsError(ProblemError):
    """A planning setting that cannot be used (a :class:`PlanSettings` field, or a setting the
    planner rejects for this map, e.g. ``mu5`` in a combination with the exact planner).

    ``field`` names the setting (``objective``, ``planner``, ``h1``, ``h2``, ``budget``,
    ``budget_kind``) or what the planner found wrong.
    """


@dataclass(frozen=True)
class PlanSettings:
    """Validated settings of one plan (hashable: a memo key of the planning service).

    Attributes
    ----------
    objective : str
        ``mu1`` .. ``mu5``, ``lex:mu1,muX`` or ``weighted:mu1=1,mu4=0.01``
        (:func:`rcdpr.costs.parse_objective`).
    planner : {"paper", "exact"}
    h1 : int
        Minimum run length of Step VII(a) [points], ``>= 1``.
    h2 : float
        Minimum feasible fraction of eq. 13 [-], in ``[0, 1]``.
    budget : int or None
        At most this many ``budget_kind`` units (``>= 0``); ``None``: no budget.
    budget_kind : {"changes", "reconfigurations"}

    Raises
    ------
    SettingsError
        On construction, naming the field (``h2: must be in [0, 1] ..., got 1.5``).
    """

    objective: str = "mu1"
    planner: str = "paper"
    h1: int = 20
    h2: float = 0.25
    budget: int | None = None
    budget_kind: str = "changes"

    def __post_init__(self):
        from rcdpr.planning import costs

        try:
            costs.parse_objective(self.objective)
        except ProblemError as exc:
            raise SettingsError("objective", exc.problem) from None
        if self.planner not in PLANNERS:
            raise SettingsError("planner", f"must be 'paper' or 'exact', got {self.planner!r}")
        if not _is_int(self.h1) or self.h1 < 1:
            raise SettingsError("h1", f"must be an integer >= 1 (minimum run length [points]), "
                                      f"got {self.h1!r}")
        h2 = self.h2
        if isinstance(h2, bool) or not isinstance(h2, (int, float)) or not math.isfinite(h2) \
                or not 0.0 <= h2 <= 1.0:
            raise SettingsError("h2", f"must be in [0, 1] (fraction of feasible points), "
                                      f"got {h2!r}")
        if self.budget is not None and (not _is_int(self.budget) or self.budget < 0):
            raise SettingsError("budget", f"must be an integer >= 0, or none, got {self.budget!r}")
        if self.budget_kind not in BUDGET_KINDS:
            raise SettingsError("budget_kind", f"must be one of {BUDGET_KINDS}, got "
                                               f"{self.budget_kind!r}")
        object.__setattr__(self, "h1", int(self.h1))
        object.__setattr__(self, "h2", float(h2))
        if self.budget is not None:
            object.__setattr__(self, "budget", int(self.budget))

    def replace(self, **changes) -> PlanSettings:
        """A copy with ``changes`` (validated again)."""
        return PlanSettings(**{**self.as_dict(), **changes})

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


#: the defaults, for flags and parameters that show them
DEFAULTS = PlanSettings()
