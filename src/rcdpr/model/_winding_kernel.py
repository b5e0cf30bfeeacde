"""Compiled kernel: generalized winding number of points w.r.t. a triangle mesh.

Hand-written because the inside test of points against a user's STL obstacle visits every
(point, triangle) pair: a numpy form needs (points, triangles, 3) temporaries and ~0.8 us per
pair (~40 s for 500 path points near a 100,000-triangle mesh, ~53 GB of temporaries for the
outer map's exit points against a 40k-triangle structure); this scalar loop needs none (~50 ns
per pair here, one atan2 each). The formula is :func:`_winding` (Van Oosterom & Strackee's
solid angle of each triangle; Jacobson et al. 2013), used by two pairs of entry points:

* :func:`winding_numbers`: serial, the winding number itself
  (:func:`rcdpr.model.environment.winding_number`).
* :func:`winding_numbers_parallel`: over the points in numba's thread pool.
* :func:`inside_bodies` / :func:`inside_bodies_parallel`: the inside test of a mesh of several
  bodies (:mod:`rcdpr.model.mesh_bodies`): ``|w| > 1/2`` for one closed body, each body summed
  on its own and only where its bounding box holds the point. Serial for a problem's path
  (:meth:`rcdpr.model.environment.Mesh.contains` runs while a problem is loaded, possibly in a
  service's worker thread next to the map's parallel kernels, and must not enter numba's
  thread pool from there), parallel for the map engine's once-per-map test of the distinct exit points
  (:meth:`rcdpr.constraints.mesh.MeshIndex.inside`).
"""

from __future__ import annotations

import math

from numba import njit, prange


@njit(cache=True, inline="always")
def _winding(px, py, pz, tri):
    """Winding number of the point (px, py, pz) w.r.t. the triangles ``tri`` (t, 3, 3):
    ``sum_t 2 atan2(a . (b x c), |a||b||c| + (a.b)|c| + (b.c)|a| + (c.a)|b|) / (4 pi)`` with
    ``a, b, c`` the vertices relative to the point; 1 inside a closed mesh, 0 outside.
    """
    s = 0.0
    for t in range(tri.shape[0]):
        ax, ay, az = tri[t, 0, 0] - px, tri[t, 0, 1] - py, tri[t, 0, 2] - pz
        bx, by, bz = tri[t, 1, 0] - px, tri[t, 1, 1] - py, tri[t, 1, 2] - pz
        cx, cy, cz = tri[t, 2, 0] - px, tri[t, 2, 1] - py, tri[t, 2, 2] - pz
        la = math.sqrt(ax * ax + ay * ay + az * az)
        lb = math.sqrt(bx * bx + by * by + bz * bz)
        lc = math.sqrt(cx * cx + cy * cy + cz * cz)
        num = ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx)
        den = (la * lb * lc + (ax * bx + ay * by + az * bz) * lc
               + (bx * cx + by * cy + bz * cz) * la + (cx * ax + cy * ay + cz * az) * lb)
        s += math.atan2(num, den)
    return s / (2.0 * math.pi)


@njit(cache=True)
def winding_numbers(x, tri, out):
    """``out[i]`` = winding number of ``x[i]`` (k, 3) w.r.t. the triangles ``tri`` (t, 3, 3)."""
    for i in range(x.shape[0]):
        out[i] = _winding(x[i, 0], x[i, 1], x[i, 2], tri)


@njit(cache=True, parallel=True)
def winding_numbers_parallel(x, tri, out):
    """:func:`winding_numbers` with the points spread over numba's thread pool."""
    for i in prange(x.shape[0]):
        out[i] = _winding(x[i, 0], x[i, 1], x[i, 2], tri)


@njit(cache=True, inline="always")
def _inside_bodies(px, py, pz, tri, start, lo, hi):
    """Whether ``|winding number| > 1/2`` of the point for one of the bodies ``tri[start[b]:
    start[b + 1]]`` whose bounds ``lo[b]``, ``hi[b]`` (inclusive) hold the point.
    """
    for b in range(start.shape[0] - 1):
        if (px < lo[b, 0] or px > hi[b, 0] or py < lo[b, 1] or py > hi[b, 1]
                or pz < lo[b, 2] or pz > hi[b, 2]):
            continue
        if abs(_winding(px, py, pz, tri[start[b]:start[b + 1]])) > 0.5:
            return True
    return False


@njit(cache=True)
def inside_bodies(x, tri, start, lo, hi, out):
    """``out[i]``: ``x[i]`` (k, 3) is inside one of the closed bodies (serial, see above)."""
    for i in range(x.shape[0]):
        out[i] = _inside_bodies(x[i, 0], x[i, 1], x[i, 2], tri, start, lo, hi)


@njit(cache=True, parallel=True)
def inside_bodies_parallel(x, tri, start, lo, hi, out):
    """:func:`inside_bodies` with the points spread over numba's thread pool."""
    for i in prange(x.shape[0]):
        out[i] = _inside_bodies(x[i, 0], x[i, 1], x[i, 2], tri, start, lo, hi)
