"""Compiled gather kernels of the feasibility-map engine (paper §3.6).

Why hand-written: a chunk of the outer map has ~200,000 poses x 8 cables; assembling the
wrench matrices from the per-exit-point tables with numpy fancy indexing writes into the
strided last axis of ``(n, 6, m)`` and costs more than the capacity-margin kernel itself, and
the per-pair cable distances need a min-gather over 28 pairs. These loops only *move* numbers
(and take minima); every number they move was computed by the kernels of
:mod:`rcdpr.constraints.statics`, :mod:`rcdpr.constraints.collision` and
:mod:`rcdpr.constraints.wrench`. The cable-cable distance
calls :func:`rcdpr.constraints._collision_kernels.seg_seg_dist`, the very routine behind
:func:`rcdpr.constraints.collision.cable_cable_min_distance`, with the same argument order (cable ``i < j``
first), so the result is bit-for-bit the same. The numpy equivalents are in the tests.
"""

from __future__ import annotations

import math

from numba import njit, prange

from rcdpr.constraints._collision_kernels import seg_seg_dist


@njit(parallel=True, cache=True)
def gather_wrench(wtab, inv, out):
    """``out[j * n_P + i, :, k] = wtab[k, inv[j, k], i, :]``.

    wtab (m, U, n_P, 6) float64; inv (nc, m) int64; out (nc * n_P, 6, m) float64.
    """
    nc, m = inv.shape
    n_p = wtab.shape[2]
    for j in prange(nc):
        for i in range(n_p):
            row = j * n_p + i
            for k in range(m):
                a = inv[j, k]
                for r in range(6):
                    out[row, r, k] = wtab[k, a, i, r]


@njit(parallel=True, cache=True)
def gather_wrench_at(wtab, inv, q, out):
    """``out[s, :, k] = wtab[k, inv[j, k], i, :]`` for the poses ``q[s] = j * n_P + i``.

    wtab (m, U, n_P, 6); inv (nc, m); q (ns,) int64; out (ns, 6, m).
    """
    m = inv.shape[1]
    n_p = wtab.shape[2]
    for s in prange(q.shape[0]):
        j = q[s] // n_p
        i = q[s] - j * n_p
        for k in range(m):
            a = inv[j, k]
            for r in range(6):
                out[s, r, k] = wtab[k, a, i, r]


@njit(parallel=True, cache=True)
def gather_min(dtab, inv, out):
    """``out[j, i] = min_k dtab[k, inv[j, k], i]`` (cable-environment distance, §3.5.3).

    dtab (m, U, n_P); inv (nc, m); out (nc, n_P).
    """
    nc, m = inv.shape
    n_p = dtab.shape[2]
    for j in prange(nc):
        for i in range(n_p):
            best = math.inf
            for k in range(m):
                d = dtab[k, inv[j, k], i]
                if d < best:
                    best = d
            out[j, i] = best


@njit(parallel=True, cache=True)
def pair_distances(A1, A2, c1, c2, platform, out):
    """Distance of cable ``c1[q]`` (from ``A1[q]``) to cable ``c2[q]`` (from ``A2[q]``), eq. 7.

    A1, A2 (nq, 3) exit points; c1, c2 (nq,) cable indices with c1 < c2;
    platform (n_P, m, 3) platform points ``B = t + R b``; out (nq, n_P).
    """
    nq = A1.shape[0]
    n_p = platform.shape[0]
    for q in prange(nq):
        i1 = c1[q]
        i2 = c2[q]
        for i in range(n_p):
            out[q, i] = seg_seg_dist(A1[q, 0], A1[q, 1], A1[q, 2],
                                     platform[i, i1, 0], platform[i, i1, 1], platform[i, i1, 2],
                                     A2[q, 0], A2[q, 1], A2[q, 2],
                                     platform[i, i2, 0], platform[i, i2, 1], platform[i, i2, 2])


@njit(parallel=True, cache=True)
def gather_pair_min(D, offset, where, out):
    """``out[j, i] = min_p D[offset[p] + where[j, p], i]`` (smallest cable-cable distance).

    D (n_unique_total, n_P); offset (n_pairs,); where (nc, n_pairs); out (nc, n_P).
    """
    nc, npairs = where.shape
    n_p = D.shape[1]
    for j in prange(nc):
        for i in range(n_p):
            best = math.inf
            for p in range(npairs):
                d = D[offset[p] + where[j, p], i]
                if d < best:
                    best = d
            out[j, i] = best
