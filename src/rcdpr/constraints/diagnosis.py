"""Why a pose fails: nearest objects and cables per cable, and the culprit of each violation.

:func:`evaluate_poses` (:mod:`rcdpr.constraints.evaluate`) says *which* constraint of §3.5 a
(configuration, pose) pair violates; this module says *why*:

* per cable ``i`` (segment ``A_i -> B_i``, §2.1): the nearest environment object (index into
  ``environment.objects``) and its distance (§3.5.3: a collision is a distance below
  ``phi_c / 2``), from the per-object distance functions of :mod:`rcdpr.constraints.collision`
  (:func:`cable_object_distances`), and the nearest other cable and its distance ``d^cc_{i,j}``
  (eq. 7: interference below ``phi_c``);
* per violated constraint the culprit (:func:`violations`): the limiting facet of the available
  wrench set for the capacity margin (eq. 19: the cables spanning it, the cables at a tension
  bound on it, the required-wrench vertex beyond it; :func:`margin_culprit`), the interfering
  cable pairs, the colliding (cable, object) pairs, the pose-error axes over their threshold
  (eqs. 8-9);
* for a feasibility map, the number of environment-colliding poses per object
  (:func:`object_collision_counts`), computed like the map engine on the distinct
  (cable, exit point, path point) segments and only where the ``failed`` bit says environment
  collision.

Everything here is diagnosis: it recomputes distances object by object (numpy references, not
the numba kernels of the map) and never enters Definition 1.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Optional

import numpy as np

from rcdpr.constraints import collision, statics, wrench
from rcdpr.constraints.evaluate import (CONSTRAINT_BITS, ConstraintSettings, PoseEvaluation,
                                        _constraint_inputs, evaluate_poses,
                                        validate_queries_arrays)

__all__ = ["cable_object_distances", "nearest", "MarginCulprit", "margin_culprit",
           "PoseDiagnosis", "diagnose_poses", "cables", "violations", "object_ref", "object_collision_counts"]

_AXES = ("x", "y", "z")
#: Items of a culprit's text before "... and N more" (the JSON fields list them all).
_TEXT_ITEMS = 4


def _listing(items: list[str]) -> str:
    more = len(items) - _TEXT_ITEMS
    return "; ".join(items[:_TEXT_ITEMS]) + (f"; and {more} more" if more > 0 else "")


# ----------------------------------------------------------------------------- distances
def cable_object_distances(exit_points, platform_points, env, *, meshes: bool = True) -> np.ndarray:
    """Distance from every cable to every environment object, object by object (§3.5.3).

    Parameters
    ----------
    exit_points, platform_points : array_like, shape (..., 3)
        Cable end points ``A_i`` and ``B_i`` [m] (e.g. shape (n, m, 3)); broadcast together.
    env : rcdpr.model.Environment
    meshes : bool
        False: leave the mesh columns ``inf`` (their fcl queries are the slow part).

    Returns
    -------
    d : ndarray, shape (..., n_objects)
        ``d[..., k]`` is the distance [m] to ``env.objects[k]`` (0 when touching or crossing),
        from :func:`~rcdpr.constraints.collision.segment_sphere_distance`,
        ``segment_capsule_distance``, ``segment_cylinder_distance``, ``segment_box_distance``
        and ``segment_mesh_distance``. Its minimum over ``k`` is
        :func:`~rcdpr.constraints.collision.environment_min_distance`.
    """
    p0, p1 = np.broadcast_arrays(np.asarray(exit_points, float), np.asarray(platform_points, float))
    out = np.full(p0.shape[:-1] + (len(env.objects),), np.inf)
    parts = (("sphere", env.spheres, collision.segment_sphere_distance),
             ("capsule", env.capsules, _capsule_columns),
             ("cylinder", env.cylinders, collision.segment_cylinder_distance),
             ("box", env.boxes, collision.segment_box_distance))
    for kind, arrays, fn in parts:
        cols = env.indices(kind)
        if cols:
            out[..., cols] = fn(p0, p1, *arrays())
    cols = env.indices("mesh")
    if cols and meshes:
        out[..., cols] = collision.segment_mesh_distance(p0, p1, env.meshes())
    return out


def _capsule_columns(p0, p1, c0, c1, radii) -> np.ndarray:
    """``segment_capsule_distance`` (..., n), one compiled call per capsule.

    :func:`~rcdpr.constraints.collision.segments_capsules_min_distance` over a single capsule is
    that capsule's distance; its numba kernel is ~10x faster than the numpy reference on the
    ~400,000 segments of a map diagnosis (``rcdpr map --diagnose``).
    """
    out = np.empty(p0.shape[:-1] + (len(radii),))
    for k in range(len(radii)):
        out[..., k] = collision.segments_capsules_min_distance(p0, p1, c0[k:k + 1], c1[k:k + 1],
                                                               radii[k:k + 1])
    return out


def nearest(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index and value of the minimum over the last axis (index -1 where it is empty or all inf).

    Parameters
    ----------
    d : ndarray, shape (..., k)

    Returns
    -------
    (index int (...,), distance float (...,) [m], ``inf`` where there is nothing)
    """
    if d.shape[-1] == 0:
        return np.full(d.shape[:-1], -1, np.int64), np.full(d.shape[:-1], np.inf)
    k = np.argmin(d, axis=-1)
    v = np.take_along_axis(d, k[..., None], axis=-1)[..., 0]
    return np.where(np.isfinite(v), k, -1), v


