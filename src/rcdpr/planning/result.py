"""The reconfiguration plan (Step X, paper §3.10) and its steps, shared by both planners."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rcdpr.errors import ProblemError, setting
from rcdpr.planning import costs as C
from rcdpr.planning.settings import BUDGET_KINDS, PlanSettings

_NO_HANDOVER = ("no admissible plan: somewhere along the path no two usable configurations are "
                "feasible at a common point where one could hand over to the next (Corollary 2); "
                f"lower the Step VII thresholds {setting('h1')} / {setting('h2')} (more "
                "configurations, longer overlaps)")


@dataclass
class Plan:
    """A reconfiguration plan.

    Attributes
    ----------
    planner : {"paper", "exact"}
    objective : str
        The objective as given (``mu1``, ``lex:mu1,mu2``, ...).
    assignment : ndarray of int, shape (n_points,)
        Global configuration index used at every path point.
    steps : list of dict
        Ordered steps: ``first``/``last`` point (inclusive, 0-based), ``config`` (global index),
        ``parameters`` (design parameters), ``changes`` (list of ``{cable, from, to}`` exit-point
        moves needed to *enter* the step; empty for the first step).
    costs : dict
        ``mu1`` .. ``mu5`` of the plan (Table 2; see :func:`rcdpr.planning.costs.plan_costs`),
        ``mu5_paper``, ``n_reconfigurations``, ``n_switches``.
    objective_value : float
        Value of the scalarized objective the planner minimized.
    budget, budget_kind : the budget constraint, if any.
    tradeoff : list of dict
        Best objective and costs for each budget from the minimum feasible one (exact planner).
    selection, graph : dict
        Summaries of Step VII and of the graph (paper planner).
    meta : dict
        Timings and bounds.
    settings : PlanSettings or None
        The settings :func:`rcdpr.planning.plan` planned with (None from the planners
        called directly); not part of :meth:`to_dict`.
    """

    planner: str
    objective: str
    assignment: np.ndarray
    steps: list
    costs: dict
    objective_value: float
    budget: int | None = None
    budget_kind: str | None = None
    tradeoff: list = field(default_factory=list)
    selection: dict = field(default_factory=dict)
    graph: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    settings: PlanSettings | None = None

    @property
    def n_points(self) -> int:
        return len(self.assignment)

    def to_dict(self) -> dict:
        return {"planner": self.planner, "objective": self.objective,
                "budget": self.budget, "budget_kind": self.budget_kind,
                "objective_value": self.objective_value,
                "costs": C.reported_costs(self.costs),
                "n_points": self.n_points, "steps": self.steps,
                "assignment": [int(a) for a in self.assignment],
                "tradeoff": [C.reported_costs(t) for t in self.tradeoff],
                "selection": self.selection, "graph": self.graph, "meta": self.meta}


def _check_budget(budget, kind):
    if budget is not None:
        if isinstance(budget, bool) or not isinstance(budget, (int, np.integer)) or budget < 0:
            raise ProblemError("budget", f"must be an integer >= 0, got {budget!r}")
        budget = int(budget)
    if kind not in BUDGET_KINDS:
        raise ProblemError("budget_kind", f"must be one of {BUDGET_KINDS}, got {kind!r}")
    return budget, kind


def _groups_of(configurations, n_configs):
    if configurations is None:
        return None
    ep = np.asarray(configurations.exit_points(np.arange(n_configs)), dtype=float)
    if ep.shape[0] != n_configs:
        raise ProblemError("configurations", f"has {ep.shape[0]} configurations, the map "
                           f"{n_configs}")
    return C.exit_point_groups(ep)


def make_steps(assignment, configurations=None, atol: float = 1e-9) -> list:
    """Ordered plan steps from a per-point assignment (see :class:`Plan`)."""
    segs = C.segments(assignment)
    steps = []
    ep = None
    if configurations is not None:
        ep = np.asarray(configurations.exit_points(np.array([s[0] for s in segs])), float)
    for n, (c, s, e) in enumerate(segs):
        step = {"first": s, "last": e, "config": c, "parameters": None, "changes": None}
        if configurations is not None:
            step["parameters"] = {k: float(v) for k, v in configurations.parameters(c).items()}
            ch = []
            if n:
                moved = np.flatnonzero(C.moved_cables(ep[n - 1], ep[n], atol))
                ch = [{"cable": int(l), "from": ep[n - 1, l].tolist(), "to": ep[n, l].tolist()}
                      for l in moved]
            step["changes"] = ch
        steps.append(step)
    return steps


def _finish(planner, objective, assignment, value, fmap, groups, configurations, **kw) -> Plan:
    costs = C.plan_costs(fmap, assignment, groups)
    costs["mu5_paper"] = C.mu5_paper(fmap, assignment)
    return Plan(planner=planner, objective=objective.text, assignment=np.asarray(assignment),
                steps=make_steps(assignment, configurations), costs=costs,
                objective_value=float(value), **kw)


def _needs_mu1(objective, budget):
    return "mu1" in objective.terms or budget is not None
