"""Cable interference and cable-environment distances (paper §3.5.2-3.5.3, eq. 7).

Cables are straight segments ``A_i -> B_i`` (§2.1). All distances are in metres, world frame.

* :func:`segment_distance`: closed-form minimum distance between segments (Lumelsky 1985, ref.
  [31]), batched, exact for parallel and zero-length segments.
* :func:`cable_cable_distances` / :func:`cable_cable_min_distance`: the ``C(m, 2)`` cable pairs;
  interference (eq. 7) when the distance is below the cable diameter
  (:func:`cable_interference`).
* Cable-environment distances, 0 when the cable touches or enters the object: spheres
  (point-segment), capsules (segment-segment minus radius), solid finite cylinders (exact, by a
  convex 1-D minimization, see :func:`segment_cylinder_distance`), oriented boxes (slab
  clipping, endpoints and edges) and triangle meshes (exact per segment with python-fcl, or
  decided against the collision threshold by a tree, an exact kernel and fcl only near the
  threshold: :mod:`rcdpr.constraints.mesh`). A collision (§3.5.3) is a distance below the cable
  radius (:func:`environment_collision`).

The numba kernels of :mod:`rcdpr.constraints._collision_kernels` implement the hot cable-cable and
cable-capsule loops; the numpy functions here are the references they are tested against.
:func:`segment_mesh_distance` is :func:`rcdpr.constraints.mesh.segment_mesh_distance`.
"""

from __future__ import annotations

from typing import Optional

import numpy as np
from numpy.typing import ArrayLike

from rcdpr.constraints import mesh as _mesh
from rcdpr.constraints.mesh import segment_mesh_distance
from rcdpr.constraints.validation import points as _points
from rcdpr.constraints.validation import segments as _segments
from rcdpr.errors import ProblemError

_PARALLEL = 1e-14  # sin^2 of the angle below which the interior critical point is not used


# ----------------------------------------------------------------------------- validation
def _objects(name, arrays, trailings):
    """Validate the arrays of n objects: each of shape (n, *trailing), same n."""
    out = []
    n = None
    for (field, a), trailing in zip(arrays, trailings):
        a = np.asarray(a, dtype=float)
        if a.ndim != 1 + len(trailing) or a.shape[1:] != tuple(trailing):
            raise ProblemError(f"{name}.{field}", f"expected shape (n, {', '.join(map(str, trailing))})"
                               .replace(", )", ",)") + f", got {a.shape}")
        if n is None:
            n = a.shape[0]
        elif a.shape[0] != n:
            raise ProblemError(f"{name}.{field}", f"expected {n} rows like the other arrays, got {a.shape[0]}")
        if not np.all(np.isfinite(a)):
            raise ProblemError(f"{name}.{field}", "contains NaN or inf")
        out.append(a)
    return out


def _radius(name, r):
    if np.any(r < 0):
        raise ProblemError(name, "radii must be >= 0 [m]")


# ----------------------------------------------------------------------------- distances
def point_segment_distance(x: ArrayLike, p0: ArrayLike, p1: ArrayLike) -> np.ndarray:
    """Distance from points to segments (zero-length segments allowed).

    Parameters
    ----------
    x, p0, p1 : array_like, shape (..., 3)
        Points and segment end points [m]; broadcast together.

    Returns
    -------
    d : ndarray, shape (...,)
        Euclidean distance [m].
    """
    x = _points("x", x)
    p0, p1 = _segments(p0, p1)
    return _point_segment(x, p0, p1)


def _point_segment(x, p0, p1):
    d = p1 - p0
    a = np.sum(d * d, -1)
    w = x - p0
    s = np.clip(np.sum(w * d, -1) / np.where(a > 0, a, 1.0), 0.0, 1.0)
    return np.linalg.norm(w - s[..., None] * d, axis=-1)