# ----------------------------------------------------------------------------- capacity margin
@dataclass
class MarginCulprit:
    """The facet of the available wrench set that limits the capacity margin (eq. 19).

    The margin is ``min over required-wrench vertices w_e and facets n . y <= d of the
    available wrench set {W_n tau} of (d - n . (-w_{e,n}))`` (eqs. 19-21, normalized units).
    The facet attaining it is spanned by 5 cables (``facet_cables``, free on the facet); every
    other cable is at a tension bound there: on the facet, ``tau_i = tau_max`` where the
    column's component along ``n`` is positive (``at_max``) and ``tau_min`` where negative
    (``at_min``). ``normal`` is the facet normal (a direction of normalized wrench in which
    the cables cannot push further), ``vertex`` the required-wrench vertex that lies closest to
    (or, for a negative margin, farthest beyond) it.

    Attributes (leading shape (n,))
    ----------
    margin : float (n,)
        Capacity margin [N] (equals :func:`~rcdpr.constraints.wrench.capacity_margin`);
        ``-inf`` where rank W < 6 or a cable has zero length.
    facet_cables : int (n, 5)
        Cables spanning the limiting facet (-1 rows where degenerate).
    normal : float (n, 6)
        Unit facet normal in normalized wrench coordinates (forces [N], moments / r_g [N]).
    vertex : int (n,)
        Index into ``task.required_wrench_vertices()`` (-1 where degenerate).
    at_max, at_min : bool (n, m)
        Cables at ``tau_max`` / ``tau_min`` on the facet.
    degenerate : str list (n,)
        Why there is no facet ("" where there is one).
    """

    margin: np.ndarray
    facet_cables: np.ndarray
    normal: np.ndarray
    vertex: np.ndarray
    at_max: np.ndarray
    at_min: np.ndarray
    degenerate: list


