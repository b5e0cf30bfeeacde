"""Everything a plan is checked for before execution, in one call.

:func:`check_plan` runs the verification between the path points
(:func:`rcdpr.planning.verify.verify_between_points`, 10x by default) and the statically safe
order of every reconfiguration (:func:`rcdpr.execution.sequencing.sequence_plan`); ``rcdpr
plan`` and the planner node call it in one line and report :meth:`PlanCheck.format` /
:meth:`PlanCheck.to_dict`. It lives in the execution layer because it needs both (the planning
service gets it injected; ``tests/test_architecture.py``). See ``docs/plan-checks.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from rcdpr.deadline import poll
from rcdpr.constraints.evaluate import ConstraintSettings
from rcdpr.execution.sequencing import handovers, sequence_plan
from rcdpr.mapping.key import resolve_path
from rcdpr.planning.steps import steps_of
from rcdpr.planning.verify import DEFAULT_REFINE, Verification, verify_between_points

__all__ = ["PlanCheck", "check_plan"]


@dataclass(frozen=True)
class PlanCheck:
    """:func:`check_plan`: verification between the points plus the reconfiguration sequences.

    Attributes
    ----------
    verification : Verification
    sequences : tuple of rcdpr.execution.sequencing.ReconfigurationSequence
        One per reconfiguration, in step order (entry ``k - 1`` enters step ``k``).
    handover_points : tuple of int
        Path point of each reconfiguration (first point of the step it enters).
    """

    verification: Verification
    sequences: tuple = ()
    handover_points: tuple = ()

    @property
    def ok(self) -> bool:
        """No violation between the points.

        Supported reconfigurations are not errors: they are instructions to the cell.
        """
        return self.verification.ok

    @property
    def n_supported(self) -> int:
        return sum(bool(s.supported) for s in self.sequences)

    def to_dict(self) -> dict:
        seq = []
        for k, (s, q) in enumerate(zip(self.sequences, self.handover_points)):
            seq.append({"step": k + 1, "point": int(q), **s.to_dict()})
        return {"verification": self.verification.to_dict(), "reconfigurations": seq,
                "n_supported": self.n_supported}

    def annotate(self, plan) -> None:
        """Write the check into a plan (object or dict) in place.

        The plan file and message then carry it (:func:`rcdpr.io.plan_io.write_plan` writes
        ``steps`` and ``meta`` as they are):

        * ``steps[k]["sequence"]``: :meth:`ReconfigurationSequence.to_dict` of the
          reconfiguration into step ``k``, and ``steps[k]["changes"]`` reordered into that
          order (the order in which an executor publishes them, one at a time);
        * ``meta["verification"]`` (:meth:`Verification.to_dict`) and
          ``meta["n_supported_reconfigurations"]``.
        """
        steps = steps_of(plan)
        for k, s in enumerate(self.sequences):
            steps[k + 1]["sequence"] = s.to_dict()
            rank = {c: i for i, c in enumerate(s.order)}
            if steps[k + 1].get("changes"):
                steps[k + 1]["changes"] = sorted(
                    steps[k + 1]["changes"], key=lambda ch: rank.get(int(ch["cable"]), len(rank)))
        meta = plan.setdefault("meta", {}) if isinstance(plan, dict) else plan.meta
        meta["verification"] = self.verification.to_dict()
        meta["n_supported_reconfigurations"] = self.n_supported

    def format(self) -> str:
        """Human-readable summary (``rcdpr plan``)."""
        v = self.verification
        lines = [f"verification between the points ({v.refine}x, {v.n_samples} samples): worst "
                 f"capacity margin {v.worst_margin:.4g} N at {v.worst_margin_at}; "
                 + ("no violation" if v.ok else f"{len(v.violations)} violation(s)")]
        lines += [f"  VIOLATION {x}" for x in v.violations]
        if self.sequences:
            lines.append(f"reconfigurations: {len(self.sequences)}, platform must be supported "
                         f"in {self.n_supported}")
            lines.append(f"{'step':>4} {'point':>6}  {'order (cables, 0-based)':<26} {'holds':<7}"
                         f"{'min margin [N]':>15}")
            for k, (s, q) in enumerate(zip(self.sequences, self.handover_points)):
                holds = "SUPPORT" if s.supported else s.wrench
                lines.append(f"{k + 1:>4} {q:>6}  {' '.join(map(str, s.order)):<26} {holds:<7}"
                             f"{s.min_margin:>15.4g}")
        return "\n".join(lines)

    def raise_for_violations(self) -> None:
        """Raise :class:`rcdpr.planning.verify.PlanViolationError` listing the violations."""
        self.verification.raise_for_violations()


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
