"""The reconfiguration plan (Step X, paper §3.10) and its steps, shared by both planners."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from rcdpr.errors import ProblemError, setting
from rcdpr.planning import costs as C
from rcdpr.planning.plan_check import PlanCheck
from rcdpr.planning.settings import BUDGET_KINDS, PlanSettings
from rcdpr.planning.steps import ExitPointChange, PlanStep, step_table, steps_of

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
    steps : tuple of PlanStep
        Ordered steps (:class:`rcdpr.planning.steps.PlanStep`): ``first``/``last`` point
        (inclusive, 0-based), ``config`` (global index), ``parameters`` (design parameters),
        ``changes`` (:class:`~rcdpr.planning.steps.ExitPointChange` moves needed to *enter*
        the step; empty for the first step).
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
        Timings and bounds (a plan read back from a message: the message's task, map, robot
        and frame ids and path poses).
    check : PlanCheck or None
        The check of the plan (:class:`rcdpr.planning.plan_check.PlanCheck`: verification
        between the path points, the sequence of every reconfiguration), recorded by
        :meth:`PlanCheck.annotate`; None for a plan not checked.
    settings : PlanSettings or None
        The settings :func:`rcdpr.planning.plan` planned with (None from the planners
        called directly); not part of :meth:`to_dict`.
    """

    planner: str
    objective: str
    assignment: np.ndarray
    steps: tuple
    costs: dict
    objective_value: float
    budget: int | None = None
    budget_kind: str | None = None
    tradeoff: list = field(default_factory=list)
    selection: dict = field(default_factory=dict)
    graph: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    check: Optional[PlanCheck] = None
    settings: PlanSettings | None = None

    @property
    def n_points(self) -> int:
        return len(self.assignment)

    def to_dict(self) -> dict:
        """The plan file's dictionary (``plan.json``; :func:`rcdpr.io.plan_io.plan_dict`).

        Each step is :meth:`PlanStep.to_dict` plus, once checked, ``"sequence"``: the
        :meth:`ReconfigurationSequence.to_dict` of the reconfiguration into it; ``meta`` gets
        ``"verification"`` (:meth:`Verification.to_dict`) and ``"n_supported_reconfigurations"``.
        """
        steps = []
        for k, st in enumerate(self.steps):
            d = st.to_dict()
            seq = None if self.check is None else self.check.sequence_of(k)
            if seq is not None:
                d["sequence"] = seq.to_dict()
            steps.append(d)
        meta = dict(self.meta)
        if self.check is not None and self.check.verification is not None:
            meta["verification"] = self.check.verification.to_dict()
            meta["n_supported_reconfigurations"] = self.check.n_supported
        return {"planner": self.planner, "objective": self.objective,
                "budget": self.budget, "budget_kind": self.budget_kind,
                "objective_value": self.objective_value,
                "costs": C.reported_costs(self.costs),
                "n_points": self.n_points, "steps": steps,
                "assignment": [int(a) for a in self.assignment],
                "tradeoff": [C.reported_costs(t) for t in self.tradeoff],
                "selection": self.selection, "graph": self.graph, "meta": meta}

    @classmethod
    def from_dict(cls, d: dict) -> "Plan":
        """The plan of a plan file's dictionary (:meth:`to_dict`; :func:`rcdpr.io.plan_io.read_plan`).

        Older files load too: costs in the units they were written in (``mu3`` [m] before
        ``mu3_mm``), steps without ``parameters`` or ``changes`` (None), no ``assignment`` (it
        follows from the steps), no check.

        Raises
        ------
        ProblemError
            Naming the field (``plan.steps[k]``, ...) when the dictionary is not a plan.
        """
        from rcdpr.planning.plan_check import ReconfigurationSequence
        from rcdpr.planning.verify import Verification

        if not isinstance(d, dict):
            raise ProblemError("plan", f"must be a mapping, got {type(d).__name__}")
        steps = steps_of(d)
        if d.get("assignment") is not None:
            assignment = np.asarray(d["assignment"], dtype=np.int64).reshape(-1)
        else:
            assignment = step_table(steps, steps[-1].last + 1)[1].astype(np.int64)
        meta = dict(d.get("meta") or {})
        verification = meta.pop("verification", None)
        meta.pop("n_supported_reconfigurations", None)
        raw = [s.get("sequence") for s in d["steps"][1:]]
        check = None
        if verification is not None or any(raw):
            seqs = tuple(None if r is None else ReconfigurationSequence.from_dict(r) for r in raw)
            while seqs and seqs[-1] is None:
                seqs = seqs[:-1]
            check = PlanCheck(None if verification is None else Verification.from_dict(verification),
                              seqs, tuple(st.first for st in steps[1:1 + len(seqs)]))
        value = d.get("objective_value")
        return cls(planner=d.get("planner"), objective=d.get("objective"), assignment=assignment,
                   steps=steps, costs=C.costs_from_reported(d.get("costs") or {}),
                   objective_value=float("nan") if value is None else float(value),
                   budget=d.get("budget"), budget_kind=d.get("budget_kind"),
                   tradeoff=[C.costs_from_reported(t) for t in d.get("tradeoff") or []],
                   selection=dict(d.get("selection") or {}), graph=dict(d.get("graph") or {}),
                   meta=meta, check=check)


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


def make_steps(assignment, configurations=None, atol: float = 1e-9) -> tuple:
    """Ordered plan steps (:class:`PlanStep`) from a per-point assignment (see :class:`Plan`).

    Without ``configurations`` the steps have no ``parameters`` and no ``changes`` (None); a
    cable's exit point counts as changed as in ``mu1`` (:func:`rcdpr.planning.costs.moved_cables`
    at ``atol`` [m]).
    """
    segs = C.segments(assignment)
    if configurations is None:
        return tuple(PlanStep(int(s), int(e), int(c)) for c, s, e in segs)
    ep = np.asarray(configurations.exit_points(np.array([s[0] for s in segs])), float)
    steps = []
    for n, (c, s, e) in enumerate(segs):
        ch = ()
        if n:
            moved = np.flatnonzero(C.moved_cables(ep[n - 1], ep[n], atol))
            ch = tuple(ExitPointChange(int(i), tuple(ep[n - 1, i].tolist()),
                                       tuple(ep[n, i].tolist())) for i in moved)
        steps.append(PlanStep(int(s), int(e), int(c),
                              {k: float(v) for k, v in configurations.parameters(c).items()}, ch))
    return tuple(steps)


def _finish(planner, objective, assignment, value, fmap, groups, configurations, **kw) -> Plan:
    costs = C.plan_costs(fmap, assignment, groups)
    costs["mu5_paper"] = C.mu5_paper(fmap, assignment)
    return Plan(planner=planner, objective=objective.text, assignment=np.asarray(assignment),
                steps=make_steps(assignment, configurations), costs=costs,
                objective_value=float(value), **kw)


def _require_groups(groups, objective, budget) -> None:
    """``mu1`` and budgets count exit-point changes: without the configurations' exit points
    (``groups`` None) a :class:`ProblemError` naming ``configurations``.
    """
    if groups is None and ("mu1" in objective.terms or budget is not None):
        raise ProblemError("configurations", "mu1 and budgets need the exit points of the "
                           "configurations (give the case or a map with exit_points)")