def margin_culprit(W, tau_min, tau_max, required, r_g) -> MarginCulprit:
    """Limiting facet and vertex of the capacity margin (eq. 19 with eqs. 20-21), per pose.

    The hyperplane-shifting method of
    :func:`~rcdpr.constraints.wrench.capacity_margin_reference` with the arg-min kept: for every
    5-column subset ``S`` of ``W_n`` the facet normal is the left singular vector of
    ``W_n[:, S]`` with zero singular value; the two parallel facets have the offsets of the
    zonotope's support function. Written out here rather than in ``wrench.py`` because the
    map needs only the value (compiled kernel), while the diagnosis needs which facet, vertex
    and bounds; a test checks that both margins agree.

    Parameters
    ----------
    W : array_like, shape (n, 6, m)
        Wrench matrices of eq. 3 (un-normalized).
    tau_min, tau_max : array_like, shape (m,)
        Tension bounds of eq. 5 [N].
    required : array_like, shape (n_v, 6)
        Required external wrench vertices [N, N m].
    r_g : float
        Radius of gyration [m] (eqs. 20-21).

    Returns
    -------
    MarginCulprit
    """
    W = np.asarray(W, float)
    n, m = W.shape[0], W.shape[-1]
    lo = np.broadcast_to(np.asarray(tau_min, float), (m,))
    hi = np.broadcast_to(np.asarray(tau_max, float), (m,))
    Wn = wrench.normalize_wrench_matrix(W, r_g)
    X = -wrench.normalize_wrench(np.asarray(required, float), r_g)  # (n_v, 6)
    best = np.full(n, np.inf)
    subset = np.full((n, 5), -1, np.int64)
    normal = np.zeros((n, 6))
    vertex = np.full(n, -1, np.int64)
    if n == 0:
        return MarginCulprit(best, subset, normal, vertex, np.zeros((0, m), bool),
                             np.zeros((0, m), bool), [])
    sv = np.linalg.svd(Wn, compute_uv=False)
    full_rank = sv[:, 5] > wrench.RANK_TOL * sv[:, 0]
    zero = np.all(Wn[:, 0:3, :] == 0.0, axis=1)  # (n, m) zero force column
    for S in itertools.combinations(range(m), 5):
        U, s, _ = np.linalg.svd(Wn[:, :, list(S)])
        nrm = U[:, :, 5]
        facet = s[:, 4] > wrench.DEGENERATE_TOL * sv[:, 0]
        c = np.einsum("nk,nkm->nm", nrm, Wn)
        d_plus = np.maximum(c * hi, c * lo).sum(axis=1)
        d_minus = np.maximum(-c * hi, -c * lo).sum(axis=1)
        q = nrm @ X.T  # (n, n_v)
        plus = d_plus - q.max(axis=1)
        minus = d_minus + q.min(axis=1)
        use_minus = minus < plus
        dist = np.where(use_minus, minus, plus)
        better = facet & (dist < best)
        best = np.where(better, dist, best)
        subset[better] = S
        normal[better] = np.where(use_minus[:, None], -nrm, nrm)[better]
        vertex[better] = np.where(use_minus, q.argmin(axis=1), q.argmax(axis=1))[better]
    bad = ~full_rank | zero.any(axis=1)
    best[bad] = -np.inf
    subset[bad], vertex[bad], normal[bad] = -1, -1, 0.0
    c = np.einsum("nk,nkm->nm", normal, Wn)
    free = np.zeros((n, m), bool)
    rows = np.flatnonzero(~bad)
    free[rows[:, None], subset[rows]] = True
    at_max = ~free & ~bad[:, None] & (c > 0)
    at_min = ~free & ~bad[:, None] & (c < 0)
    why = []
    for k in range(n):
        if zero[k].any():
            why.append(f"cable {int(np.flatnonzero(zero[k])[0])} has zero length (its direction "
                       "is undefined)")
        elif not full_rank[k]:
            why.append("rank W < 6: the cables do not span the 6-D wrench space")
        else:
            why.append("")
    return MarginCulprit(best, subset, normal, vertex, at_max, at_min, why)


# ----------------------------------------------------------------------------- per pose
@dataclass
class PoseDiagnosis:
    """Per-(configuration, pose) diagnosis; leading shape (n,), ``m`` cables.

    Attributes
    ----------
    evaluation : PoseEvaluation
        The constraints of §3.5 (:func:`~rcdpr.constraints.evaluate.evaluate_poses`).
    nearest_object : int (n, m)
        Index into ``environment.objects`` of the object nearest to each cable (-1: none).
    object_distance : float (n, m)
        Its distance [m] (``inf`` without obstacles); collision below ``phi_c / 2``.
    object_distances : float (n, m, n_objects)
        Every cable-object distance [m].
    nearest_cable : int (n, m)
        The other cable nearest to each cable.
    cable_distance : float (n, m)
        ``min_j d^cc_{i,j}`` [m] (eq. 7); interference below ``phi_c``.
    cable_distances : float (n, m, m)
        ``d^cc_{i,j}`` (diagonal ``inf``).
    margin : MarginCulprit
    platform_inside : int (n,)
        Index of an object that strictly contains the platform point ``t`` (-1: none); such a
        pose is refused on a path (:meth:`rcdpr.model.Problem.discretized_path`), a query may
        still ask for it.
    """

    evaluation: PoseEvaluation
    nearest_object: np.ndarray
    object_distance: np.ndarray
    object_distances: np.ndarray
    nearest_cable: np.ndarray
    cable_distance: np.ndarray
    cable_distances: np.ndarray
    margin: MarginCulprit
    platform_inside: np.ndarray


