"""Cable-mesh distances: exact per segment (python-fcl), and decided against a threshold fast.

The feasibility map only needs, per cable segment, whether its distance to the environment is
below the collision threshold ``phi_c / 2`` (§3.5.3, :func:`rcdpr.constraints.collision.
environment_collision`); the distance itself is not stored. For a CAD mesh of 10^4-10^6
triangles the exact per-segment fcl query (:func:`segment_mesh_distance`, one Python call per
segment and mesh, ~100 us at 40,960 triangles) dominates the map (44 s of 50 s on
the outer case). :func:`segment_mesh_decided` gives the same decision at a fraction of the cost:

1. **Index, once per mesh** (:func:`mesh_index`): the world-frame triangles, a median-split
   AABB tree (:func:`rcdpr.constraints._mesh_kernels.build_tree`) and the mesh's bodies
   (:mod:`rcdpr.model.mesh_bodies`), cached under the SHA-256 of the vertex and face bytes
   (least recently used out beyond :data:`CACHE_SIZE` meshes or :data:`CACHE_BYTES`). The
   map key covers the mesh file's digest, scale and pose, hence these bytes: a cached index is
   never stale for a map.
2. **Fans** (per distinct exit point): consecutive segments sharing their start point ``a``
   (one exit point to consecutive path points, at most :data:`FAN_SIZE`) form a fan. With
   ``c`` the mean of the fan's end points and ``rho`` their largest distance to ``c``, every
   segment ``a -> b`` of the fan lies within ``rho`` of ``a -> c`` (the points
   ``a + s (b - a)`` and ``a + s (c - a)`` are ``s |b - c| <= rho`` apart). A tree node whose
   box, grown by ``threshold + tol + rho`` in every axis, does not meet ``a -> c`` is therefore
   farther than ``threshold + tol`` from every segment of the fan (a grown box contains the
   Minkowski sum of the box and the ball). The tree is traversed once per fan, from the root
   (the per-object bound) down to the leaves.
3. **Per segment**, only the surviving leaves whose box grown by ``threshold + tol`` meets the
   segment are examined, and in them the triangles whose own box, grown alike, meets it, with
   the exact segment-triangle distance
   (:func:`rcdpr.constraints._mesh_kernels.seg_tri_dist`), stopping at the first triangle
   closer than ``threshold - tol``. The segment is decided *hit* (a triangle is closer than
   ``threshold - tol``), *free* (every triangle is at least ``threshold + tol`` away) or falls
   in the *band* in between.
4. **Only band segments get the fcl distance**, through the very function of
   :func:`segment_mesh_distance` (:func:`_fcl_distances`), so their value is the reference's
   to the bit. fcl sees the segment's patch (the triangles within its exact distance + ``tol``)
   as a BVH of its own, never the whole mesh: its BVH of a 5 M-triangle mesh takes > 2 GB.
5. **Inside**: a segment whose start point is inside a closed body of the mesh
   (:mod:`rcdpr.model.mesh_bodies`: ``|winding number| > 1/2`` of that body) counts as
   colliding (distance 0), in both functions; it is computed once per distinct start point
   inside the mesh's bounding box
   (:func:`rcdpr.model._winding_kernel.inside_bodies_parallel`).

Why this gives the reference's decision exactly: where the exact distance is below
``threshold - tol`` or at least ``threshold + tol``, fcl's distance is on the same side of
``threshold`` as long as fcl's error is below ``tol``. fcl computes the distance of a radius-0
capsule (a segment) to the triangles with an iterative solver (GJK, libccd) that stops on a
tolerance, so its error is bounded by measurement, not by proof: below 2e-15 m against the
exact kernel (tests/test_mesh.py: random segment-triangle pairs, and segments ending near the
40,960-triangle structure). :data:`BAND_TOL` = 1e-5 m leaves ten orders of magnitude; a wider
band only costs fcl calls (on the outer map there are none). Method and measurements:
docs/collision.md.
"""

from __future__ import annotations