def segment_distance(p0: ArrayLike, p1: ArrayLike, q0: ArrayLike, q1: ArrayLike) -> np.ndarray:
    """Minimum distance between segments ``[p0, p1]`` and ``[q0, q1]`` (ref. [31], eq. 7).

    The squared distance ``||p0 + s d1 - q0 - t d2||^2`` is a convex quadratic on the square
    ``0 <= s, t <= 1``; its minimum is either the interior critical point (when the segments
    are not parallel and it lies in the square) or on an edge of the square, i.e. one of the
    four end-point-to-segment distances. Taking the minimum of these five candidates is exact
    for parallel and zero-length segments without special cases.

    Parameters
    ----------
    p0, p1, q0, q1 : array_like, shape (..., 3)
        End points [m]; broadcast together.

    Returns
    -------
    d : ndarray, shape (...,)
        Minimum distance [m].
    """
    p0, p1 = _segments(p0, p1)
    q0, q1 = _segments(q0, q1, ("q0", "q1"))
    return _segment_distance(p0, p1, q0, q1)


def _segment_distance(p0, p1, q0, q1):
    d = np.minimum(np.minimum(_point_segment(p0, q0, q1), _point_segment(p1, q0, q1)),
                   np.minimum(_point_segment(q0, p0, p1), _point_segment(q1, p0, p1)))
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a = np.sum(d1 * d1, -1)
    e = np.sum(d2 * d2, -1)
    b = np.sum(d1 * d2, -1)
    c = np.sum(d1 * r, -1)
    f = np.sum(d2 * r, -1)
    denom = a * e - b * b
    ok = denom > _PARALLEL * a * e
    safe = np.where(ok, denom, 1.0)
    s = (b * f - c * e) / safe
    t = (a * f - b * c) / safe
    ok &= (s >= 0) & (s <= 1) & (t >= 0) & (t <= 1)
    interior = np.linalg.norm(r + s[..., None] * d1 - t[..., None] * d2, axis=-1)
    return np.where(ok, np.minimum(d, interior), d)


def cable_cable_distances(exit_points: ArrayLike, platform_points: ArrayLike) -> np.ndarray:
    """Pairwise distances ``d^cc_{i,j}`` between the cables ``A_i -> B_i`` (eq. 7).

    Parameters
    ----------
    exit_points : array_like, shape (..., m, 3)
        Exit points ``A_i`` [m].
    platform_points : array_like, shape (..., m, 3)
        Platform attachment points ``B_i = t + R b_i`` [m].

    Returns
    -------
    d : ndarray, shape (..., m, m)
        Symmetric; ``d[..., i, j]`` is the distance between cables i and j [m], the diagonal is
        ``inf`` (a cable does not interfere with itself).
    """
    A, B = _cables(exit_points, platform_points)
    m = A.shape[-2]
    i, j = np.triu_indices(m, 1)
    pairs = _segment_distance(A[..., i, :], B[..., i, :], A[..., j, :], B[..., j, :])
    d = np.full(A.shape[:-2] + (m, m), np.inf)
    d[..., i, j] = pairs
    d[..., j, i] = pairs
    return d


def _cables(exit_points, platform_points):
    A = _points("exit_points", exit_points, trailing=(3,))
    B = _points("platform_points", platform_points, trailing=(3,))
    if A.ndim < 2:
        raise ProblemError("exit_points", f"expected shape (..., m, 3), got {A.shape}")
    try:
        A, B = np.broadcast_arrays(A, B)
    except ValueError:
        raise ProblemError("platform_points",
                           f"shape {B.shape} does not broadcast with exit_points {A.shape}") from None
    if A.shape[-2] < 2:
        raise ProblemError("exit_points", f"need at least 2 cables, got {A.shape[-2]}")
    return A, B