def diagnose_poses(problem, config_indices, positions, rotations=None, *,
                   settings: Optional[ConstraintSettings] = None) -> PoseDiagnosis:
    """Evaluate (configuration, pose) pairs and diagnose them (module docstring).

    Parameters
    ----------
    problem : rcdpr.model.Problem
    config_indices : array_like of int, shape (n,)
    positions : array_like, shape (n, 3)
        Platform positions [m].
    rotations : array_like, shape (n, 3, 3), optional
        Default the task's rotation.
    settings : ConstraintSettings, optional

    Returns
    -------
    PoseDiagnosis

    Raises
    ------
    ProblemError
        As :func:`~rcdpr.constraints.evaluate.evaluate_poses`.
    """
    ev = evaluate_poses(problem, config_indices, positions, rotations, settings=settings)
    idx, pos, rot = validate_queries_arrays(problem, config_indices, positions, rotations)
    c = _constraint_inputs(problem)
    n, m = idx.shape[0], c["anchors"].shape[0]
    exits = np.asarray(problem.configurations().exit_points(idx), float).reshape(n, m, 3)
    geom = statics.cable_geometry(exits, pos, rot, c["anchors"])
    platform = pos[:, None, :] + geom.r
    dobj = cable_object_distances(exits, platform, problem.environment)
    k_obj, d_obj = nearest(dobj)
    dcc = collision.cable_cable_distances(exits, platform)
    k_cab, d_cab = nearest(dcc)
    W = statics.wrench_matrix(geom.unit, geom.r)
    mc = margin_culprit(W, c["tau_min"], c["tau_max"], c["required"], c["r_g"])
    return PoseDiagnosis(evaluation=ev, nearest_object=k_obj, object_distance=d_obj,
                         object_distances=dobj, nearest_cable=k_cab, cable_distance=d_cab,
                         cable_distances=dcc, margin=mc,
                         platform_inside=problem.environment.first_inside(pos))


def object_ref(env, k: int) -> Optional[dict]:
    """``{index, type, name}`` of ``env.objects[k]`` (None for k < 0), JSON-able."""
    if k < 0:
        return None
    o = env.objects[k]
    return {"index": int(k), "type": o.type, "name": o.name}


def cables(problem, diag: PoseDiagnosis, k: int) -> list[dict]:
    """Per cable of pose ``k``: nearest object and other cable, with distances [m] (JSON-able).

    Cables are 0-based (the index of ``robot.anchors``); a distance without an object is None.
    """
    env = problem.environment
    out = []
    for i in range(diag.nearest_cable.shape[1]):
        d = float(diag.object_distance[k, i])
        out.append({"cable": i,
                    "nearest_object": object_ref(env, int(diag.nearest_object[k, i])),
                    "object_distance": d if np.isfinite(d) else None,
                    "nearest_cable": int(diag.nearest_cable[k, i]),
                    "cable_distance": float(diag.cable_distance[k, i])})
    return out


