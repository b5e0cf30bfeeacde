"""Compiled kernels: segment-segment distances for the cable checks (paper §3.5.2-3.5.3, eq. 7).

Hand-written because the feasibility map evaluates ~6.5 million poses x 28 cable pairs: the
numpy reference (:func:`rcdpr.constraints.collision.segment_distance`, four point-segment candidates plus
the interior critical point on (n, 28) temporaries) is ~10-30x slower than this scalar loop
(bench/bench_stiffness_collision.py). The scalar routine is the clamping scheme of Lumelsky
(1985), paper ref. [31], in the form of Ericson, *Real-Time Collision Detection* §5.1.9, with
explicit branches for zero-length segments and, for (nearly) parallel ones, the minimum of the
four end-point-to-segment distances. It is a different algorithm from the
numpy reference, which the tests compare it against.
"""

from __future__ import annotations

import math

from numba import njit, prange

_TINY = 1e-30  # squared length below which a segment is a point [m^2]
_PARALLEL = 1e-14  # sin^2 of the angle below which two segments are parallel


@njit(cache=True, inline="always")
def _clamp01(x):
    return 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)


@njit(cache=True)
def _pt_seg(xx, xy, xz, ax, ay, az, dx, dy, dz, dd):
    """Distance from x to the segment a + s d, s in [0, 1], dd = d.d > 0."""
    wx, wy, wz = xx - ax, xy - ay, xz - az
    s = _clamp01((wx * dx + wy * dy + wz * dz) / dd)
    ex, ey, ez = wx - s * dx, wy - s * dy, wz - s * dz
    return math.sqrt(ex * ex + ey * ey + ez * ez)


@njit(cache=True)
def seg_seg_dist(p0x, p0y, p0z, p1x, p1y, p1z, q0x, q0y, q0z, q1x, q1y, q1z):
    """Minimum distance between segments [p0, p1] and [q0, q1] (Lumelsky 1985)."""
    d1x, d1y, d1z = p1x - p0x, p1y - p0y, p1z - p0z
    d2x, d2y, d2z = q1x - q0x, q1y - q0y, q1z - q0z
    rx, ry, rz = p0x - q0x, p0y - q0y, p0z - q0z
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    if a <= _TINY and e <= _TINY:
        s = 0.0
        t = 0.0
    elif a <= _TINY:
        s = 0.0
        t = _clamp01(f / e)
    else:
        c = d1x * rx + d1y * ry + d1z * rz
        if e <= _TINY:
            t = 0.0
            s = _clamp01(-c / a)
        else:
            b = d1x * d2x + d1y * d2y + d1z * d2z
            denom = a * e - b * b
            if denom <= _PARALLEL * a * e:
                # (nearly) parallel: the minimum is at an end point of one of the segments
                return min(min(_pt_seg(p0x, p0y, p0z, q0x, q0y, q0z, d2x, d2y, d2z, e),
                               _pt_seg(p1x, p1y, p1z, q0x, q0y, q0z, d2x, d2y, d2z, e)),
                           min(_pt_seg(q0x, q0y, q0z, p0x, p0y, p0z, d1x, d1y, d1z, a),
                               _pt_seg(q1x, q1y, q1z, p0x, p0y, p0z, d1x, d1y, d1z, a)))
            s = _clamp01((b * f - c * e) / denom)
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = _clamp01(-c / a)
            elif t > 1.0:
                t = 1.0
                s = _clamp01((b - c) / a)
    dx = rx + d1x * s - d2x * t
    dy = ry + d1y * s - d2y * t
    dz = rz + d1z * s - d2z * t
    return math.sqrt(dx * dx + dy * dy + dz * dz)


def _cable_cable_impl(A, B, out):
    n, m, _ = A.shape
    for p in prange(n):
        best = math.inf
        for i in range(m - 1):
            for j in range(i + 1, m):
                d = seg_seg_dist(A[p, i, 0], A[p, i, 1], A[p, i, 2], B[p, i, 0], B[p, i, 1], B[p, i, 2],
                                 A[p, j, 0], A[p, j, 1], A[p, j, 2], B[p, j, 0], B[p, j, 1], B[p, j, 2])
                if d < best:
                    best = d
        out[p] = best


def _seg_capsules_impl(P0, P1, C0, C1, rad, out):
    n = P0.shape[0]
    nc = C0.shape[0]
    for p in prange(n):
        best = math.inf
        for c in range(nc):
            d = seg_seg_dist(P0[p, 0], P0[p, 1], P0[p, 2], P1[p, 0], P1[p, 1], P1[p, 2],
                             C0[c, 0], C0[c, 1], C0[c, 2], C1[c, 0], C1[c, 1], C1[c, 2]) - rad[c]
            if d < best:
                best = d
        out[p] = best if best > 0.0 else 0.0


cable_cable_min_parallel = njit(parallel=True, cache=True)(_cable_cable_impl)
cable_cable_min_serial = njit(cache=True)(_cable_cable_impl)
segments_capsules_min_parallel = njit(parallel=True, cache=True)(_seg_capsules_impl)
segments_capsules_min_serial = njit(cache=True)(_seg_capsules_impl)