def cable_cable_min_distance(exit_points: ArrayLike, platform_points: ArrayLike, *,
                             backend: str = "numba", parallel: bool = True) -> np.ndarray:
    """Smallest distance over the ``C(m, 2)`` cable pairs (eq. 7).

    Parameters
    ----------
    exit_points, platform_points : array_like, shape (..., m, 3)
        As in :func:`cable_cable_distances`.
    backend : {"numba", "numpy"}
        Compiled kernel (Lumelsky's clamping scheme) or the numpy reference.
    parallel : bool
        Numba only: spread poses over the numba threads.

    Returns
    -------
    d : ndarray, shape (...,)
        ``min_{i<j} d^cc_{i,j}`` [m].
    """
    if backend == "numpy":
        d = cable_cable_distances(exit_points, platform_points)
        return d.min(axis=(-1, -2))
    if backend != "numba":
        raise ProblemError("backend", f"expected 'numba' or 'numpy', got {backend!r}")
    from rcdpr.constraints import _collision_kernels as kern

    A, B = _cables(exit_points, platform_points)
    batch, m = A.shape[:-2], A.shape[-2]
    A = np.ascontiguousarray(A.reshape(-1, m, 3))
    B = np.ascontiguousarray(B.reshape(-1, m, 3))
    out = np.empty(A.shape[0])
    (kern.cable_cable_min_parallel if parallel else kern.cable_cable_min_serial)(A, B, out)
    return out.reshape(batch)


def _cable_diameter(value) -> float:
    """``phi_c`` [m] as a float; ProblemError naming ``robot.cable_diameter`` unless finite > 0."""
    try:
        d = float(value)
    except (TypeError, ValueError):
        raise ProblemError("robot.cable_diameter", f"must be a number [m], got {value!r}") from None
    if not np.isfinite(d) or d <= 0:
        raise ProblemError("robot.cable_diameter", "must be finite and > 0 [m]")
    return d


def cable_interference(distance: ArrayLike, cable_diameter: float) -> np.ndarray:
    """Interference flag of eq. 7: ``d^cc < phi_c``.

    Parameters
    ----------
    distance : array_like, shape (...,)
        Cable-cable distances [m].
    cable_diameter : float
        ``phi_c`` [m], > 0.

    Returns
    -------
    ndarray of bool, shape (...,)
    """
    return np.asarray(distance, dtype=float) < _cable_diameter(cable_diameter)


def environment_threshold(cable_diameter: float) -> float:
    """The cable-environment collision distance of §3.5.3: the cable radius ``phi_c / 2`` [m]."""
    return 0.5 * _cable_diameter(cable_diameter)


def environment_collision(distance: ArrayLike, cable_diameter: float) -> np.ndarray:
    """Collision flag of §3.5.3: cable-environment distance below the cable radius.

    Parameters
    ----------
    distance : array_like, shape (...,)
        Cable-object distances [m] (0 when touching).
    cable_diameter : float
        ``phi_c`` [m], > 0.

    Returns
    -------
    ndarray of bool, shape (...,)
    """
    return np.asarray(distance, dtype=float) < environment_threshold(cable_diameter)


def segment_sphere_distance(p0: ArrayLike, p1: ArrayLike, centers: ArrayLike, radii: ArrayLike) -> np.ndarray:
    """Distance from segments to solid spheres (0 when touching or inside).

    Parameters
    ----------
    p0, p1 : array_like, shape (..., 3)
        Segment end points [m].
    centers : array_like, shape (n, 3)
    radii : array_like, shape (n,)
        Sphere centres and radii [m].

    Returns
    -------
    d : ndarray, shape (..., n)
    """
    p0, p1 = _segments(p0, p1)
    c, r = _objects("spheres", [("center", centers), ("radius", radii)], [(3,), ()])
    _radius("spheres.radius", r)
    d = _point_segment(c, p0[..., None, :], p1[..., None, :]) - r
    return np.maximum(d, 0.0)