def violations(problem, diag: PoseDiagnosis, k: int) -> list[dict]:
    """The culprit of every violated (enforced) constraint of pose ``k`` (JSON-able dicts).

    One dict per violated constraint, ``{"constraint": name, "culprit": text, ...details}``:

    * ``wrench_feasibility`` (eq. 19 <= 0): the limiting facet (:class:`MarginCulprit`):
      ``facet_cables``, ``cables_at_tension_max`` / ``_min``, the required-wrench ``vertex``
      (index and value [N, N m]) and the facet ``direction`` (normalized wrench);
    * ``cable_interference`` (eq. 7): ``pairs`` [[i, j, distance], ...] below ``phi_c``, closest
      first;
    * ``environment_collision`` (§3.5.3): ``collisions`` [{cable, object, distance}] below
      ``phi_c / 2``, closest first;
    * ``pose_error`` (eqs. 8-9): ``axes`` [{quantity, axis, value, limit}] over their
      threshold, or that no tension distribution exists.
    """
    ev, env = diag.evaluation, problem.environment
    c = _constraint_inputs(problem)
    bits = int(ev.failed[k])
    out = []
    if bits & CONSTRAINT_BITS["wrench_feasibility"]:
        mc = diag.margin
        margin = float(mc.margin[k])
        if mc.degenerate[k]:
            out.append({"constraint": "wrench_feasibility", "margin": None,
                        "culprit": mc.degenerate[k]})
        else:
            v = int(mc.vertex[k])
            top = [int(i) for i in np.flatnonzero(mc.at_max[k])]
            bottom = [int(i) for i in np.flatnonzero(mc.at_min[k])]
            w = [float(x) for x in c["required"][v]]
            text = (f"margin {margin:.6g} N <= 0 on the facet spanned by cables "
                    f"{[int(i) for i in mc.facet_cables[k]]}"
                    + (f", cables {top} at tension_max" if top else "")
                    + (f", cables {bottom} at tension_min" if bottom else "")
                    + f"; -w_e of required wrench vertex {v} (w_e = {np.round(w, 6).tolist()} "
                      "[N, N m]) lies beyond it, outside the available wrench set (eq. 6)")
            out.append({"constraint": "wrench_feasibility", "margin": margin,
                        "facet_cables": [int(i) for i in mc.facet_cables[k]],
                        "cables_at_tension_max": top, "cables_at_tension_min": bottom,
                        "vertex": v, "vertex_wrench": w,
                        "direction": [float(x) for x in mc.normal[k]], "culprit": text})
    if bits & CONSTRAINT_BITS["cable_interference"]:
        d = diag.cable_distances[k]
        i, j = np.triu_indices(d.shape[0], 1)
        hit = np.flatnonzero(d[i, j] < c["diameter"])
        hit = hit[np.argsort(d[i, j][hit], kind="stable")]
        pairs = [[int(i[h]), int(j[h]), float(d[i[h], j[h]])] for h in hit]
        text = _listing([f"cables {a} and {b} {x * 1e3:.3g} mm apart" for a, b, x in pairs])
        out.append({"constraint": "cable_interference", "limit": c["diameter"], "pairs": pairs,
                    "culprit": f"{text} (< phi_c = {c['diameter'] * 1e3:.3g} mm)"})
    if bits & CONSTRAINT_BITS["environment_collision"]:
        d = diag.object_distances[k]
        cab, obj = np.nonzero(d < 0.5 * c["diameter"])
        order = np.argsort(d[cab, obj], kind="stable")
        hits = [{"cable": int(cab[h]), "object": object_ref(env, int(obj[h])),
                 "distance": float(d[cab[h], obj[h]])} for h in order]
        text = _listing([f"cable {h['cable']} -> {env.label(h['object']['index'])} "
                         f"{h['distance'] * 1e3:.3g} mm" for h in hits])
        out.append({"constraint": "environment_collision", "limit": 0.5 * c["diameter"],
                    "collisions": hits,
                    "culprit": f"{text} (< phi_c / 2 = {0.5e3 * c['diameter']:.3g} mm)"})
    if bits & CONSTRAINT_BITS["pose_error"]:
        if not np.all(np.isfinite(ev.tensions[k])):
            out.append({"constraint": "pose_error", "axes": [],
                        "culprit": "no tension distribution balances the weight within "
                                   "[tension_min, tension_max] (eqs. 3, 5)"})
        else:
            axes = []
            for q, vals, lim, unit in (("position_error", ev.max_abs_dt[k], c["dt_max"], "m"),
                                       ("orientation_error", ev.max_abs_dphi[k], c["dphi_max"], "rad")):
                for a in range(3):
                    if not vals[a] <= lim[a]:
                        axes.append({"quantity": q, "axis": _AXES[a], "value": float(vals[a]),
                                     "limit": float(lim[a]), "unit": unit})
            text = "; ".join(f"{x['quantity']} {x['axis']}: {x['value']:.4g} {x['unit']} > "
                             f"{x['limit']:.4g} {x['unit']}" for x in axes)
            out.append({"constraint": "pose_error", "axes": axes, "culprit": text})
    return out