import collections
import hashlib
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from rcdpr.constraints.validation import segments as _segments
from rcdpr.errors import ProblemError
from rcdpr.model._mesh_tree import LEAF_SIZE  # triangles per tree leaf

__all__ = ["MeshIndex", "mesh_index", "segment_mesh_distance", "segment_mesh_decided",
           "capsules_mesh", "BAND_TOL", "FAN_SIZE", "LEAF_SIZE"]

#: Half-width of the band around the threshold where fcl decides [m] (module docstring).
BAND_TOL = 1e-5
#: Segments per fan (consecutive path points from one exit point). On the outer case with the
#: 40,960-triangle structure 4, 8, 16, 32 and 64 took the same time within the noise of the
#: shared machine (0.16-0.18 s per cable); 16 keeps the fan bound (rho) small on coarse paths.
FAN_SIZE = 16
#: Meshes kept in the index cache (one per distinct mesh content), least recently used first out.
CACHE_SIZE = 8
#: ... and at most this many bytes of indexed arrays in it (a 10^6-triangle index is ~180 MB).
#: The newest index always stays.
CACHE_BYTES = 1 << 30
#: Most triangles handed to fcl for one segment (:func:`_fcl_distances`).
PATCH_MAX = 100_000
#: First bound of the exact nearest-triangle search [m] (:meth:`MeshIndex.nearest`; x8 each try).
NEAREST_PAD = 1e-3


@dataclass
class MeshIndex:
    """A triangle mesh prepared for segment queries (built once, :func:`mesh_index`).

    Attributes
    ----------
    digest : str
        SHA-256 of the vertex (float64) and face (int64) bytes.
    vertices : float (n, 3); faces : int (t, 3)
        World frame [m].
    triangles : float (t, 3, 3)
    bodies : rcdpr.model.mesh_bodies.Bodies
        The mesh's bodies and which are closed (a segment starting inside one counts as
        colliding).
    boxes : tuple
        ``(lo, hi)``, float (t, 3): bounds of each triangle [m].
    tree : tuple
        ``(lo, hi, left, right, start, count, order)`` of :func:`_mesh_kernels.build_tree`.
    """

    digest: str
    vertices: np.ndarray
    faces: np.ndarray
    triangles: np.ndarray
    bodies: Any
    boxes: tuple
    tree: tuple

    @property
    def nbytes(self) -> int:
        """Bytes of the arrays (vertices, faces, triangles, bodies, tree)."""
        return int(self.vertices.nbytes + self.faces.nbytes + self.triangles.nbytes
                   + self.bodies.label.nbytes + sum(a.nbytes for a in self.boxes + self.tree))

    @property
    def closed(self) -> bool:
        """Every body of the mesh is closed."""
        return bool(self.bodies.closed.all())

    def inside(self, points: np.ndarray) -> np.ndarray:
        """Whether points (k, 3) are inside a closed body of the mesh
        (:func:`rcdpr.model.environment.inside_closed_bodies`).

        Computed once per distinct point, and only for points in the mesh's bounding box (the
        winding number of a closed surface is 0 outside it).
        """
        out = np.zeros(len(points), dtype=bool)
        if not self.bodies.closed.any() or len(points) == 0:
            return out
        from rcdpr.model.environment import inside_closed_bodies

        lo, hi = self.tree[0][0], self.tree[1][0]
        boxed = np.flatnonzero(np.all((points >= lo) & (points <= hi), axis=1))
        if boxed.size:
            uniq, inv = np.unique(points[boxed], axis=0, return_inverse=True)
            w = inside_closed_bodies(uniq, self.triangles, self.bodies, parallel=True,
                                     tree=lambda: self.tree)
            out[boxed] = w[inv.reshape(-1)]
        return out

    def nearest(self, P0: np.ndarray, P1: np.ndarray) -> np.ndarray:
        """Exact distance (n,) of segments ``P0 -> P1`` (n, 3) to the nearest triangle [m]."""
        from rcdpr.constraints import _mesh_kernels as kern

        out = np.empty(len(P0))
        kern.nearest_many(np.ascontiguousarray(P0), np.ascontiguousarray(P1), NEAREST_PAD,
                          self.triangles, *self.boxes, *self.tree[:3], *self.tree[4:], out)
        return out


