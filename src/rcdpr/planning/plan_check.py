"""The records of a plan's check: what :func:`rcdpr.execution.check.check_plan` finds.

:class:`ReconfigurationSequence` is the statically safe order of one reconfiguration
(computed by :mod:`rcdpr.execution.sequencing`), :class:`PlanCheck` the verification between the
path points (:class:`rcdpr.planning.verify.Verification`) plus the sequence of every
reconfiguration. A checked :class:`rcdpr.planning.Plan` holds its ``check``; the records live
here, in the planning layer, so that a plan read from a file or a message is typed too; the
computations are in the execution layer.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

from rcdpr.planning.verify import Verification, _num

__all__ = ["ReconfigurationSequence", "PlanCheck"]


def _float(x, none: float) -> float:
    """The inverse of :func:`rcdpr.planning.verify._num` (non-finite as None): None is ``none``."""
    return none if x is None else float(x)


@dataclass(frozen=True, eq=False)
class ReconfigurationSequence:
    """The order in which the exit points of one reconfiguration are moved.

    Attributes
    ----------
    order : tuple of int
        0-based cable indices, moved one at a time; only cables whose exit point changes.
    margins : tuple of float
        Capacity margin [N] (eq. 19, normalized units of eq. 21) of each move, for the wrench
        set of ``wrench``: ``margins[i]`` is the smaller of the slack state (cable
        ``order[i]`` detached) and the re-tensioned state after it (:mod:`rcdpr.execution.sequencing`).
    min_margin : float
        ``min(margins)`` [N]; ``+inf`` if nothing moves.
    wrench : {"task", "weight", "none"}
        The largest wrench set held in every intermediate state (``"none"``: not even the
        weight; then ``margins`` are those for the weight).
    supported : bool
        True if no order keeps the platform up: "platform must be supported".
    lengths_old, lengths_new : ndarray, shape (m,), or None
        Cable lengths ``|A - B|`` [m] before and after at the hand-over pose; the winch of
        cable ``order[i]`` pays out / reels in to ``lengths_new[order[i]]`` during move ``i``.
    task_min_margin : float or None
        Best smallest margin for the task's wrench set [N] (``> 0`` iff ``wrench == "task"``);
        ``+inf`` if nothing moves.
    search : str or None
        ``"exact"`` (the DP over all subsets) or ``"beam:<width>"``
        (:func:`rcdpr.execution.sequencing.beam_order`).

    A sequence read back from a ``ReconfigurationPlan`` message has only ``order``,
    ``margins``, ``min_margin``, ``wrench`` and ``supported`` (the message's fields); the
    others are None there and left out of :meth:`to_dict`.
    """

    order: tuple
    margins: tuple
    min_margin: float
    wrench: str
    supported: bool
    lengths_old: Optional[np.ndarray] = None
    lengths_new: Optional[np.ndarray] = None
    task_min_margin: Optional[float] = float("inf")
    search: Optional[str] = "exact"

    def to_dict(self) -> dict:
        """JSON-able dictionary (non-finite margins as ``None``; fields that are None left out)."""
        d = {"order": [int(k) for k in self.order], "margins": [_num(x) for x in self.margins],
             "min_margin": _num(self.min_margin), "wrench": self.wrench,
             "supported": bool(self.supported)}
        if self.task_min_margin is not None:
            d["task_min_margin"] = _num(self.task_min_margin)
        if self.search is not None:
            d["search"] = self.search
        for name in ("lengths_old", "lengths_new"):
            if getattr(self, name) is not None:
                d[name] = [float(x) for x in getattr(self, name)]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "ReconfigurationSequence":
        """The inverse of :meth:`to_dict`: ``None`` margins are NaN, a ``None`` ``min_margin``
        or ``task_min_margin`` is ``+inf`` (nothing moves); missing fields are None.
        """
        def opt(name, convert):
            return None if name not in d else convert(d[name])

        return cls(order=tuple(int(c) for c in d["order"]),
                   margins=tuple(_float(x, float("nan")) for x in d["margins"]),
                   min_margin=_float(d["min_margin"], float("inf")), wrench=str(d["wrench"]),
                   supported=bool(d["supported"]),
                   lengths_old=opt("lengths_old", lambda v: np.asarray(v, dtype=float)),
                   lengths_new=opt("lengths_new", lambda v: np.asarray(v, dtype=float)),
                   task_min_margin=opt("task_min_margin", lambda v: _float(v, float("inf"))),
                   search=opt("search", str))



@dataclass(frozen=True)
class PlanCheck:
    """:func:`check_plan`: verification between the points plus the reconfiguration sequences.

    Attributes
    ----------
    verification : rcdpr.planning.verify.Verification or None
        None only in a check read back from a ``ReconfigurationPlan`` message (or a plan file
        written from one), which carries the sequences but not the verification's details.
    sequences : tuple of ReconfigurationSequence
        One per reconfiguration, in step order (entry ``k - 1`` enters step ``k``); None for a
        step a message or file gave no sequence.
    handover_points : tuple of int
        Path point of each reconfiguration (first point of the step it enters).
    """

    verification: Optional[Verification]
    sequences: tuple = ()
    handover_points: tuple = ()

    @property
    def ok(self) -> bool:
        """No violation between the points (False when the check has no verification).

        Supported reconfigurations are not errors: they are instructions to the cell.
        """
        return self.verification is not None and self.verification.ok

    @property
    def n_supported(self) -> int:
        """Reconfigurations during which the platform must be supported."""
        return sum(bool(s.supported) for s in self.sequences if s is not None)

    def to_dict(self) -> dict:
        """``{"verification", "reconfigurations": [{"step", "point", **sequence}], "n_supported"}``."""
        seq = []
        for k, (s, q) in enumerate(zip(self.sequences, self.handover_points)):
            if s is not None:
                seq.append({"step": k + 1, "point": int(q), **s.to_dict()})
        return {"verification": None if self.verification is None else
                self.verification.to_dict(), "reconfigurations": seq,
                "n_supported": self.n_supported}

    def annotate(self, plan) -> None:
        """Record the check in a :class:`rcdpr.planning.Plan`: ``plan.check`` is this check,
        and each step's ``changes`` are put in the order of its reconfiguration's sequence
        (the order in which an executor publishes them, one at a time).

        The plan file and message then carry it (:meth:`rcdpr.planning.Plan.to_dict`).
        """
        plan.steps = tuple(self.ordered_steps(plan.steps))
        plan.check = self

    def ordered_steps(self, steps):
        """``steps`` (:class:`PlanStep`) with the changes of step ``k`` in ``sequences[k - 1]``'s
        order (cables the sequence does not move last, as they were).
        """
        out = list(steps)
        for k, s in enumerate(self.sequences):
            st = out[k + 1]
            if s is None or not st.changes:
                continue
            rank = {c: i for i, c in enumerate(s.order)}
            out[k + 1] = replace(st, changes=tuple(sorted(
                st.changes, key=lambda ch: rank.get(ch.cable, len(rank)))))
        return out

    def sequence_of(self, k: int):
        """The :class:`ReconfigurationSequence` entering step ``k`` (None for step 0 or none)."""
        return self.sequences[k - 1] if 1 <= k <= len(self.sequences) else None

    def format(self) -> str:
        """Human-readable summary (``rcdpr plan``)."""
        v = self.verification
        if v is None:
            lines = ["verification between the points: not recorded"]
        else:
            lines = [f"verification between the points ({v.refine}x, {v.n_samples} samples): "
                     f"worst capacity margin {v.worst_margin:.4g} N at {v.worst_margin_at}; "
                     + ("no violation" if v.ok else f"{len(v.violations)} violation(s)")]
            lines += [f"  VIOLATION {x}" for x in v.violations]
        if self.sequences:
            lines.append(f"reconfigurations: {len(self.sequences)}, platform must be supported "
                         f"in {self.n_supported}")
            lines.append(f"{'step':>4} {'point':>6}  {'order (cables, 0-based)':<26} {'holds':<7}"
                         f"{'min margin [N]':>15}")
            for k, (s, q) in enumerate(zip(self.sequences, self.handover_points)):
                if s is None:
                    continue
                holds = "SUPPORT" if s.supported else s.wrench
                lines.append(f"{k + 1:>4} {q:>6}  {' '.join(map(str, s.order)):<26} {holds:<7}"
                             f"{s.min_margin:>15.4g}")
        return "\n".join(lines)

    def raise_for_violations(self) -> None:
        """Raise :class:`rcdpr.planning.verify.PlanViolationError` listing the violations."""
        if self.verification is not None:
            self.verification.raise_for_violations()
