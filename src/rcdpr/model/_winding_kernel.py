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

import numpy as np
from numba import njit, prange

from rcdpr.model._mesh_tree import STACK, next_leaf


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


# ----------------------------------------------------------------------------- signed ray crossings
#: Generic ray direction (unit) of :func:`ray_inside`: no symmetry axis of a CAD model.
_RAY = (0.8103846710862706, 0.5117939834004593, 0.2853017906785196)
_EPS_BARY = 1e-9    # barycentric margin: a crossing this close to an edge is ambiguous
_EPS_T = 1e-9       # [m]: a crossing this close to the point (the point on the surface)
_MAX_HIT = 64       # distinct bodies crossed by one ray before giving up


@njit(cache=True)
def _ray_crossings(px, py, pz, tri, lo, hi, left, start, count, order, body, closed, stack, hit_body,
                   hit_sum):
    """Signed crossings of the ray from the point with the closed bodies' triangles.

    Returns the number of bodies crossed (their ids and signed counts in ``hit_body`` /
    ``hit_sum``: +1 leaving through a triangle, -1 entering, i.e. the winding number of a
    closed body), or -1 if a crossing is ambiguous (near an edge, in the triangle's plane, at
    the point) or more than ``_MAX_HIT`` bodies are crossed.
    """
    dx, dy, dz = _RAY
    n = 0
    stack[0] = 0
    sp = 1
    while True:
        node, sp = next_leaf(stack, sp, px, py, pz, dx, dy, dz, math.inf, 0.0, lo, hi, left)
        if node < 0:
            break
        for j in range(start[node], start[node] + count[node]):
            t = order[j]
            b = body[t]
            if not closed[b]:
                continue
            ax, ay, az = tri[t, 0, 0], tri[t, 0, 1], tri[t, 0, 2]
            e1x, e1y, e1z = tri[t, 1, 0] - ax, tri[t, 1, 1] - ay, tri[t, 1, 2] - az
            e2x, e2y, e2z = tri[t, 2, 0] - ax, tri[t, 2, 1] - ay, tri[t, 2, 2] - az
            qx, qy, qz = dy * e2z - dz * e2y, dz * e2x - dx * e2z, dx * e2y - dy * e2x
            det = e1x * qx + e1y * qy + e1z * qz               # = -d . (e1 x e2)
            sx, sy, sz = px - ax, py - ay, pz - az
            nx, ny, nz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
            nn = math.sqrt(nx * nx + ny * ny + nz * nz)
            if abs(det) <= 1e-12 * nn:
                # ray parallel to the triangle: no crossing unless it runs in its plane
                if nn == 0.0 or abs(sx * nx + sy * ny + sz * nz) <= _EPS_T * nn:
                    return -1
                continue
            inv = 1.0 / det
            u = (sx * qx + sy * qy + sz * qz) * inv
            if u < -_EPS_BARY or u > 1.0 + _EPS_BARY:
                continue
            rx, ry, rz = sy * e1z - sz * e1y, sz * e1x - sx * e1z, sx * e1y - sy * e1x
            v = (dx * rx + dy * ry + dz * rz) * inv
            if v < -_EPS_BARY or u + v > 1.0 + _EPS_BARY:
                continue
            s = (e2x * rx + e2y * ry + e2z * rz) * inv        # distance along the ray [m]
            if s < -_EPS_T:
                continue
            if s <= _EPS_T or u < _EPS_BARY or v < _EPS_BARY or u + v > 1.0 - _EPS_BARY:
                return -1
            sign = 1 if det < 0.0 else -1
            k = 0
            while k < n and hit_body[k] != b:
                k += 1
            if k == n:
                if n == _MAX_HIT:
                    return -1
                hit_body[n] = b
                hit_sum[n] = 0
                n += 1
            hit_sum[k] += sign
    return n


@njit(cache=True, inline="always")
def _ray_one(i, x, tri, lo, hi, left, start, count, order, body, closed, out, ambiguous):
    stack = np.empty(STACK, dtype=np.int64)
    hit_body = np.empty(_MAX_HIT, dtype=np.int64)
    hit_sum = np.empty(_MAX_HIT, dtype=np.int64)
    n = _ray_crossings(x[i, 0], x[i, 1], x[i, 2], tri, lo, hi, left, start, count, order, body,
                       closed, stack, hit_body, hit_sum)
    ambiguous[i] = n < 0
    inside = False
    for k in range(max(n, 0)):
        if hit_sum[k] != 0:
            inside = True
    out[i] = inside


@njit(cache=True)
def ray_inside(x, tri, lo, hi, left, start, count, order, body, closed, out, ambiguous):
    """``out[i]``: ``x[i]`` is inside a closed body by the signed crossings of one generic ray
    through the AABB tree (:func:`rcdpr.model._mesh_tree.build_tree`); ``ambiguous[i]`` where
    they cannot tell (the caller decides those by the winding number). Serial.
    """
    for i in range(x.shape[0]):
        _ray_one(i, x, tri, lo, hi, left, start, count, order, body, closed, out, ambiguous)


@njit(cache=True, parallel=True)
def ray_inside_parallel(x, tri, lo, hi, left, start, count, order, body, closed, out, ambiguous):
    """:func:`ray_inside` with the points spread over numba's thread pool."""
    for i in prange(x.shape[0]):
        _ray_one(i, x, tri, lo, hi, left, start, count, order, body, closed, out, ambiguous)
