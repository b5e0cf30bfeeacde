"""Compiled kernels: an AABB tree over a triangle mesh and the cable-mesh threshold decision.

Hand-written because neither python-fcl nor trimesh has a batched segment-mesh distance: fcl
answers one (segment, mesh) pair per Python call (~100 us on a 40,960-triangle mesh), which is
~44 s for the 432,000 (cable, distinct exit point, path point) segments of the outer map.
These kernels decide ``distance < threshold`` for most segments with exact arithmetic (a
bounding-box tree and exact segment-triangle distances) and leave to fcl only the segments
whose distance lies within a tolerance band around the threshold
(:mod:`rcdpr.constraints.mesh`, which states why the decision is the one of fcl).

* :func:`build_tree` (:mod:`rcdpr.model._mesh_tree`): median-split AABB tree (leaves of at most
  ``leaf_size`` triangles).
* :func:`seg_tri_dist`: exact distance between a segment and a triangle: 0 if the segment
  crosses the triangle's interior, else the smallest of the two end-point-to-triangle
  distances (Ericson, *Real-Time Collision Detection* §5.1.5) and the three segment-edge
  distances (:func:`rcdpr.constraints._collision_kernels.seg_seg_dist`). When the closest pair
  has the segment point interior and the triangle point interior to the face, the segment is
  parallel to the face (the distance to the plane is linear along the segment) and sliding
  along it reaches an end point or an edge at the same distance, so these candidates are exact.
* :func:`decide_fans`: for each fan of segments from one point to consecutive end points,
  the tree is traversed once with the fan's bound; if a leaf survives, each segment of the
  fan traverses the tree with its own bound and tests the triangles of the leaves it meets.
* :func:`nearest_many`: the exact distance of segments to the mesh (tree, growing bound).
* :func:`collect_near`: the triangles within a distance of a segment (the patch handed to
  fcl, :mod:`rcdpr.constraints.mesh`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from rcdpr.constraints._collision_kernels import seg_seg_dist
from rcdpr.model._mesh_tree import STACK as _STACK
from rcdpr.model._mesh_tree import build_tree  # noqa: F401  (re-exported: the index builds it)
from rcdpr.model._mesh_tree import line_meets_box, next_leaf

_TINY_AREA = 1e-30  # squared doubled area below which a triangle is degenerate [m^4]

#: Segment states returned by :func:`decide_fans`.
FREE, HIT, BAND = 0, 1, 2

# ----------------------------------------------------------------------------- distances
@njit(cache=True)
def pt_tri_dist(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Distance from a point to a triangle (Ericson §5.1.5; degenerate: to its edges)."""
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    nx, ny, nz = aby * acz - abz * acy, abz * acx - abx * acz, abx * acy - aby * acx
    if nx * nx + ny * ny + nz * nz <= _TINY_AREA:
        return min(min(seg_seg_dist(px, py, pz, px, py, pz, ax, ay, az, bx, by, bz),
                       seg_seg_dist(px, py, pz, px, py, pz, bx, by, bz, cx, cy, cz)),
                   seg_seg_dist(px, py, pz, px, py, pz, cx, cy, cz, ax, ay, az))
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        qx, qy, qz = ax, ay, az
    else:
        bpx, bpy, bpz = px - bx, py - by, pz - bz
        d3 = abx * bpx + aby * bpy + abz * bpz
        d4 = acx * bpx + acy * bpy + acz * bpz
        cpx, cpy, cpz = px - cx, py - cy, pz - cz
        d5 = abx * cpx + aby * cpy + abz * cpz
        d6 = acx * cpx + acy * cpy + acz * cpz
        vc = d1 * d4 - d3 * d2
        vb = d5 * d2 - d1 * d6
        va = d3 * d6 - d5 * d4
        if d3 >= 0.0 and d4 <= d3:
            qx, qy, qz = bx, by, bz
        elif d6 >= 0.0 and d5 <= d6:
            qx, qy, qz = cx, cy, cz
        elif vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
            v = d1 / (d1 - d3)
            qx, qy, qz = ax + v * abx, ay + v * aby, az + v * abz
        elif vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
            w = d2 / (d2 - d6)
            qx, qy, qz = ax + w * acx, ay + w * acy, az + w * acz
        elif va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
            w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
            qx, qy, qz = bx + w * (cx - bx), by + w * (cy - by), bz + w * (cz - bz)
        else:
            den = 1.0 / (va + vb + vc)
            v = vb * den
            w = vc * den
            qx = ax + abx * v + acx * w
            qy = ay + aby * v + acy * w
            qz = az + abz * v + acz * w
    ex, ey, ez = px - qx, py - qy, pz - qz
    return math.sqrt(ex * ex + ey * ey + ez * ez)


