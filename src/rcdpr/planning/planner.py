"""``plan``: one entry point over the paper and the exact planner."""

from __future__ import annotations

from rcdpr.errors import ProblemError
from rcdpr.planning.exact import plan_exact
from rcdpr.planning.paper import plan_paper
from rcdpr.planning.result import Plan


def plan(problem_or_none, fmap, objective="mu1", planner="paper", budget=None, h1=20, h2=0.25,
         *, configurations=None, budget_kind="changes", selection=None, **kw) -> Plan:
    """Plan the reconfigurations of a feasibility map (contract of ``docs/contracts.md``).

    Parameters
    ----------
    problem_or_none : rcdpr.model.Problem or None
        Source of the configuration set (``problem.configurations()``) when
        ``configurations`` is not given.
    fmap : FeasibilityMap
    objective : str
        ``mu1`` .. ``mu5``, ``lex:mu1,muX`` or ``weighted:mu1=1,mu4=0.01``.
    planner : {"paper", "exact"}
    budget : int, optional
    h1, h2 : Step VII thresholds (defaults of §4.2.1).

    Returns
    -------
    Plan
    """
    if planner not in ("paper", "exact"):
        raise ProblemError("planner", f"must be 'paper' or 'exact', got {planner!r}")
    if configurations is None and problem_or_none is not None:
        configurations = problem_or_none.configurations()
    fn = plan_paper if planner == "paper" else plan_exact
    return fn(fmap, objective, configurations=configurations, selection=selection, h1=h1, h2=h2,
              budget=budget, budget_kind=budget_kind, **kw)
