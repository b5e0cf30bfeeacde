"""Everything a plan is checked for before execution, in one call.

:func:`check_plan` runs the verification between the path points
(:func:`rcdpr.planning.verify.verify_between_points`, 10x by default) and the statically safe
order of every reconfiguration (:func:`rcdpr.execution.sequencing.sequence_plan`); ``rcdpr
plan`` and the planning service call it in one line and report :meth:`PlanCheck.format` /
:meth:`PlanCheck.to_dict`. It lives in the execution layer because it needs both
(``tests/test_architecture.py``); the records it returns (:class:`PlanCheck`, defined in
:mod:`rcdpr.planning.plan_check` so that a plan read back from a file is typed too) are
recorded in the plan by :meth:`PlanCheck.annotate`. See ``docs/plan-checks.md``.
"""

from __future__ import annotations

from typing import Optional

from rcdpr.deadline import poll
from rcdpr.constraints.evaluate import ConstraintSettings
from rcdpr.execution.sequencing import handovers, sequence_plan
from rcdpr.mapping.key import resolve_path
from rcdpr.planning.plan_check import PlanCheck
from rcdpr.planning.verify import DEFAULT_REFINE, verify_between_points

__all__ = ["PlanCheck", "check_plan"]


def check_plan(problem, plan, path=None, refine: int = DEFAULT_REFINE, *,
               settings: Optional[ConstraintSettings] = None, sequences: bool = True,
               should_cancel=None, progress=None) -> PlanCheck:
    """Everything a plan is checked for before execution, in one call.

    1. :func:`rcdpr.planning.verify.verify_between_points` at ``refine``x;
    2. the statically safe order of every reconfiguration
       (:func:`rcdpr.execution.sequencing.sequence_plan`) unless ``sequences=False``.

    Parameters
    ----------
    problem, plan, path, refine, settings, should_cancel, progress
        As :func:`rcdpr.planning.verify.verify_between_points` (``should_cancel`` is also
        polled before the sequencing, ``progress`` also reports it).

    Returns
    -------
    PlanCheck
        ``.ok`` (no violation), ``.raise_for_violations()``, ``.annotate(plan)``,
        ``.format()``, ``.to_dict()``.
    """
    path = resolve_path(problem, path)                   # discretized once for all three
    ver = verify_between_points(problem, plan, path, refine, settings, should_cancel, progress)
    if not sequences:
        return PlanCheck(ver)
    poll(should_cancel, "verification between path points")
    hand, _ = handovers(problem, plan, path)
    seqs = sequence_plan(problem, plan, path, progress=progress)
    return PlanCheck(ver, tuple(seqs), tuple(q for _, q, _, _ in hand))