@njit(cache=True)
def seg_tri_dist(p0x, p0y, p0z, p1x, p1y, p1z, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Exact distance between the segment [p0, p1] and the triangle abc (module docstring)."""
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    nx, ny, nz = aby * acz - abz * acy, abz * acx - abx * acz, abx * acy - aby * acx
    s0 = nx * (p0x - ax) + ny * (p0y - ay) + nz * (p0z - az)
    s1 = nx * (p1x - ax) + ny * (p1y - ay) + nz * (p1z - az)
    if (s0 < 0.0 < s1) or (s1 < 0.0 < s0):
        # the segment crosses the plane: is the crossing point inside the triangle?
        t = s0 / (s0 - s1)
        xx, xy, xz = p0x + t * (p1x - p0x), p0y + t * (p1y - p0y), p0z + t * (p1z - p0z)
        inside = True
        for e in range(3):
            if e == 0:
                ux, uy, uz, vx, vy, vz = ax, ay, az, bx, by, bz
            elif e == 1:
                ux, uy, uz, vx, vy, vz = bx, by, bz, cx, cy, cz
            else:
                ux, uy, uz, vx, vy, vz = cx, cy, cz, ax, ay, az
            ex, ey, ez = vx - ux, vy - uy, vz - uz
            wx, wy, wz = xx - ux, xy - uy, xz - uz
            cxx, cxy, cxz = ey * wz - ez * wy, ez * wx - ex * wz, ex * wy - ey * wx
            if cxx * nx + cxy * ny + cxz * nz < 0.0:
                inside = False
                break
        if inside:
            return 0.0
    d = min(pt_tri_dist(p0x, p0y, p0z, ax, ay, az, bx, by, bz, cx, cy, cz),
            pt_tri_dist(p1x, p1y, p1z, ax, ay, az, bx, by, bz, cx, cy, cz))
    d = min(d, seg_seg_dist(p0x, p0y, p0z, p1x, p1y, p1z, ax, ay, az, bx, by, bz))
    d = min(d, seg_seg_dist(p0x, p0y, p0z, p1x, p1y, p1z, bx, by, bz, cx, cy, cz))
    return min(d, seg_seg_dist(p0x, p0y, p0z, p1x, p1y, p1z, cx, cy, cz, ax, ay, az))


@njit(cache=True)
def seg_tri_dist_many(P0, P1, tri, out):
    """``out[k] = seg_tri_dist(P0[k], P1[k], tri[k])`` (for the tests)."""
    for k in range(P0.shape[0]):
        out[k] = seg_tri_dist(P0[k, 0], P0[k, 1], P0[k, 2], P1[k, 0], P1[k, 1], P1[k, 2],
                              tri[k, 0, 0], tri[k, 0, 1], tri[k, 0, 2], tri[k, 1, 0], tri[k, 1, 1],
                              tri[k, 1, 2], tri[k, 2, 0], tri[k, 2, 1], tri[k, 2, 2])


# ----------------------------------------------------------------------------- decision


@njit(cache=True)
def _nearest(ax, ay, az, bx, by, bz, pad, lo_thr, leaf_only, tri, tlo, thi, lo, hi, left, start,
             count, order, stack, buf):
    """Exact distance from the segment a -> b to the nearest triangle of the leaves whose box
    grown by ``pad`` it meets (inf if none).

    Returns early with the first distance below ``lo_thr``; with ``leaf_only`` no triangle is
    examined and the first leaf met returns 0. With a non-empty ``buf`` (int) it collects the
    triangles closer than ``pad`` instead and returns their number (-1: more than ``buf`` holds).
    """
    dx, dy, dz = bx - ax, by - ay, bz - az
    collect = buf.shape[0] > 0
    n = 0
    best = math.inf
    stack[0] = 0
    sp = 1
    while True:
        node, sp = next_leaf(stack, sp, ax, ay, az, dx, dy, dz, 1.0, pad, lo, hi, left)
        if node < 0:
            break
        if leaf_only:
            return 0.0
        for j in range(start[node], start[node] + count[node]):
            t = order[j]
            if not line_meets_box(ax, ay, az, dx, dy, dz, 1.0, tlo, thi, t, pad):
                continue  # the triangle's own box, grown: no closer than pad
            d = seg_tri_dist(ax, ay, az, bx, by, bz,
                             tri[t, 0, 0], tri[t, 0, 1], tri[t, 0, 2],
                             tri[t, 1, 0], tri[t, 1, 1], tri[t, 1, 2],
                             tri[t, 2, 0], tri[t, 2, 1], tri[t, 2, 2])
            if collect:
                if d < pad:
                    if n == buf.shape[0]:
                        return -1.0
                    buf[n] = t
                    n += 1
            elif d < best:
                best = d
                if best < lo_thr:
                    return best
    return float(n) if collect else best


@njit(cache=True, parallel=True)
def decide_fans(P0, P1, fan_start, lo_thr, hi_thr, tri, tlo, thi, lo, hi, left, right, start, count,
                order, state, value):
    """Decide ``distance(segment, mesh) < threshold`` per segment, fan by fan.

    Parameters
    ----------
    P0, P1 : float (n, 3)
        Segments [m]; a fan ``f`` is ``fan_start[f]:fan_start[f + 1]``, all with the same
        ``P0`` row.
    fan_start : int (n_fans + 1,)
    lo_thr, hi_thr : float
        ``threshold - tol`` and ``threshold + tol`` [m].
    tri, tlo, thi, lo, hi, left, right, start, count, order
        The mesh, the bounds (t, 3) of each triangle and the tree (:func:`build_tree`;
        ``right = left + 1``).
    state : int8 (n,), out
        :data:`HIT` (exact distance < lo_thr), :data:`FREE` (>= hi_thr), :data:`BAND`.
    value : float (n,), out
        HIT: an exact distance to one triangle (< lo_thr); FREE: ``hi_thr`` (a lower bound);
        BAND: the exact distance to the mesh surface.
    """
    n_fans = fan_start.shape[0] - 1
    for f in prange(n_fans):
        s, e = fan_start[f], fan_start[f + 1]
        ax, ay, az = P0[s, 0], P0[s, 1], P0[s, 2]
        # the fan's end points lie in the ball (c, rho): every segment of the fan is within
        # rho of the segment a -> c, so a box farther than hi_thr + rho from a -> c is
        # farther than hi_thr from every segment of the fan
        cx, cy, cz = 0.0, 0.0, 0.0
        for k in range(s, e):
            cx += P1[k, 0]
            cy += P1[k, 1]
            cz += P1[k, 2]
        cx /= e - s
        cy /= e - s
        cz /= e - s
        rho = 0.0
        for k in range(s, e):
            r = math.sqrt((P1[k, 0] - cx) ** 2 + (P1[k, 1] - cy) ** 2 + (P1[k, 2] - cz) ** 2)
            if r > rho:
                rho = r
        stack = np.empty(_STACK, dtype=np.int64)
        none = np.empty(0, dtype=np.int64)
        near = _nearest(ax, ay, az, cx, cy, cz, hi_thr + rho * (1.0 + 1e-12), lo_thr, True,
                        tri, tlo, thi, lo, hi, left, start, count, order, stack, none) < math.inf
        for k in range(s, e):
            best = math.inf
            if near:
                best = _nearest(ax, ay, az, P1[k, 0], P1[k, 1], P1[k, 2], hi_thr, lo_thr, False,
                                tri, tlo, thi, lo, hi, left, start, count, order, stack, none)
            if best < lo_thr:
                state[k] = HIT
                value[k] = best
            elif best >= hi_thr:
                state[k] = FREE
                value[k] = hi_thr
            else:
                state[k] = BAND
                value[k] = best


# ----------------------------------------------------------------------------- exact nearest
@njit(cache=True, parallel=True)
def nearest_many(P0, P1, pad0, tri, tlo, thi, lo, hi, left, start, count, order, out):
    """``out[k]``: the exact distance from segment ``P0[k] -> P1[k]`` to the nearest triangle.

    :func:`_nearest` with a growing pad (``pad0``, x8, ..., then unbounded): a triangle it does
    not examine is farther than the pad, so a distance found within the pad is the minimum.
    """
    for k in prange(P0.shape[0]):
        stack = np.empty(_STACK, dtype=np.int64)
        none = np.empty(0, dtype=np.int64)
        pad = pad0
        while True:
            d = _nearest(P0[k, 0], P0[k, 1], P0[k, 2], P1[k, 0], P1[k, 1], P1[k, 2], pad, -1.0,
                         False, tri, tlo, thi, lo, hi, left, start, count, order, stack, none)
            if d <= pad or pad == math.inf:
                out[k] = d
                break
            pad = pad * 8.0 if pad < 1e6 else math.inf


@njit(cache=True)
def collect_near(ax, ay, az, bx, by, bz, pad, tri, tlo, thi, lo, hi, left, start, count, order,
                 buf):
    """Indices of the triangles closer than ``pad`` to the segment a -> b, into ``buf``.

    Returns their number, or -1 if there are more than ``buf`` holds.
    """
    stack = np.empty(_STACK, dtype=np.int64)
    return int(_nearest(ax, ay, az, bx, by, bz, pad, -1.0, False, tri, tlo, thi, lo, hi, left,
                        start, count, order, stack, buf))