_cache: "collections.OrderedDict[str, MeshIndex]" = collections.OrderedDict()
_cache_lock = threading.Lock()


def mesh_index(mesh, where: str = "meshes[0]") -> MeshIndex:
    """The (cached) :class:`MeshIndex` of a ``trimesh.Trimesh`` in the world frame.

    Raises
    ------
    ProblemError
        Naming ``where`` if the object is not a triangle mesh or has non-finite vertices.
    """
    v = np.asarray(getattr(mesh, "vertices", None), dtype=float)
    f = np.asarray(getattr(mesh, "faces", None))
    if v.ndim != 2 or v.shape[1:] != (3,) or f.ndim != 2 or f.shape[1:] != (3,) or len(f) == 0:
        raise ProblemError(where, "expected a trimesh.Trimesh with vertices (n, 3) and faces (t, 3)")
    if not np.all(np.isfinite(v)):
        raise ProblemError(f"{where}.vertices", "contains NaN or inf")
    v = np.ascontiguousarray(v)
    f = np.ascontiguousarray(f, dtype=np.int64)
    if f.min() < 0 or f.max() >= len(v):
        raise ProblemError(f"{where}.faces", f"vertex indices must be in [0, {len(v) - 1}]")
    h = hashlib.sha256(v.tobytes())
    h.update(f.tobytes())
    digest = h.hexdigest()
    with _cache_lock:
        hit = _cache.get(digest)
        if hit is not None:
            _cache.move_to_end(digest)
            return hit
    from rcdpr.constraints import _mesh_kernels as kern
    from rcdpr.model.mesh_bodies import BODIES_KEY, mesh_bodies

    bodies = (getattr(mesh, "metadata", None) or {}).get(BODIES_KEY)
    if bodies is None or len(bodies.label) != len(f):
        bodies = mesh_bodies(f, len(v))
    tri = np.ascontiguousarray(v[f])
    boxes = (np.ascontiguousarray(tri.min(axis=1)), np.ascontiguousarray(tri.max(axis=1)))
    index = MeshIndex(digest=digest, vertices=v, faces=f, triangles=tri, bodies=bodies,
                      boxes=boxes, tree=kern.build_tree(tri, LEAF_SIZE))
    with _cache_lock:
        _cache[digest] = index
        while len(_cache) > 1 and (len(_cache) > CACHE_SIZE
                                   or sum(i.nbytes for i in _cache.values()) > CACHE_BYTES):
            _cache.popitem(last=False)
    return index


