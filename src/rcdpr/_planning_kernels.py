"""Compiled kernels of the exact planner's dynamic program (:mod:`rcdpr.planning`).

Why hand-written: the budgeted DP holds, per path point, an ``(L, n)`` array (budget layer x
configuration) and each step needs, for every layer and every cable subset ``S`` of
:class:`rcdpr.planning.SwitchStructure`, a group-by minimum (scatter-min over the labels of
``S``) and a gather of those minima shifted by the budget the switch uses. In numpy this is a
``minimum.reduceat`` over a permuted ``(L, n_S * n)`` copy plus a ``(L, n_S, n)`` gather per
point (~15 ms per point for 21 layers on the outer map, i.e. ~7 s for a plan and linear in
``L``); the loops below do the same arithmetic without the temporaries (the same additions and
minima, so the values are bit-for-bit those of the numpy reference
:meth:`rcdpr.planning.SwitchStructure.transition`; the tests compare them).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def dp_rows(R, q0, cst, feas, glab_t, n_groups, pen, use, gpen, guse):
    """Fill ``R[1:]`` with the DP values of the points ``q0 + 1 .. q0 + len(R) - 1``.

    R (k, n, L) float64, ``R[0]`` = values at point ``q0`` (layer ``b`` = best with at most
    ``b`` budget units; layers innermost so that the loops over ``b`` are contiguous).
    cst (n, n_P) float64 (``inf`` where infeasible); feas (n, n_P) bool; glab_t (n, n_S)
    int64 global group label of each configuration for each subset; n_groups = number of
    labels; pen (n_S,) float64 ``lam (m - |S|)``; use (n_S,) int64 budget used by a switch
    through ``S``; gpen, guse: the same for ``S = {}`` (any predecessor).

    ``R[r, c, b] = cst[c, q] + min( min_S A_S[b - use_S](c) + pen_S, min W[b - guse] + gpen )``
    with ``W[c', b] = R[r - 1, c', b]`` where ``feas[c', q]`` (else ``inf``) and
    ``A_S[b](c) = min {W[c', b] : label_S(c') = label_S(c)}``.
    """
    k, n, L = R.shape
    n_s = glab_t.shape[1]
    gm = np.empty((n_groups, L))
    gmin = np.empty(L)
    for r in range(1, k):
        q = q0 + r
        gm[:, :] = np.inf
        gmin[:] = np.inf
        for c in range(n):                      # scatter-min of the predecessors
            if not feas[c, q] or R[r - 1, c, L - 1] == np.inf:
                continue
            w = R[r - 1, c]
            for b in range(L):
                gmin[b] = min(gmin[b], w[b])
            for s in range(n_s):
                g = gm[glab_t[c, s]]
                for b in range(L):
                    g[b] = min(g[b], w[b])
        for c in range(n):                      # gather, shifted by the budget used
            o = R[r, c]
            o[:] = np.inf
            if not feas[c, q]:
                continue
            for s in range(n_s):
                g = gm[glab_t[c, s]]
                u = use[s]
                p = pen[s]
                for b in range(L - u):
                    o[b + u] = min(o[b + u], g[b] + p)
            for b in range(L - guse):
                o[b + guse] = min(o[b + guse], gmin[b] + gpen)
            x = cst[c, q]
            for b in range(L):
                o[b] += x


@njit(cache=True)
def dp_backtrack(R, q0, cst, feas, groups, lam, kind, state_c, state_b, out):
    """Backtrack the best predecessors over the rows of :func:`dp_rows`.

    R (k, n, L) rows of the points ``q0 .. q0 + k - 1``; state_c, state_b (T,) int64: the
    configuration and layer of each of ``T`` plans at point ``q0 + k - 1`` (updated in place to
    their states at ``q0``); out (T, n_P) int64 receives the configurations at the points
    ``q0 .. q0 + k - 2``. groups (n, m) exit-point groups; kind 0 none, 1 changes,
    2 reconfigurations. Ties prefer staying in the same configuration, then the lowest index
    (as the numpy reference): staying is taken without a scan when ``R[r - 1, c, b]`` is within
    the tie tolerance of ``R[r, c, b] - cst[c, q]``, the best predecessor value.
    """
    k, n, L = R.shape
    m = groups.shape[1]
    for t in range(state_c.shape[0]):
        c = state_c[t]
        b = state_b[t]
        for r in range(k - 1, 0, -1):
            q = q0 + r
            # fast path: staying is optimal (most points); same tie rule as the full scan
            here = R[r, c, b] - cst[c, q]
            if feas[c, q] and R[r - 1, c, b] <= here + 1e-12 * max(1.0, abs(here)):
                out[t, q - 1] = c
                continue
            best = np.inf
            arg = -1
            argb = -1
            stay = np.inf
            for cp in range(n):
                if not feas[cp, q]:
                    continue
                sw = 0
                for l in range(m):
                    if groups[cp, l] != groups[c, l]:
                        sw += 1
                if kind == 0:
                    u = 0
                elif kind == 1:
                    u = sw
                else:
                    u = 1 if sw > 0 else 0
                bp = b - u
                if bp < 0:
                    continue
                v = R[r - 1, cp, bp] + lam * sw
                if cp == c:
                    stay = v
                if v < best:
                    best = v
                    arg = cp
                    argb = bp
            if stay <= best + 1e-12 * max(1.0, abs(best)):
                arg = c
                argb = b
            c = arg
            b = argb
            out[t, q - 1] = c
        state_c[t] = c
        state_b[t] = b