def segment_capsule_distance(p0: ArrayLike, p1: ArrayLike, c0: ArrayLike, c1: ArrayLike,
                             radii: ArrayLike) -> np.ndarray:
    """Distance from segments to capsules (segment-segment distance minus radius, >= 0).

    Parameters
    ----------
    p0, p1 : array_like, shape (..., 3)
        Segment end points [m].
    c0, c1 : array_like, shape (n, 3)
        Capsule axis end points [m].
    radii : array_like, shape (n,)
        Capsule radii [m].

    Returns
    -------
    d : ndarray, shape (..., n)
    """
    p0, p1 = _segments(p0, p1)
    c0, c1, r = _objects("capsules", [("p0", c0), ("p1", c1), ("radius", radii)], [(3,), (3,), ()])
    _radius("capsules.radius", r)
    d = _segment_distance(p0[..., None, :], p1[..., None, :], c0, c1) - r
    return np.maximum(d, 0.0)


def segments_capsules_min_distance(p0: ArrayLike, p1: ArrayLike, c0: ArrayLike, c1: ArrayLike,
                                   radii: ArrayLike, *, backend: str = "numba",
                                   parallel: bool = True) -> np.ndarray:
    """Smallest segment-capsule distance over all capsules, per segment.

    Parameters
    ----------
    p0, p1 : array_like, shape (..., 3)
    c0, c1, radii : as in :func:`segment_capsule_distance`
    backend : {"numba", "numpy"}
    parallel : bool

    Returns
    -------
    d : ndarray, shape (...,)
        ``inf`` when there is no capsule.
    """
    if backend == "numpy":
        d = segment_capsule_distance(p0, p1, c0, c1, radii)
        return d.min(axis=-1, initial=np.inf)
    if backend != "numba":
        raise ProblemError("backend", f"expected 'numba' or 'numpy', got {backend!r}")
    from rcdpr.constraints import _collision_kernels as kern

    p0, p1 = _segments(p0, p1)
    c0, c1, r = _objects("capsules", [("p0", c0), ("p1", c1), ("radius", radii)], [(3,), (3,), ()])
    _radius("capsules.radius", r)
    batch = p0.shape[:-1]
    out = np.empty(int(np.prod(batch, dtype=np.int64)))
    fn = kern.segments_capsules_min_parallel if parallel else kern.segments_capsules_min_serial
    fn(np.ascontiguousarray(p0.reshape(-1, 3)), np.ascontiguousarray(p1.reshape(-1, 3)),
       np.ascontiguousarray(c0), np.ascontiguousarray(c1), np.ascontiguousarray(r), out)
    return out.reshape(batch)


def _point_cylinder(x, c0, axis, height, radius):
    """Distance from points (..., 3) to solid cylinders (base c0, unit axis, height, radius)."""
    w = x - c0
    h = np.sum(w * axis, -1)
    rho = np.linalg.norm(w - h[..., None] * axis, axis=-1)
    dh = np.maximum(np.maximum(-h, h - height), 0.0)
    dr = np.maximum(rho - radius, 0.0)
    return np.hypot(dh, dr)


_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