def _rotation_z_to(z):
    """A rotation matrix whose third column is the unit vector z."""
    a = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(a, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _fcl_distances(index: MeshIndex, P0: np.ndarray, P1: np.ndarray, exact: np.ndarray) -> np.ndarray:
    """The fcl distance of each segment (an fcl capsule of radius 0) to the mesh; 0 when colliding.

    fcl sees only the **patch** of the segment: the triangles whose exact distance is below
    ``exact + BAND_TOL`` (``exact`` the segment's exact distance to the mesh), as an OBB-RSS
    ``BVHModel`` of their own. fcl's distance to a mesh is the minimum of its per-triangle
    distances, and the triangle where fcl finds it is within ``exact + 2 err`` (err < 2e-15 m)
    of the segment, so it is in the patch: the value is the one of fcl on the whole mesh, to
    the bit (tests/test_mesh.py), without the whole mesh's BVH (~2 GB at 5 M triangles, where
    fcl aborts with ``std::bad_alloc``). A patch of more than :data:`PATCH_MAX` triangles (a
    segment nearly equidistant to a large part of the mesh) gets the exact distance instead.
    """
    import fcl

    from rcdpr.constraints import _mesh_kernels as kern

    req = fcl.DistanceRequest()
    out = np.empty(len(P0))
    buf = np.empty(PATCH_MAX, dtype=np.int64)
    tri = index.triangles
    for i in range(len(P0)):
        a, b = P0[i], P1[i]
        n = kern.collect_near(a[0], a[1], a[2], b[0], b[1], b[2], float(exact[i]) + BAND_TOL, tri,
                              *index.boxes, *index.tree[:3], *index.tree[4:], buf)
        if n <= 0:              # too many triangles (or none: cannot happen within exact + tol)
            out[i] = exact[i]
            continue
        patch = np.ascontiguousarray(tri[buf[:n]].reshape(-1, 3))
        bvh = fcl.BVHModel()
        bvh.beginModel(3 * n, n)
        bvh.addSubModel(patch, np.arange(3 * n, dtype=np.int32).reshape(-1, 3))
        bvh.endModel()
        seg = b - a
        L = float(np.linalg.norm(seg))
        rot = _rotation_z_to(seg / L) if L > 0 else np.eye(3)
        cap = fcl.CollisionObject(fcl.Capsule(0.0, L), fcl.Transform(rot, 0.5 * (a + b)))
        d = fcl.distance(fcl.CollisionObject(bvh, fcl.Transform()), cap, req, fcl.DistanceResult())
        out[i] = 0.0 if d <= 0.0 else d
    return out


def segment_mesh_distance(p0, p1, meshes) -> np.ndarray:
    """Distance from segments to triangle meshes with python-fcl (0 when colliding).

    Each segment is an fcl capsule of radius 0, measured against the OBB-RSS ``BVHModel`` of
    its patch of the mesh (:func:`_fcl_distances`: the value of fcl on the whole mesh); a
    segment that starts inside a closed body (:mod:`rcdpr.model.mesh_bodies`) counts as
    colliding too.
    fcl has no batched query, so this loops in Python over segments x meshes (~10-100 us per
    pair): the exact reference, for a few segments; the map uses :func:`segment_mesh_decided`.

    Parameters
    ----------
    p0, p1 : array_like, shape (..., 3)
        Segment end points [m].
    meshes : sequence of trimesh.Trimesh
        In the world frame.

    Returns
    -------
    d : ndarray, shape (..., n_meshes)
    """
    p0, p1 = _segments(p0, p1)
    batch = p0.shape[:-1]
    P0, P1 = p0.reshape(-1, 3), p1.reshape(-1, 3)
    out = np.empty((P0.shape[0], len(meshes)))
    for j, mesh in enumerate(meshes):
        index = mesh_index(mesh, f"meshes[{j}]")
        inside = index.inside(P0)
        out[:, j] = 0.0
        if not inside.all():
            rest = np.flatnonzero(~inside)
            out[rest, j] = _fcl_distances(index, P0[rest], P1[rest],
                                          index.nearest(P0[rest], P1[rest]))
    return out.reshape(batch + (len(meshes),))


def _fans(P0: np.ndarray, size: int) -> np.ndarray:
    """Start offsets (n_fans + 1,) of runs of equal consecutive ``P0`` rows, cut to ``size``."""
    n = len(P0)
    if n == 0:
        return np.zeros(1, dtype=np.int64)
    new_run = np.ones(n, dtype=bool)
    new_run[1:] = np.any(P0[1:] != P0[:-1], axis=1)
    run_start = np.maximum.accumulate(np.where(new_run, np.arange(n), 0))
    cut = new_run | ((np.arange(n) - run_start) % size == 0)
    return np.append(np.flatnonzero(cut), n).astype(np.int64)


def segment_mesh_decided(p0, p1, meshes, threshold: float, *, tol: float = BAND_TOL,
                         fan_size: int = FAN_SIZE, stats: dict | None = None) -> np.ndarray:
    """Per segment and mesh, a value on the same side of ``threshold`` as the exact distance.

    ``(segment_mesh_decided(p0, p1, meshes, t) < t) == (segment_mesh_distance(p0, p1, meshes)
    < t)`` element by element (module docstring: fans, tree, exact kernel, fcl in the band).

    Parameters
    ----------
    p0, p1 : array_like, shape (..., 3)
        Segment end points [m]. Fans are runs of consecutive segments (in C order) with the
        same ``p0``: put the path points on the last axis, e.g. ``(n_exits, n_points, 3)``.
    meshes : sequence of trimesh.Trimesh
        In the world frame.
    threshold : float
        Decision threshold [m], > 0 (the cable radius).
    tol : float
        Half-width of the band decided by fcl [m] (:data:`BAND_TOL`).
    fan_size : int
    stats : dict, optional
        Filled with the counts ``segments``, ``hit``, ``free``, ``band`` (summed over meshes).

    Returns
    -------
    d : ndarray, shape (..., n_meshes)
        The exact fcl distance in the band; below it an exact distance to one triangle (< t),
        above it ``t + tol`` (a lower bound); 0 for a segment starting inside a closed body.
    """
    from rcdpr.constraints import _mesh_kernels as kern
    threshold = float(threshold)
    if not np.isfinite(threshold) or threshold <= 0:
        raise ProblemError("threshold", f"must be finite and > 0 [m], got {threshold!r}")
    if not (np.isfinite(tol) and 0 < tol < threshold):
        raise ProblemError("tol", f"must be in (0, threshold) [m], got {tol!r}")
    p0, p1 = _segments(p0, p1)
    batch = p0.shape[:-1]
    P0 = np.ascontiguousarray(p0.reshape(-1, 3))
    P1 = np.ascontiguousarray(p1.reshape(-1, 3))
    fans = _fans(P0, max(1, int(fan_size)))
    out = np.empty((P0.shape[0], len(meshes)))
    counts = dict(segments=P0.shape[0] * len(meshes), hit=0, free=0, band=0)
    for j, mesh in enumerate(meshes):
        index = mesh_index(mesh, f"meshes[{j}]")
        state = np.empty(P0.shape[0], dtype=np.int8)
        value = np.empty(P0.shape[0])
        kern.decide_fans(P0, P1, fans, threshold - tol, threshold + tol, index.triangles,
                         *index.boxes, *index.tree, state, value)
        inside = index.inside(P0)
        band = np.flatnonzero((state == kern.BAND) & ~inside)
        value[band] = _fcl_distances(index, P0[band], P1[band], value[band])
        value[inside] = 0.0
        out[:, j] = value
        counts["hit"] += int(np.sum((state == kern.HIT) | inside))
        counts["band"] += int(band.size)
        counts["free"] += int(np.sum((state == kern.FREE) & ~inside))
    if stats is not None:
        stats.update(counts)
    return out.reshape(batch + (len(meshes),))


def capsules_mesh(p0, p1, radius, sections: int = 32):
    """Capsules triangulated as one mesh (each ``trimesh.creation.capsule`` with
    ``count = [sections, sections]``: 2 sections^2 triangles, inscribed in the capsule).

    Turns the primitive environment of a problem into the CAD-like mesh of the same obstacles
    (the bundled structure's 20 capsules at 32 sections are 40,960 triangles).

    Parameters
    ----------
    p0, p1 : array_like (n, 3)
        Capsule axis end points [m] (distinct).
    radius : array_like (n,)
        [m], > 0.
    sections : int

    Returns
    -------
    trimesh.Trimesh
    """
    import trimesh
    from trimesh.geometry import align_vectors

    p0, p1 = np.asarray(p0, float).reshape(-1, 3), np.asarray(p1, float).reshape(-1, 3)
    radius = np.broadcast_to(np.asarray(radius, float), p0.shape[:1])
    parts = []
    for a, b, r in zip(p0, p1, radius):
        length = float(np.linalg.norm(b - a))
        if not length > 0 or not r > 0:
            raise ProblemError("capsules", "capsules need distinct end points and a radius > 0")
        c = trimesh.creation.capsule(height=length, radius=float(r), count=[sections, sections])
        T = align_vectors([0.0, 0.0, 1.0], (b - a) / length)
        T[:3, 3] = 0.5 * (a + b)
        c.apply_transform(T)
        parts.append(c)
    return trimesh.util.concatenate(parts)
