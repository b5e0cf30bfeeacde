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


# ------------------------------------------------------------------ paper planner (Steps VIII, X)
# Why hand-written: the outer-case-sized graph has ~36 M arcs. The numpy construction
# (repeat / _expand / fancy indexing / concatenation) makes ~10 temporaries of 36 M int64 each
# (~20 s), and the level-by-level minimum.at search another ~15 s. These loops write each arc
# once and relax each arc once; the numpy versions stay as references in the tests.
@njit(cache=True)
def fill_arcs(src, lo, cnt, tgt, to, point, kind, kind_end, n_p, off, a_src, a_dst, a_cfg,
              a_start, a_stop):
    """Real arcs of Definition 5 (eq. 14): source node ``src[i]`` to the targets
    ``tgt[lo[i] .. lo[i] + cnt[i] - 1]``, written at ``off ..`` of the output arrays (int64).

    ``a_cfg`` = ``to[src]`` (the configuration used along the arc), ``a_start`` = point of the
    source, ``a_stop`` = point of the target (``n_p`` for end nodes).
    """
    j = off
    for i in range(src.shape[0]):
        s = src[i]
        k = to[s]
        p = point[s]
        for t in range(lo[i], lo[i] + cnt[i]):
            d = tgt[t]
            a_src[j] = s
            a_dst[j] = d
            a_cfg[j] = k
            a_start[j] = p
            a_stop[j] = n_p if kind[d] == kind_end else point[d]
            j += 1


@njit(cache=True)
def dag_push(n_nodes, src, dst, w, use, has_use, L, V, P):
    """Shortest paths from node 0 on a DAG whose arcs are sorted by (topologically ordered)
    source, with ``L`` budget layers: ``V[d, b] = min V[s, b - use] + w`` over the arcs
    ``s -> d`` (layer ``b`` = at most ``b`` units, ``V[0, :] = 0``); ``P[d, b]`` = the first arc
    (lowest index) attaining it. V (n_nodes, L) float64 = inf, P (n_nodes, L) int64;
    ``has_use`` False: ``use`` is ignored (all 0).
    """
    for b in range(L):
        V[0, b] = 0.0
    for a in range(src.shape[0]):
        s = src[a]
        if V[s, L - 1] == np.inf:                  # layers are monotone: nothing reachable
            continue
        d = dst[a]
        u = np.int64(use[a]) if has_use else np.int64(0)
        x = w[a]
        for b in range(u, L):
            v = V[s, b - u] + x
            if v < V[d, b]:
                V[d, b] = v
                P[d, b] = a


# ------------------------------------------------------------------------- arc costs (Step IX)
# Why hand-written: on a 36 M-arc graph each numpy fancy-index / mask of the arc costs is a
# 36 M temporary (several seconds per cost), and the two-pass std of eq. 24 over the
# concatenated covers needs sum(cover lengths) ~ 10^9 elements (out of memory). The loops below
# read each arc once; mu5 walks each source's covers once with Welford's update.
@njit(cache=True)
def arc_mu1(arc_dst, arc_cfg, node_from, node_to, switch, out):
    """``out[a] = switch[from(dst), to(dst)]`` for real arcs into reconfiguration nodes (eq. 17),
    else 0.
    """
    for a in range(arc_dst.shape[0]):
        d = arc_dst[a]
        t = node_to[d]
        out[a] = switch[node_from[d], t] if (arc_cfg[a] >= 0 and t >= 0) else 0.0


@njit(cache=True)
def arc_prefix(arc_cfg, arc_start, arc_stop, cs, out):
    """``out[a] = cs[k, stop] - cs[k, start]`` (sum over the half-open cover, eqs. 18, 22, 23)
    for real arcs ``k >= 0``, else 0. cs (n_k, n_P + 1) prefix sums.
    """
    for a in range(arc_cfg.shape[0]):
        k = arc_cfg[a]
        out[a] = cs[k, arc_stop[a]] - cs[k, arc_start[a]] if k >= 0 else 0.0


@njit(cache=True)
def arc_std(arc_cfg, arc_start, arc_stop, x, n_p, out):
    """Eq. 24 per arc: population std of ``x[k, start:stop]`` times ``(stop - start) / n_P``.

    Welford's running mean / M2 along the cover; consecutive arcs with the same configuration
    and start and a non-decreasing stop (the order of :func:`rcdpr.planning.graph.build_graph`) continue
    the same walk, any other arc restarts it (any order is correct).
    """
    ck = -1
    cs = -1
    p = 0
    mean = 0.0
    m2 = 0.0
    for a in range(arc_cfg.shape[0]):
        k = arc_cfg[a]
        if k < 0:
            out[a] = 0.0
            continue
        s = arc_start[a]
        e = arc_stop[a]
        if k != ck or s != cs or e < p:
            ck, cs, p, mean, m2 = k, s, s, 0.0, 0.0
        while p < e:
            v = x[k, p]
            p += 1
            d = v - mean
            mean += d / (p - s)
            m2 += d * (v - mean)
        n = e - s
        out[a] = np.sqrt(max(m2, 0.0) / n) * n / n_p if n > 0 else 0.0