def segment_cylinder_distance(p0: ArrayLike, p1: ArrayLike, c0: ArrayLike, c1: ArrayLike,
                              radii: ArrayLike, *, iterations: int = 64) -> np.ndarray:
    """Distance from segments to solid finite cylinders (0 when touching or crossing).

    Exact up to the tolerance of a 1-D search: the distance to a convex set is a convex
    function of the point, so ``f(s) = dist(p0 + s (p1 - p0), cylinder)`` is convex on
    ``[0, 1]``; golden-section search brackets its minimum to ``0.618^iterations`` in ``s``
    (``iterations = 64``: ~4e-14), hence a distance error below ``||p1 - p0|| * 4e-14``.
    ``f`` itself is closed form (axial and radial excess of the point).

    Parameters
    ----------
    p0, p1 : array_like, shape (..., 3)
        Segment end points [m].
    c0, c1 : array_like, shape (n, 3)
        Centres of the two end discs [m] (distinct).
    radii : array_like, shape (n,)
        Cylinder radii [m].
    iterations : int
        Golden-section steps.

    Returns
    -------
    d : ndarray, shape (..., n)
    """
    p0, p1 = _segments(p0, p1)
    c0, c1, r = _objects("cylinders", [("p0", c0), ("p1", c1), ("radius", radii)], [(3,), (3,), ()])
    _radius("cylinders.radius", r)
    height = np.linalg.norm(c1 - c0, axis=-1)
    if np.any(height <= 0):
        raise ProblemError("cylinders.p1", "cylinder end points must be distinct")
    axis = (c1 - c0) / height[:, None]
    P0, D = p0[..., None, :], (p1 - p0)[..., None, :]
    shape = np.broadcast_shapes(p0.shape[:-1] + (1,), r.shape)

    def f(s):
        return _point_cylinder(P0 + s[..., None] * D, c0, axis, height, r)

    lo, hi = np.zeros(shape), np.ones(shape)
    x1, x2 = hi - _GOLDEN * (hi - lo), lo + _GOLDEN * (hi - lo)
    f1, f2 = f(x1), f(x2)
    best = np.minimum(np.minimum(f(lo), f(hi)), np.minimum(f1, f2))
    for _ in range(iterations):
        left = f1 <= f2  # minimum in [lo, x2]
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        nx1, nx2 = np.where(left, hi - _GOLDEN * (hi - lo), x2), np.where(left, x1, lo + _GOLDEN * (hi - lo))
        fnew = f(np.where(left, nx1, nx2))
        f1, f2 = np.where(left, fnew, f2), np.where(left, f1, fnew)
        x1, x2 = nx1, nx2
        best = np.minimum(best, fnew)
    return best


# the 12 edges of the box [-1, 1]^3 as (start, end) corner sign vectors
_BOX_EDGES = np.array([[[sa if k == ax else s1 if k == (ax + 1) % 3 else s2 for k in range(3)]
                        for sa in (-1.0, 1.0)]
                       for ax in range(3) for s1 in (-1.0, 1.0) for s2 in (-1.0, 1.0)])


def segment_box_distance(p0: ArrayLike, p1: ArrayLike, centers: ArrayLike, rotations: ArrayLike,
                         half_extents: ArrayLike) -> np.ndarray:
    """Distance from segments to solid oriented boxes (0 when touching or crossing).

    In the box frame (``x_local = R^T (x - center)``): if the segment meets the box (slab
    clipping, Liang-Barsky), the distance is 0. Otherwise the closest pair (x*, y*) has x* on
    the segment and y* on the box surface. If x* is an end point, the end-point-to-box distance
    finds it. If x* is interior to the segment and y* lies on an edge (or vertex), the
    segment-to-edge distance finds it. If x* is interior and y* is interior to a face, the
    distance to that face's plane is a linear function along the segment with an interior
    minimum, hence constant: the segment is parallel to the face, and sliding x* along it keeps
    the distance until an end point or the projection of an edge is reached, so one of the two
    previous candidates attains the same distance. The minimum over the 2 end points and the
    12 edges is therefore exact.

    Parameters
    ----------
    p0, p1 : array_like, shape (..., 3)
        Segment end points [m].
    centers : array_like, shape (n, 3)
    rotations : array_like, shape (n, 3, 3)
        Box orientation (columns: box axes in the world frame), orthonormal.
    half_extents : array_like, shape (n, 3)
        Half side lengths [m], >= 0.

    Returns
    -------
    d : ndarray, shape (..., n)
    """
    p0, p1 = _segments(p0, p1)
    c, R, h = _objects("boxes", [("center", centers), ("rotation", rotations), ("half_extents", half_extents)],
                       [(3,), (3, 3), (3,)])
    if np.any(h < 0):
        raise ProblemError("boxes.half_extents", "half extents must be >= 0 [m]")
    if not np.allclose(np.einsum("nji,njk->nik", R, R), np.eye(3), atol=1e-9):
        raise ProblemError("boxes.rotation", "rotation matrices must be orthonormal")
    q0 = np.einsum("nji,...nj->...ni", R, p0[..., None, :] - c)  # (..., n, 3)
    q1 = np.einsum("nji,...nj->...ni", R, p1[..., None, :] - c)
    # slab clipping of the parametric segment q0 + s (q1 - q0), s in [0, 1]
    d = q1 - q0
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        ta = (-h - q0) * inv
        tb = (h - q0) * inv
    flat = d == 0.0
    inside_flat = np.abs(q0) <= h
    tmin = np.where(flat, np.where(inside_flat, -np.inf, np.inf), np.minimum(ta, tb))
    tmax = np.where(flat, np.where(inside_flat, np.inf, -np.inf), np.maximum(ta, tb))
    s_in = np.maximum(tmin.max(-1), 0.0)
    s_out = np.minimum(tmax.min(-1), 1.0)
    hit = s_in <= s_out

    def point_box(q):
        return np.linalg.norm(np.maximum(np.abs(q) - h, 0.0), axis=-1)

    dist = np.minimum(point_box(q0), point_box(q1))
    edges = _BOX_EDGES[None] * h[:, None, None, :]  # (n, 12, 2, 3)
    de = _segment_distance(q0[..., None, :], q1[..., None, :], edges[:, :, 0], edges[:, :, 1])
    dist = np.minimum(dist, de.min(-1))
    return np.where(hit, 0.0, dist)


