"""Compiled kernel: generalized winding number of points w.r.t. a triangle mesh.

Hand-written because the inside test of a path against a user's STL obstacle
(:meth:`rcdpr.model.environment.Mesh.contains`) visits every (point, triangle) pair: the numpy
form (:func:`rcdpr.constraints.collision._winding_number`, (points, triangles, 3) temporaries)
costs ~0.8 us per pair, i.e. ~40 s for 500 path points near a 100,000-triangle mesh; this
scalar loop needs no temporaries (~50 ns per pair here, one atan2 each). Serial on purpose:
it runs while a problem is loaded, possibly in a service's worker thread next to the map's
parallel kernels, and must not enter numba's thread pool from there. Same formula (Van
Oosterom & Strackee's solid angle of each triangle), compared with the numpy form in the tests.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def winding_numbers(x, tri, out):
    """``out[i]`` = winding number of ``x[i]`` (k, 3) w.r.t. the triangles ``tri`` (t, 3, 3)."""
    for i in range(x.shape[0]):
        s = 0.0
        for t in range(tri.shape[0]):
            ax, ay, az = tri[t, 0, 0] - x[i, 0], tri[t, 0, 1] - x[i, 1], tri[t, 0, 2] - x[i, 2]
            bx, by, bz = tri[t, 1, 0] - x[i, 0], tri[t, 1, 1] - x[i, 1], tri[t, 1, 2] - x[i, 2]
            cx, cy, cz = tri[t, 2, 0] - x[i, 0], tri[t, 2, 1] - x[i, 1], tri[t, 2, 2] - x[i, 2]
            la = math.sqrt(ax * ax + ay * ay + az * az)
            lb = math.sqrt(bx * bx + by * by + bz * bz)
            lc = math.sqrt(cx * cx + cy * cy + cz * cz)
            num = ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx)
            den = (la * lb * lc + (ax * bx + ay * by + az * bz) * lc
                   + (bx * cx + by * cy + bz * cz) * la + (cx * ax + cy * ay + cz * az) * lb)
            s += math.atan2(num, den)
        out[i] = s / (2.0 * math.pi)
