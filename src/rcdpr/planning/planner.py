"""``plan``: one entry point over the paper and the exact planner, driven by PlanSettings."""

from __future__ import annotations

import numpy as np

from rcdpr.errors import ProblemError
from rcdpr.planning.exact import plan_exact
from rcdpr.planning.paper import plan_paper
from rcdpr.planning.result import Plan
from rcdpr.planning.settings import DEFAULTS, PlanSettings


class ExitPoints:
    """A configuration set given by its exit points only (no design parameters).

    Parameters
    ----------
    exit_points : array_like, shape (n_configs, m, 3)
        Exit points A_i of every configuration [m], base frame.
    """

    def __init__(self, exit_points):
        ep = np.asarray(exit_points, dtype=float)
        if ep.ndim != 3 or ep.shape[2] != 3:
            raise ProblemError("configurations", f"expected exit points of shape "
                                                 f"(n_configs, m, 3), got {ep.shape}")
        self._ep = ep
        self.n_configs, self.n_cables = ep.shape[:2]

    def exit_points(self, indices=None) -> np.ndarray:
        """Exit points (n, m, 3) [m] of the configurations ``indices`` (all when None)."""
        return self._ep if indices is None else self._ep[np.asarray(indices, dtype=np.intp)]

    def parameters(self, index: int) -> dict:
        """No design parameters are known: ``{}``."""
        return {}


def plan(fmap, configurations=None, settings: PlanSettings = DEFAULTS, *, selection=None,
         should_cancel=None, progress=None, **kw) -> Plan:
    """Plan the reconfigurations of a feasibility map (contract of ``docs/contracts.md``).

    Parameters
    ----------
    fmap : FeasibilityMap
        The map ``F[n_C, n_P]`` and its metrics (§3.6).
    configurations : ConfigurationSet-like, array_like of shape (n_C, m, 3), or None
        The configurations of the map's rows: anything with ``exit_points(indices) -> (n, m,
        3)`` and ``parameters(index) -> dict`` (``Problem.configurations()``), or their exit
        points [m] alone. Needed for ``mu1``, budgets and the exit-point changes of the steps.
    settings : PlanSettings
        Objective, planner, Step VII thresholds ``h1``/``h2`` (§4.2.1), budget and its kind.
    selection : rcdpr.planning.selection.Selection, optional
        Step VII already computed with ``settings.h1``/``settings.h2`` (the CLI plots it);
        computed here when omitted.
    should_cancel : callable () -> bool, optional
        Polled by the planner (:mod:`rcdpr.deadline`; a :class:`rcdpr.deadline.Deadline`
        stops it with :class:`rcdpr.errors.DeadlineExceeded` naming the planner).
    progress : rcdpr.progress.ProgressCallback, optional
        Progress of the planner's stages (and of Step VII when it is computed here).
    **kw
        Planner-specific options (:func:`plan_exact`: ``tradeoff_extra``, ``mu5_grid``).

    Returns
    -------
    Plan
        With ``plan.settings = settings``.

    Raises
    ------
    ProblemError
        ``settings`` is not a PlanSettings, or the planner cannot use it on this map.
    PlanningError
        No admissible plan (uncovered points, no hand-over, budget too small).
    """
    if not isinstance(settings, PlanSettings):
        raise ProblemError("settings", f"must be a PlanSettings, got {type(settings).__name__}")
    if configurations is not None and not hasattr(configurations, "exit_points"):
        configurations = ExitPoints(configurations)
    fn = plan_paper if settings.planner == "paper" else plan_exact
    result = fn(fmap, settings.objective, configurations=configurations, selection=selection,
                h1=settings.h1, h2=settings.h2, budget=settings.budget,
                budget_kind=settings.budget_kind, should_cancel=should_cancel, progress=progress,
                **kw)
    result.settings = settings
    return result