def environment_min_distance(p0: ArrayLike, p1: ArrayLike, env, *,
                             decide_below: Optional[float] = None) -> np.ndarray:
    """Smallest distance from each segment (cable) to any environment object (§3.5.3).

    Primitives (capsules, spheres, cylinders, boxes) are exact. Meshes are exact (per-segment
    fcl, :func:`segment_mesh_distance`) unless ``decide_below`` is given: then only the side of
    that threshold is exact (:func:`rcdpr.constraints.mesh.segment_mesh_decided`), i.e.
    ``(d < decide_below)`` is the exact decision while ``d`` itself may be a bound -- all the
    feasibility map needs, at a fraction of the cost.

    Parameters
    ----------
    p0, p1 : array_like, shape (..., 3)
        Segment end points, e.g. exit points ``A_i`` and platform points ``B_i`` with a cable
        axis in ``...`` [m].
    env : object
        Anything with the methods ``capsules() -> (p0, p1, radius)``, ``spheres() -> (center,
        radius)``, ``cylinders() -> (p0, p1, radius)``, ``boxes() -> (center, rotation,
        half_extents)`` and ``meshes() -> list[trimesh.Trimesh]`` in the world frame
        (:class:`rcdpr.model.Environment`).
    decide_below : float, optional
        Collision threshold [m] (:func:`environment_threshold`) for the fast mesh decision.

    Returns
    -------
    d : ndarray, shape (...,)
        Smallest distance [m], 0 when touching, ``inf`` for an empty environment.
    """
    p0, p1 = _segments(p0, p1)
    for name in ("capsules", "spheres", "cylinders", "boxes", "meshes"):
        if not callable(getattr(env, name, None)):
            raise ProblemError("environment", f"object has no method {name}()")
    d = np.full(p0.shape[:-1], np.inf)
    parts = [
        (env.capsules(), lambda a: segments_capsules_min_distance(p0, p1, *a)),
        (env.spheres(), lambda a: segment_sphere_distance(p0, p1, *a).min(-1, initial=np.inf)),
        (env.cylinders(), lambda a: segment_cylinder_distance(p0, p1, *a).min(-1, initial=np.inf)),
        (env.boxes(), lambda a: segment_box_distance(p0, p1, *a).min(-1, initial=np.inf)),
    ]
    for arrays, fn in parts:
        if len(arrays[0]) > 0:
            d = np.minimum(d, fn(arrays))
    meshes = list(env.meshes())
    if meshes:
        if decide_below is None:
            d = np.minimum(d, segment_mesh_distance(p0, p1, meshes).min(-1))
        else:
            d = np.minimum(d, _mesh.segment_mesh_decided(p0, p1, meshes, decide_below).min(-1))
    return d