# ----------------------------------------------------------------------------- map
def object_collision_counts(problem, failed, positions, rotations) -> dict:
    """Environment-colliding poses of a feasibility map, counted per object (§3.5.3).

    Only poses whose ``failed`` bit says environment collision are examined, and, like the
    map engine, distances are computed once per distinct (cable, exit point, path point)
    segment -- here only for the segments some such pose uses, object by object (meshes only
    where the segment reaches the mesh's bounding sphere). A pose counts for an object when
    one of its cables is within ``phi_c / 2`` of it.

    Parameters
    ----------
    problem : rcdpr.model.Problem
    failed : uint8 array, shape (n_configs, n_P)
        :attr:`FeasibilityMap.failed`.
    positions : (n_P, 3); rotations : (n_P, 3, 3)
        The map's path points [m].

    Returns
    -------
    dict with ``colliding`` (number of environment-failed poses), ``segments`` (segments
    examined), and ``objects``: one dict per object with ``poses`` (colliding poses),
    ``only`` (poses colliding with no other object) and ``cables`` (cables that hit it), in
    ``environment.objects`` order.
    """
    env = problem.environment
    c = _constraint_inputs(problem)
    failed = np.asarray(failed)
    E = (failed & CONSTRAINT_BITS["environment_collision"]) != 0  # (n_c, n_P)
    n_obj, m = len(env.objects), c["anchors"].shape[0]
    exits, inverse = problem.configurations().distinct_exit_points()
    pos = np.asarray(positions, float)
    rot = np.asarray(rotations, float)
    hit_by = np.zeros((m, n_obj), bool)
    count_of = np.zeros(E.shape, np.uint8)      # objects hit per pose
    hits = [np.zeros(E.shape, bool) for _ in range(n_obj)] if E.any() else []
    n_seg = 0
    for cab in range(m if hits else 0):
        inv = inverse[:, cab]
        u_pts = np.asarray(exits[cab], float).reshape(-1, 3)
        # needed[u, p]: some environment-failed configuration uses exit point u at point p
        order = np.argsort(inv, kind="stable")
        used, starts = np.unique(inv[order], return_index=True)
        needed = np.zeros((len(u_pts), E.shape[1]), bool)
        needed[used] = np.logical_or.reduceat(E[order], starts, axis=0)
        uu, pp = np.nonzero(needed)
        if uu.size == 0:
            continue
        n_seg += uu.size
        g = statics.cable_geometry(u_pts[uu][:, None, :], pos[pp], rot[pp], c["anchors"][cab:cab + 1])
        a, b = u_pts[uu], pos[pp] + g.r[:, 0, :]
        d = _segment_object_distances(a, b, env, 0.5 * c["diameter"])  # (s, n_obj)
        for k in np.flatnonzero((d < 0.5 * c["diameter"]).any(axis=0)):
            table = np.zeros_like(needed)
            sel = d[:, k] < 0.5 * c["diameter"]
            table[uu[sel], pp[sel]] = True
            h = table[inv] & E
            hits[k] |= h
            hit_by[cab, k] = True
    for h in hits:
        count_of += h
    objects = [{"index": k, "type": env.objects[k].type, "name": env.objects[k].name,
                "poses": int(np.count_nonzero(hits[k])) if hits else 0,
                "only": int(np.count_nonzero(hits[k] & (count_of == 1))) if hits else 0,
                "cables": [int(i) for i in np.flatnonzero(hit_by[:, k])]} for k in range(n_obj)]
    return {"colliding": int(np.count_nonzero(E)), "segments": int(n_seg), "objects": objects}


def _segment_object_distances(a, b, env, reach) -> np.ndarray:
    """Like :func:`cable_object_distances` for segments (s, 3); meshes prefiltered.

    A mesh's distance is computed (fcl, one query per segment) only for the segments within
    ``reach`` of its bounding sphere (centre of its axis-aligned bounds, half their diagonal);
    the others are farther than ``reach`` from the mesh and get ``inf``.
    """
    out = cable_object_distances(a, b, env, meshes=False)
    for k, mesh in zip(env.indices("mesh"), env.meshes()):
        lo, hi = mesh.bounds
        centre, radius = (lo + hi) / 2.0, float(np.linalg.norm(hi - lo)) / 2.0
        near = collision.segment_sphere_distance(a, b, centre[None], [radius])[:, 0] < reach
        if near.any():
            out[near, k] = collision.segment_mesh_distance(a[near], b[near], [mesh])[:, 0]
    return out
