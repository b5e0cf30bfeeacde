"""Verification of a plan between its path points (its records and the batched check).

The feasibility map (Step VI) is evaluated at the ``n_P`` path points only (outer case: 450
points about 11 cm apart); the platform moves on the straight segments between them. This
module re-checks every segment ``P_i -> P_{i+1}`` at ``refine + 1`` samples ``f = j / refine``,
``j = 0..refine`` (both ends included, default 10 per interval), with the kernels of the map,
:func:`rcdpr.constraints.evaluate.evaluate_poses` (capacity margin of eq. 19, cable-cable interference of
eq. 7, cable-environment collision of §3.5.3, pose error of eqs. 8-9, Definition 1): one
batched call over all samples (in blocks of :data:`BLOCK` samples to bound the memory), no
Python loop per sample.

Which configuration a sample uses (the convention of ``docs/planning.md``, Step IX, and of the
motion of :mod:`rcdpr.execution.motion`): interval ``i`` is travelled with the configuration
assigned to ``P_i``. At a hand-over point ``q`` (first point of a new step) the platform
arrives with the old configuration (the last sample of interval ``q - 1``) and leaves with the
new one (the first sample of interval ``q``), so both sides are checked there.

Orientation between the points: geodesic interpolation ``R(f) = R_i exp(f log(R_i^T R_{i+1}))``
(scipy ``Rotation``); constant along the bundled paths.

:func:`rcdpr.execution.check.check_plan` adds the statically safe reconfiguration sequences
of :mod:`rcdpr.execution.sequencing` and is what ``rcdpr plan`` and the planner node call.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from rcdpr.deadline import poll
from rcdpr.errors import PlanningError, ProblemError, setting
from rcdpr.constraints.evaluate import ConstraintSettings, _constraint_inputs, evaluate_poses
from rcdpr.mapping.fmap import CONSTRAINT_BITS
from rcdpr.progress import Tracker

__all__ = ["Location", "Violation", "Verification", "PlanViolationError", "sample_plan",
           "verify_between_points", "DEFAULT_REFINE"]

#: Samples per interval of the verification ("10x by default").
DEFAULT_REFINE = 10
#: Samples evaluated per batched call (~6 kB of temporaries each with m = 8); at least
#: MIN_BLOCK, and fewer than BLOCK when that gives about 20 blocks (progress, cancellation).
BLOCK = 20000
MIN_BLOCK = 512
#: Stage name in progress reports and cancellation messages.
STAGE = "verification between path points"


class PlanViolationError(PlanningError):
    """A plan violates a constraint between its path points.

    Raised by ``rcdpr plan`` without ``--allow-violations`` and by the planner unless the
    request allows violations.
    """


@dataclass(frozen=True)
class Location:
    """A place on the path: ``fraction`` of the way along interval ``interval`` (``P_i -> P_{i+1}``).

    Attributes
    ----------
    interval : int
        0-based index ``i`` of the interval (``0 .. n_P - 2``).
    fraction : float
        ``f`` in ``[0, 1]``; ``f = 0`` is ``P_i``, ``f = 1`` is ``P_{i+1}``.
    config : int
        Configuration used there.
    position : tuple of float
        Platform position [m].
    """

    interval: int
    fraction: float
    config: int
    position: tuple

    def to_dict(self) -> dict:
        return {"interval": self.interval, "fraction": self.fraction, "config": self.config,
                "position": list(self.position)}

    @classmethod
    def from_dict(cls, d: dict) -> "Location":
        """The inverse of :meth:`to_dict`."""
        return cls(int(d["interval"]), float(d["fraction"]), int(d["config"]),
                   tuple(float(x) for x in d["position"]))

    def __str__(self) -> str:
        return (f"interval {self.interval} (P{self.interval}->P{self.interval + 1}) at "
                f"{self.fraction:.2f}, C{self.config}")


@dataclass(frozen=True)
class Violation:
    """A run of consecutive samples violating one constraint.

    Attributes
    ----------
    constraint : str
        A name of :data:`rcdpr.mapping.fmap.CONSTRAINT_BITS`.
    worst : Location
        The sample of the run where the constraint is violated most (the middle one of equally
        bad samples: a cable crossing an obstacle has distance 0 on a whole stretch).
    value : float
        The constraint's quantity at ``worst``: capacity margin [N] (``wrench_feasibility``,
        violated when ``<= 0``), smallest cable-cable distance [m] (``cable_interference``,
        ``< phi_c``), smallest cable-environment distance [m] (``environment_collision``,
        ``< phi_c / 2``), or the largest per-axis pose error relative to its threshold [-]
        (``pose_error``, ``> 1``; ``inf`` where no tension distribution exists).
    first, last : Location
        First and last sample of the run.
    n_samples : int
        Samples in the run.
    """

    constraint: str
    worst: Location
    value: float
    first: Location
    last: Location
    n_samples: int

    def to_dict(self) -> dict:
        return {"constraint": self.constraint, "value": _num(self.value),
                "worst": self.worst.to_dict(), "first": self.first.to_dict(),
                "last": self.last.to_dict(), "n_samples": self.n_samples}

    @classmethod
    def from_dict(cls, d: dict) -> "Violation":
        """The inverse of :meth:`to_dict`; a ``None`` value (not finite when written) is read
        as ``inf`` (``pose_error`` where no tension distribution exists).
        """
        return cls(str(d["constraint"]), Location.from_dict(d["worst"]),
                   float("inf") if d["value"] is None else float(d["value"]),
                   Location.from_dict(d["first"]), Location.from_dict(d["last"]),
                   int(d["n_samples"]))

    def __str__(self) -> str:
        return (f"{self.constraint} violated on {self.n_samples} samples from {self.first} to "
                f"{self.last}; worst {self.value:.4g} at {self.worst}")


@dataclass(frozen=True)
class Verification:
    """Result of :func:`verify_between_points`.

    Attributes
    ----------
    refine : int
        Samples per interval minus one (``f = j / refine``).
    n_samples : int
        ``(n_P - 1) (refine + 1)`` (``1`` for a one-point path).
    worst_margin : float
        Smallest capacity margin over all samples [N] (eq. 19, normalized units of eq. 21).
    worst_margin_at : Location
    violations : tuple of Violation
        In path order.
    constraints : tuple of str
        The enforced constraints (the others are evaluated but never violations).
    """

    refine: int
    n_samples: int
    worst_margin: float
    worst_margin_at: Location
    violations: tuple
    constraints: tuple

    @property
    def ok(self) -> bool:
        return not self.violations

    def raise_for_violations(self) -> None:
        """Raise :class:`PlanViolationError` listing the violations, if any."""
        if not self.ok:
            v = self.violations
            raise PlanViolationError(f"the plan violates constraints between its path points "
                                     f"({self.refine}x verification): "
                                     + "; ".join(str(x) for x in v[:5])
                                     + (f"; and {len(v) - 5} more" if len(v) > 5 else "")
                                     + f"; set {setting('allow_violations')} to use it "
                                       "anyway")

    def to_dict(self) -> dict:
        return {"ok": self.ok, "refine": self.refine, "n_samples": self.n_samples,
                "worst_margin": _num(self.worst_margin),
                "worst_margin_at": self.worst_margin_at.to_dict(),
                "constraints": list(self.constraints),
                "violations": [v.to_dict() for v in self.violations]}

    @classmethod
    def from_dict(cls, d: dict) -> "Verification":
        """The inverse of :meth:`to_dict` (``ok`` follows from the violations; a ``None``
        ``worst_margin`` is ``-inf``: no tension distribution at that sample).
        """
        wm = d["worst_margin"]
        return cls(refine=int(d["refine"]), n_samples=int(d["n_samples"]),
                   worst_margin=-float("inf") if wm is None else float(wm),
                   worst_margin_at=Location.from_dict(d["worst_margin_at"]),
                   violations=tuple(Violation.from_dict(v) for v in d["violations"]),
                   constraints=tuple(str(c) for c in d["constraints"]))


def _num(x):
    """``x`` as a float, or None if it is not finite (the JSON convention of plan files)."""
    x = float(x)
    return x if np.isfinite(x) else None


# ------------------------------------------------------------------------------ sampling
def _check_refine(refine) -> int:
    if isinstance(refine, bool) or not isinstance(refine, (int, np.integer)) or refine < 1:
        raise ProblemError("refine", f"must be an integer >= 1 (samples per interval), got {refine!r}")
    return int(refine)


def sample_plan(problem, plan, path=None, refine: int = DEFAULT_REFINE):
    """Samples of the straight motion between consecutive path points, with their configuration.

    Parameters
    ----------
    problem : rcdpr.model.Problem
    plan : rcdpr.planning.Plan or dict
        ``steps`` with ``first``, ``last``, ``config``.
    path : path object, optional
        ``positions`` (n_P, 3) [m], ``rotations`` (n_P, 3, 3); default the problem's own.
    refine : int
        ``f = j / refine``, ``j = 0..refine`` per interval.

    Returns
    -------
    dict with ``interval`` (n,) int, ``fraction`` (n,), ``config`` (n,) int, ``positions``
    (n, 3) [m], ``rotations`` (n, 3, 3), ``n = (n_P - 1)(refine + 1)`` (a one-point path: its
    point, interval 0, fraction 0).
    """
    from rcdpr.planning.steps import point_configs

    refine = _check_refine(refine)
    config, path = point_configs(problem, plan, path)
    P = np.asarray(path.positions, float)
    R = np.asarray(path.rotations, float)
    n_p = P.shape[0]
    if n_p == 1:
        return dict(interval=np.zeros(1, np.intp), fraction=np.zeros(1), config=config.copy(),
                    positions=P.copy(), rotations=R.copy())
    f = np.arange(refine + 1) / refine                               # (refine + 1,)
    iv = np.repeat(np.arange(n_p - 1), refine + 1)
    fr = np.tile(f, n_p - 1)
    pos = P[iv] + fr[:, None] * (P[iv + 1] - P[iv])
    if np.allclose(R, R[0], rtol=0.0, atol=1e-12):
        rot = np.broadcast_to(R[0], (iv.size, 3, 3)).copy()
    else:
        from scipy.spatial.transform import Rotation

        rel = Rotation.from_matrix(np.einsum("nji,njk->nik", R[:-1], R[1:])).as_rotvec()
        step = Rotation.from_rotvec(fr[:, None] * rel[iv]).as_matrix()
        rot = np.einsum("nij,njk->nik", R[iv], step)
    return dict(interval=iv, fraction=fr, config=config[iv], positions=pos, rotations=rot)


def _quantities(problem, ev):
    """Per-constraint quantity of each sample (see :class:`Violation`).

    Smaller is worse except for ``pose_error``.
    """
    c = _constraint_inputs(problem)
    ratio = np.maximum((ev.max_abs_dt / c["dt_max"]).max(axis=1),
                       (ev.max_abs_dphi / c["dphi_max"]).max(axis=1))
    ratio = np.where(np.isnan(ratio), np.inf, ratio)
    return {"wrench_feasibility": (ev.capacity_margin, False),
            "cable_interference": (ev.cable_cable_min_distance, False),
            "environment_collision": (ev.environment_min_distance, False),
            "pose_error": (ratio, True)}


def _runs(mask):
    """(start, stop) of the runs of True in a 1-D bool array (stop exclusive)."""
    d = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def verify_between_points(problem, plan, path=None, refine: int = DEFAULT_REFINE,
                          settings: Optional[ConstraintSettings] = None,
                          should_cancel=None, progress=None) -> Verification:
    """Re-check a plan on the straight motion between its path points (module docstring).

    Parameters
    ----------
    problem : rcdpr.model.Problem
    plan : rcdpr.planning.Plan or dict
    path : path object, optional
        The discretized path of the plan; default the problem's own.
    refine : int
        Samples per interval minus one (default 10: ``f = 0, 0.1, ..., 1``).
    settings : ConstraintSettings, optional
        Enforced constraints (those of the map the plan was made on); default all four.
    should_cancel : callable () -> bool, optional
        Polled before every block of samples (:data:`BLOCK`; :mod:`rcdpr.deadline`).
    progress : rcdpr.progress.ProgressCallback, optional
        Samples evaluated, after every block (stage :data:`STAGE`).

    Returns
    -------
    Verification

    Raises
    ------
    ProblemError
        Steps that do not cover the path, a configuration out of range, bad ``refine``.
    """
    settings = ConstraintSettings() if settings is None else settings
    s = sample_plan(problem, plan, path, refine)
    n = s["interval"].shape[0]
    parts = []
    block = min(BLOCK, max(MIN_BLOCK, -(-n // 20)))        # ~20 reports, polls on a long path
    with Tracker(progress, STAGE, n, "samples") as tracker:
        for a in range(0, n, block):
            poll(should_cancel, STAGE)
            parts.append(evaluate_poses(problem, s["config"][a:a + block],
                                        s["positions"][a:a + block], s["rotations"][a:a + block],
                                        settings=settings))
            tracker.update(min(a + block, n))
    ev = parts[0] if len(parts) == 1 else type(parts[0])(**{
        k: np.concatenate([getattr(p, k) for p in parts]) for k in parts[0].__dataclass_fields__})

    def loc(k):
        return Location(int(s["interval"][k]), float(s["fraction"][k]), int(s["config"][k]),
                        tuple(float(x) for x in s["positions"][k]))

    margin = np.where(np.isnan(ev.capacity_margin), -np.inf, ev.capacity_margin)
    k_worst = int(np.argmin(margin))
    quantities = _quantities(problem, ev)
    found = []
    for name in settings.constraints:
        q, larger_is_worse = quantities[name]
        bad = (ev.failed & CONSTRAINT_BITS[name]) != 0
        for a, b in _runs(bad):
            seg = q[a:b]
            ties = np.flatnonzero(seg == (seg.max() if larger_is_worse else seg.min()))
            k = a + int(ties[len(ties) // 2])   # middle of ties (distance 0 inside an obstacle)
            found.append(Violation(name, loc(k), float(q[k]), loc(a), loc(b - 1), int(b - a)))
    found.sort(key=lambda v: (v.first.interval, v.first.fraction, v.constraint))
    return Verification(refine=_check_refine(refine), n_samples=n,
                        worst_margin=float(margin[k_worst]), worst_margin_at=loc(k_worst),
                        violations=tuple(found), constraints=tuple(settings.constraints))
