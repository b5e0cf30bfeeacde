"""Constraint evaluation of (configuration, pose) pairs: the one source of truth (paper §3.5).

:func:`evaluate_poses` evaluates the four constraints of §3.5 for a batch of
(configuration index, platform pose) pairs and combines them by Definition 1 (eq. 10):

* wrench feasibility (§3.5.1, eq. 6): capacity margin of eq. 19 (normalized by eqs. 20-21)
  ``> 0``, i.e. ``-w_e`` of every required-wrench vertex lies in the available wrench set;
* cable interference (§3.5.2, eq. 7): smallest distance between two cables ``< phi_c``;
* cable-environment collision (§3.5.3): smallest cable-environment distance ``< phi_c / 2``;
* pose error (§3.5.4, eqs. 8-9): per-axis position / orientation errors of eq. 4 over the
  process-wrench vertices within the thresholds, at the minimum-2-norm tension distribution of
  the nominal wrench (weight only, §2.2); a pose with no tension distribution fails it.

The map engine (:mod:`rcdpr.mapping.engine`) calls the same kernels on the same inputs (it only
deduplicates per-cable work), and ``rcdpr evaluate`` prints these fields; a unit test checks
that both agree entry by entry.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Optional

import numpy as np

from rcdpr.errors import ProblemError

__all__ = ["PoseEvaluation", "ConstraintSettings", "evaluate_poses", "validate_queries_arrays",
           "CONSTRAINT_BITS", "ALL_CONSTRAINTS", "failed_names"]

#: Bit of :attr:`FeasibilityMap.failed` for each constraint (paper §3.5). A set bit means the
#: constraint phi_l(i, j) = 1 (violated).
CONSTRAINT_BITS = {
    "wrench_feasibility": 1,  # §3.5.1, eq. 6: capacity margin <= 0
    "cable_interference": 2,  # §3.5.2, eq. 7: cable-cable distance < cable diameter
    "environment_collision": 4,  # §3.5.3: cable-environment distance < cable radius
    "pose_error": 8,  # §3.5.4, eqs. 8-9: pose error outside the thresholds
}


def failed_names(bits: int) -> list[str]:
    """Names of the violated constraints encoded in a failure bitmask."""
    return [name for name, bit in CONSTRAINT_BITS.items() if int(bits) & bit]


#: Every constraint name, in bit order (the default of :class:`ConstraintSettings`).
ALL_CONSTRAINTS = tuple(CONSTRAINT_BITS)


@dataclass(frozen=True)
class ConstraintSettings:
    """Which constraints of §3.5 enter Definition 1 (part of every map's cache key).

    Attributes
    ----------
    constraints : tuple of str
        Names of :data:`CONSTRAINT_BITS` that are enforced. A disabled constraint
        is still evaluated and reported, but never sets its bit in ``failed`` and does not
        enter ``feasible``.
    """

    constraints: tuple = ALL_CONSTRAINTS

    def __post_init__(self):
        names = tuple(self.constraints)
        for n in names:
            if n not in CONSTRAINT_BITS:
                raise ProblemError("settings.constraints",
                                   f"unknown constraint {n!r}; expected some of {list(CONSTRAINT_BITS)}")
        object.__setattr__(self, "constraints", tuple(n for n in CONSTRAINT_BITS if n in names))

    @property
    def mask(self) -> int:
        """Bitmask of the enforced constraints."""
        return int(sum(CONSTRAINT_BITS[n] for n in self.constraints))

    def as_dict(self) -> dict:
        return {"constraints": list(self.constraints)}


@dataclass
class PoseEvaluation:
    """Per-(configuration, pose) results of :func:`evaluate_poses`; every field has length n.

    Attributes
    ----------
    feasible : bool (n,)
        Definition 1: every enforced constraint satisfied.
    wrench_feasible : bool (n,)
        ``capacity_margin > 0`` (§3.5.1).
    capacity_margin : float (n,)
        Eq. 19 with eqs. 20-21 [N]; ``-inf`` where rank W < 6.
    tensions : float (n, m)
        Minimum-2-norm tensions balancing the nominal wrench (weight) within the bounds of
        eq. 5 [N]; NaN rows where no distribution exists.
    tension_norm : float (n,)
        ``||tensions||_2`` [N]; NaN where no distribution exists.
    position_error, orientation_error : float (n,)
        Largest ``||delta t||_2`` [m] / ``||delta phi||_2`` [rad] over the process-wrench
        vertices (eq. 4); NaN where no distribution exists, inf where K is singular.
    max_abs_dt, max_abs_dphi : float (n, 3)
        Per-axis largest errors compared with the thresholds of eqs. 8-9.
    pose_error_ok : bool (n,)
        Eqs. 8-9 hold (False where no distribution exists).
    cable_cable_min_distance : float (n,)
        Smallest distance between two cable segments [m].
    cable_interference : bool (n,)
        ``cable_cable_min_distance < phi_c`` (eq. 7).
    environment_min_distance : float (n,)
        Smallest cable-environment distance [m] (inf without obstacles).
    environment_collision : bool (n,)
        ``environment_min_distance < phi_c / 2`` (§3.5.3).
    failed : uint8 (n,)
        Bitmask of the violated enforced constraints (:data:`CONSTRAINT_BITS`).
    """

    feasible: np.ndarray
    wrench_feasible: np.ndarray
    capacity_margin: np.ndarray
    tensions: np.ndarray
    tension_norm: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray
    max_abs_dt: np.ndarray
    max_abs_dphi: np.ndarray
    pose_error_ok: np.ndarray
    cable_cable_min_distance: np.ndarray
    cable_interference: np.ndarray
    environment_min_distance: np.ndarray
    environment_collision: np.ndarray
    failed: np.ndarray

    def __len__(self) -> int:
        return int(self.feasible.shape[0])

    def row(self, k: int) -> dict:
        """Entry ``k`` as a dict of Python scalars / lists (JSON-able except inf/NaN)."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)[k]
            out[f.name] = v.tolist() if isinstance(v, np.ndarray) else v.item()
        return out


def _constraint_inputs(problem):
    """Per-problem constants of the kernels (tension bounds, vertices, thresholds, ...)."""
    robot, task = problem.robot, problem.task
    return dict(
        anchors=np.asarray(robot.anchors, float),
        tau_min=np.asarray(robot.tension_min, float),
        tau_max=np.asarray(robot.tension_max, float),
        r_g=float(robot.radius_of_gyration),
        required=np.asarray(task.required_wrench_vertices(), float),
        w_g=np.asarray(task.weight_wrench(), float),
        process=np.asarray(task.process_wrench_vertices(), float),
        dt_max=np.asarray(task.position_error_max, float),
        dphi_max=np.asarray(task.orientation_error_max, float),
        diameter=float(robot.cable_diameter),
    )


def validate_queries_arrays(problem, config_indices, positions, rotations=None):
    """Validate and convert the inputs of :func:`evaluate_poses`.

    Returns
    -------
    (idx (n,) int64, positions (n, 3), rotations (n, 3, 3))
    """
    n_configs = problem.configurations().n_configs
    idx = np.asarray(config_indices)
    if idx.ndim != 1:
        raise ProblemError("config_indices", f"expected shape (n,), got {idx.shape}")
    if idx.size and not np.issubdtype(idx.dtype, np.integer):
        if not (np.issubdtype(idx.dtype, np.floating) and np.all(np.isfinite(idx))
                and np.all(idx == np.round(idx))):
            raise ProblemError("config_indices", "configuration indices must be integers")
    idx = idx.astype(np.int64)
    bad = np.flatnonzero((idx < 0) | (idx >= n_configs))
    if bad.size:
        raise ProblemError(f"config_indices[{bad[0]}]",
                           f"configuration index {idx[bad[0]]} out of range 0..{n_configs - 1}")
    try:
        pos = np.asarray(positions, dtype=float)
    except (TypeError, ValueError):
        raise ProblemError("positions", "must be an (n, 3) array of numbers") from None
    if pos.shape != (idx.shape[0], 3):
        raise ProblemError("positions", f"expected shape ({idx.shape[0]}, 3), got {pos.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(pos), axis=1))
    if bad.size:
        raise ProblemError(f"positions[{bad[0]}]", "contains NaN or infinite values")
    if rotations is None:
        rot = np.broadcast_to(np.asarray(problem.task.rotation, float), (idx.shape[0], 3, 3))
    else:
        try:
            rot = np.asarray(rotations, dtype=float)
        except (TypeError, ValueError):
            raise ProblemError("rotations", "must be an (n, 3, 3) array of numbers") from None
        if rot.shape != (idx.shape[0], 3, 3):
            raise ProblemError("rotations", f"expected shape ({idx.shape[0]}, 3, 3), got {rot.shape}")
        bad = np.flatnonzero(~np.all(np.isfinite(rot), axis=(1, 2)))
        if bad.size:
            raise ProblemError(f"rotations[{bad[0]}]", "contains NaN or infinite values")
        err = np.abs(np.einsum("nji,njk->nik", rot, rot) - np.eye(3)).max(axis=(1, 2))
        bad = np.flatnonzero((err > 1e-6) | (np.linalg.det(rot) < 0))
        if bad.size:
            raise ProblemError(f"rotations[{bad[0]}]", "is not a rotation matrix")
    return idx, pos, np.ascontiguousarray(rot)


def combine(settings: ConstraintSettings, margin, interference, collision, pose_ok):
    """Failure bitmask and Definition 1 (eq. 10) from the four constraint outcomes.

    Parameters
    ----------
    settings : ConstraintSettings
    margin : float (...,)
        Capacity margin [N]; the wrench constraint fails where ``margin <= 0`` (or NaN).
    interference, collision : bool (...,)
        Violations of eq. 7 and §3.5.3.
    pose_ok : bool (...,)
        Eqs. 8-9 satisfied.

    Returns
    -------
    (failed uint8 (...,), feasible bool (...,))
    """
    on = set(settings.constraints)
    failed = np.zeros(np.shape(margin), dtype=np.uint8)
    if "wrench_feasibility" in on:
        failed |= np.where(~(np.asarray(margin) > 0.0), CONSTRAINT_BITS["wrench_feasibility"], 0).astype(np.uint8)
    if "cable_interference" in on:
        failed |= np.where(interference, CONSTRAINT_BITS["cable_interference"], 0).astype(np.uint8)
    if "environment_collision" in on:
        failed |= np.where(collision, CONSTRAINT_BITS["environment_collision"], 0).astype(np.uint8)
    if "pose_error" in on:
        failed |= np.where(~np.asarray(pose_ok, bool), CONSTRAINT_BITS["pose_error"], 0).astype(np.uint8)
    return failed, failed == 0


def tension_stage(problem, W, geometry_of, consts=None):
    """Minimum-norm tensions and pose errors at given poses (eqs. 3, 4, 8, 9).

    Shared by :func:`evaluate_poses` and the map engine so that both use exactly the same
    kernels: :func:`rcdpr.constraints.wrench.min_norm_tensions` at the nominal wrench ``w_g`` (weight
    only), then the compiled :func:`rcdpr.constraints.stiffness.stiffness_pose_errors` over the
    process-wrench vertices where a distribution exists, then eqs. 8-9.

    Parameters
    ----------
    problem : rcdpr.model.Problem
    W : ndarray (n, 6, m)
        Wrench matrices of the poses.
    geometry_of : callable(sel) -> (r (k, m, 3), unit (k, m, 3), length (k, m))
        Cable geometry of the poses ``sel`` (int array into ``0..n-1``), asked only for the
        poses with a tension distribution.

    Returns
    -------
    dict with tensions (n, m) [N], tension_norm (n,) [N], position_error (n,) [m],
    orientation_error (n,) [rad], max_abs_dt (n, 3), max_abs_dphi (n, 3), pose_error_ok (n,)
    (False where no distribution exists).
    """
    from rcdpr.constraints import stiffness, wrench

    c = _constraint_inputs(problem) if consts is None else consts
    n = W.shape[0]
    tensions, exists = wrench.min_norm_tensions(W, c["w_g"], c["tau_min"], c["tau_max"])
    tensions = np.where(exists[:, None], tensions, np.nan)
    tnorm = np.full(n, np.nan)
    pos_err = np.full(n, np.nan)
    ori_err = np.full(n, np.nan)
    dt = np.full((n, 3), np.nan)
    dphi = np.full((n, 3), np.nan)
    ok = np.zeros(n, dtype=bool)
    sel = np.flatnonzero(exists)
    if sel.size:
        ts = tensions[sel]
        tnorm[sel] = np.sqrt(np.einsum("ni,ni->n", ts, ts))
        r, unit, length = geometry_of(sel)
        k = problem.robot.cable_stiffness(length)
        pe = stiffness.stiffness_pose_errors((r, unit, length), np.maximum(ts, 0.0), k, c["process"])
        pos_err[sel], ori_err[sel] = pe.position_error, pe.orientation_error
        dt[sel], dphi[sel] = pe.max_abs_dt, pe.max_abs_dphi
        ok[sel] = stiffness.pose_error_ok(pe.max_abs_dt, pe.max_abs_dphi, c["dt_max"], c["dphi_max"])
    return dict(tensions=tensions, tension_norm=tnorm, position_error=pos_err,
                orientation_error=ori_err, max_abs_dt=dt, max_abs_dphi=dphi, pose_error_ok=ok)


def evaluate_poses(problem, config_indices, positions, rotations=None, *,
                   settings: Optional[ConstraintSettings] = None) -> PoseEvaluation:
    """Evaluate every constraint of §3.5 and Definition 1 for (configuration, pose) pairs.

    Parameters
    ----------
    problem : rcdpr.model.Problem
    config_indices : array_like of int, shape (n,)
        Configuration indices ``j`` (:class:`rcdpr.model.ConfigurationSet` order).
    positions : array_like, shape (n, 3)
        Platform positions ``t`` in the base frame [m].
    rotations : array_like, shape (n, 3, 3), optional
        Platform orientations; default the task's constant rotation.
    settings : ConstraintSettings, optional
        Enforced constraints; default all four.

    Returns
    -------
    PoseEvaluation

    Raises
    ------
    ProblemError
        Index out of range, wrong shape, NaN / inf, not a rotation matrix.
    """
    from rcdpr.constraints import collision, statics, wrench

    settings = ConstraintSettings() if settings is None else settings
    idx, pos, rot = validate_queries_arrays(problem, config_indices, positions, rotations)
    c = _constraint_inputs(problem)
    n, m = idx.shape[0], c["anchors"].shape[0]
    exits = np.asarray(problem.configurations().exit_points(idx), float).reshape(n, m, 3)
    geom = statics.cable_geometry(exits, pos, rot, c["anchors"])
    W = statics.wrench_matrix(geom.unit, geom.r)
    margin = np.asarray(wrench.capacity_margin(W, c["tau_min"], c["tau_max"], c["required"], c["r_g"]),
                        float).reshape(n)
    platform = pos[:, None, :] + geom.r  # B_i = t + R b_i
    dcc = np.asarray(collision.cable_cable_min_distance(exits, platform), float).reshape(n)
    denv = np.asarray(collision.environment_min_distance(exits, platform, problem.environment),
                      float).reshape(n, m).min(axis=1) if n else np.zeros(0)
    ts = tension_stage(problem, W, lambda sel: (geom.r[sel], geom.unit[sel], geom.length[sel]), c)
    interference = collision.cable_interference(dcc, c["diameter"])      # eq. 7
    coll = collision.environment_collision(denv, c["diameter"])          # §3.5.3
    failed, feasible = combine(settings, margin, interference, coll, ts["pose_error_ok"])
    return PoseEvaluation(
        feasible=feasible, wrench_feasible=margin > 0.0, capacity_margin=margin,
        tensions=ts["tensions"], tension_norm=ts["tension_norm"],
        position_error=ts["position_error"], orientation_error=ts["orientation_error"],
        max_abs_dt=ts["max_abs_dt"], max_abs_dphi=ts["max_abs_dphi"],
        pose_error_ok=ts["pose_error_ok"], cable_cable_min_distance=dcc,
        cable_interference=interference, environment_min_distance=denv,
        environment_collision=coll, failed=failed)
