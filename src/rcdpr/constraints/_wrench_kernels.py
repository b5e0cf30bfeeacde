"""Compiled (numba) kernels behind :mod:`rcdpr.constraints.wrench`.

Why hand-written: the feasibility map evaluates the capacity margin and the minimum-norm
tension distribution ~6.5 million times (14,400 configurations x 450 path points of the outer
case). The plain numpy hyperplane-shifting method costs ~70–150 µs per pose even batched
(many tiny SVDs and temporaries); these kernels do only the arithmetic that matters, per pose,
with scratch buffers allocated once per chunk of poses (no allocation in the per-pose loop),
~1–2 µs per pose per thread. The numpy reference implementations live in
:mod:`rcdpr.constraints.wrench` and the tests compare the two.

Shared building block: :func:`_reduce` does a Gauss–Jordan elimination with complete pivoting
of one 6 x m wrench matrix, returning its numerical rank, the pivot (basic) columns ``B``, the
6 x 6 matrix ``E`` with ``E W[:, B] = I`` and an orthonormal null-space basis ``Z`` (m x k,
``k = m - 6``).

Capacity margin (eq. 19), m <= 8, via the null-space (Gale dual) trick: a facet normal ``n``
of the zonotope ``{W tau}`` spanned by a 5-column subset ``S`` has ``p = W^T n`` zero on ``S``
and orthogonal to the null space, so ``p`` is supported on the complement ``T`` (``k + 1``
columns) and ``p_T`` is the generalized cross product of the ``k`` columns of ``Z_T``.
Then ``n = E^T p_B`` (one 6 x 6 factorization per pose), and the support-function offsets
only need ``p``. With orthonormal ``Z``, ``||p_T||`` equals the 5-volume of the subset ``S``
in row-orthonormalized coordinates, which is used as the (scale-free) degeneracy test.
For m > 8 the generalized cross product costs k + 1 determinants of k x k per facet; the facet
tree of :func:`_margin_tree_pose` (shared column prefixes) takes over there (section below).

Minimum-norm tensions: closed forms for k <= 2 (:func:`_tension_range`), the Goldfarb–Idnani
dual method for any other null-space dimension (section at the end).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

# status codes of the tension kernel
OK = 0
INFEASIBLE = 1
FALLBACK = 2  # the dual QP hit its iteration bound (never seen): the caller uses the reference QP


@njit(cache=True)
def _reduce(W, mscale, AE, piv, nonb, used, Z, rank_tol):
    """Gauss–Jordan with complete pivoting of D W (6 x m), D = diag(1, 1, 1, mscale x 3).

    ``mscale = 1 / r_g`` applies the normalization of eq. 20 on the fly (no copy of the batch).
    ``AE`` (6 x (m + 6)) holds the augmented matrix ``[A | E]``; on return ``A = E D W``.
    Returns the numerical rank.

    On full rank: ``A`` has the identity in the pivot columns ``piv``, ``E = (D W[:, piv])^-1``;
    ``nonb`` lists the remaining columns; ``Z`` (m x k) is an orthonormal null-space basis.
    """
    m = W.shape[1]
    w = m + 6
    scale = 0.0
    for i in range(6):
        f = 1.0 if i < 3 else mscale
        for j in range(m):
            a = W[i, j] * f
            AE[i, j] = a
            scale = max(scale, abs(a))
        for j in range(6):
            AE[i, m + j] = 1.0 if i == j else 0.0
    for j in range(m):
        used[j] = False
    if scale == 0.0:
        return 0
    tol = rank_tol * scale
    for r in range(6):
        # complete pivoting; columns already chosen are unit vectors e_s (s < r), i.e. zero in
        # rows r..5, so they never win the search and need no mask
        best = -1.0
        ib = -1
        jb = -1
        for i in range(r, 6):
            for j in range(m):
                a = abs(AE[i, j])
                if a > best:
                    best = a
                    ib = i
                    jb = j
        if best <= tol:
            return r
        if ib != r:
            for j in range(w):
                tmp = AE[r, j]
                AE[r, j] = AE[ib, j]
                AE[ib, j] = tmp
        inv = 1.0 / AE[r, jb]
        for j in range(w):
            AE[r, j] *= inv
        AE[r, jb] = 1.0
        for i in range(6):
            if i != r:
                f = AE[i, jb]
                if f != 0.0:
                    for j in range(w):
                        AE[i, j] -= f * AE[r, j]
                    AE[i, jb] = 0.0
        used[jb] = True
        piv[r] = jb
    _null_basis(AE, piv, nonb, used, 6, Z)
    return 6


@njit(cache=True)
def _null_basis(AE, piv, nonb, used, rank, Z):
    """Orthonormal null-space basis Z[:, :m - rank] of a matrix reduced by :func:`_reduce`.

    ``rank`` is what :func:`_reduce` returned (its first ``rank`` pivots are valid, the rows
    below vanish); ``nonb`` receives the ``m - rank`` non-pivot columns.
    """
    m = used.shape[0]
    k = m - rank
    c = 0
    for j in range(m):
        if not used[j]:
            nonb[c] = j
            c += 1
    # null-space basis z_c = e_{N_c} - sum_r A[r, N_c] e_{piv_r}, then modified Gram-Schmidt
    for c in range(k):
        for i in range(m):
            Z[i, c] = 0.0
        Z[nonb[c], c] = 1.0
        for r in range(rank):
            Z[piv[r], c] = -AE[r, nonb[c]]
        for c2 in range(c):
            d = 0.0
            for i in range(m):
                d += Z[i, c2] * Z[i, c]
            for i in range(m):
                Z[i, c] -= d * Z[i, c2]
        nrm = 0.0
        for i in range(m):
            nrm += Z[i, c] * Z[i, c]
        nrm = 1.0 / np.sqrt(nrm)
        for i in range(m):
            Z[i, c] *= nrm


@njit(cache=True)
def _gen_cross(Z, T, p):
    """Generalized cross product of the k <= 2 columns of Z[T, :] ((k+1) x k) into p (k+1,)."""
    k = Z.shape[1]
    if k == 0:
        p[0] = 1.0
    elif k == 1:
        p[0] = Z[T[1], 0]
        p[1] = -Z[T[0], 0]
    else:
        a0 = Z[T[0], 0]
        a1 = Z[T[1], 0]
        a2 = Z[T[2], 0]
        b0 = Z[T[0], 1]
        b1 = Z[T[1], 1]
        b2 = Z[T[2], 1]
        p[0] = a1 * b2 - a2 * b1
        p[1] = a2 * b0 - a0 * b2
        p[2] = a0 * b1 - a1 * b0


@njit(cache=True)
def _margin_range(Ws, inv_rg, tmin, tmax, X, subsets, rank_tol, deg_tol, start, stop, out):
    """Capacity margin of poses start..stop-1 (eq. 19), m <= 8 (k <= 2).

    Ws (n, 6, m) un-normalized wrench matrices, normalized on the fly with ``inv_rg = 1 / r_g``
    (eq. 20); X (n_v, 6) are the normalized points ``-w_{e,n}`` (eq. 21).
    """
    m = Ws.shape[2]
    k = m - 6
    nv = X.shape[0]
    ns = subsets.shape[0]
    nt = subsets.shape[1]
    AE = np.empty((6, m + 6))
    piv = np.empty(6, np.int64)
    nonb = np.empty(max(k, 1), np.int64)
    used = np.empty(m, np.bool_)
    Z = np.empty((m, k))
    Y = np.empty((m, nv))
    G = np.empty((m, m))
    p = np.empty(nt)
    for q in range(start, stop):
        W = Ws[q]
        # a cable of zero length has a zero force column: undefined direction -> -inf
        degenerate = False
        for i in range(m):
            if W[0, i] == 0.0 and W[1, i] == 0.0 and W[2, i] == 0.0:
                degenerate = True
        if degenerate:
            out[q] = -np.inf
            continue
        rank = _reduce(W, inv_rg, AE, piv, nonb, used, Z, rank_tol)
        if rank < 6:
            out[q] = -np.inf
            continue
        # Y[i, v] = (E x_v)[r] for basic column i = piv[r]; zero for non-basic columns,
        # so that n . x_v = sum_{i in T} p_i Y[i, v] with n = E^T p_B.
        # G[i, j] = (E E^T)[r, s] likewise, so that ||n||^2 = p^T G p.
        for i in range(m):
            for v in range(nv):
                Y[i, v] = 0.0
            for j in range(m):
                G[i, j] = 0.0
        for r in range(6):
            i = piv[r]
            for v in range(nv):
                acc = 0.0
                for j in range(6):
                    acc += AE[r, m + j] * X[v, j]
                Y[i, v] = acc
            for s in range(r, 6):  # symmetric
                acc = 0.0
                for j in range(6):
                    acc += AE[r, m + j] * AE[s, m + j]
                G[i, piv[s]] = acc
                G[piv[s], i] = acc
        if k == 2:
            out[q] = _facets_k2(Z, Y, G, tmin, tmax, subsets, nv, deg_tol)
            continue
        best = np.inf
        for si in range(ns):
            T = subsets[si]
            _gen_cross(Z, T, p)
            pn = 0.0
            for a in range(nt):
                pn += p[a] * p[a]
            if pn <= deg_tol * deg_tol:
                continue  # the complementary 5 columns are linearly dependent: no facet
            nn = 0.0
            dplus = 0.0
            dminus = 0.0
            for a in range(nt):
                ia = T[a]
                pa = p[a]
                for b in range(nt):
                    nn += pa * p[b] * G[ia, T[b]]
                hi = pa * tmax[ia]
                lo = pa * tmin[ia]
                if hi > lo:
                    dplus += hi
                    dminus -= lo
                else:
                    dplus += lo
                    dminus -= hi
            qmax = -np.inf
            qmin = np.inf
            for v in range(nv):
                acc = 0.0
                for a in range(nt):
                    acc += p[a] * Y[T[a], v]
                if acc > qmax:
                    qmax = acc
                if acc < qmin:
                    qmin = acc
            inv = 1.0 / np.sqrt(nn)
            s1 = (dplus - qmax) * inv
            s2 = (dminus + qmin) * inv
            if s1 < best:
                best = s1
            if s2 < best:
                best = s2
        out[q] = best


@njit(cache=True, inline="always")
def _facets_k2(Z, Y, G, tmin, tmax, subsets, nv, deg_tol):
    """Hot case m = 8 (k = 2, |T| = 3) of the facet loop of :func:`_margin_range`, unrolled."""
    best = np.inf
    dt2 = deg_tol * deg_tol
    for si in range(subsets.shape[0]):
        i0 = subsets[si, 0]
        i1 = subsets[si, 1]
        i2 = subsets[si, 2]
        a0 = Z[i0, 0]
        a1 = Z[i1, 0]
        a2 = Z[i2, 0]
        b0 = Z[i0, 1]
        b1 = Z[i1, 1]
        b2 = Z[i2, 1]
        p0 = a1 * b2 - a2 * b1
        p1 = a2 * b0 - a0 * b2
        p2 = a0 * b1 - a1 * b0
        if p0 * p0 + p1 * p1 + p2 * p2 <= dt2:
            continue
        nn = (p0 * p0 * G[i0, i0] + p1 * p1 * G[i1, i1] + p2 * p2 * G[i2, i2]
              + 2.0 * (p0 * p1 * G[i0, i1] + p0 * p2 * G[i0, i2] + p1 * p2 * G[i1, i2]))
        h0 = p0 * tmax[i0]
        l0 = p0 * tmin[i0]
        h1 = p1 * tmax[i1]
        l1 = p1 * tmin[i1]
        h2 = p2 * tmax[i2]
        l2 = p2 * tmin[i2]
        dplus = max(h0, l0) + max(h1, l1) + max(h2, l2)
        dminus = -min(h0, l0) - min(h1, l1) - min(h2, l2)
        qmax = -np.inf
        qmin = np.inf
        for v in range(nv):
            acc = p0 * Y[i0, v] + p1 * Y[i1, v] + p2 * Y[i2, v]
            qmax = max(qmax, acc)
            qmin = min(qmin, acc)
        # min of num / sqrt(nn) tracked as the monotone key num |num| / nn (no sqrt per facet)
        num = min(dplus - qmax, dminus + qmin)
        best = min(best, num * abs(num) / nn)
    if best == np.inf:
        return np.inf
    return np.sqrt(best) if best >= 0.0 else -np.sqrt(-best)


@njit(cache=True, parallel=True)
def margin_parallel(Ws, inv_rg, tmin, tmax, X, subsets, rank_tol, deg_tol, n_chunks, out):
    n = Ws.shape[0]
    for c in prange(n_chunks):
        _margin_range(Ws, inv_rg, tmin, tmax, X, subsets, rank_tol, deg_tol,
                      c * n // n_chunks, (c + 1) * n // n_chunks, out)


@njit(cache=True)
def margin_serial(Ws, inv_rg, tmin, tmax, X, subsets, rank_tol, deg_tol, out):
    _margin_range(Ws, inv_rg, tmin, tmax, X, subsets, rank_tol, deg_tol, 0, Ws.shape[0], out)


@njit(cache=True)
def _feasible2(lx, ly, ax, ay, c, nh, ftol):
    for j in range(nh):
        if ax[j] * lx + ay[j] * ly - c[j] > ftol:
            return False
    return True


@njit(cache=True)
def _tension_range(Ws, Bs, tmin, tmax, rank_tol, start, stop, tau, status):
    """Minimum-2-norm tensions with W tau = b, tmin <= tau <= tmax, poses start..stop-1.

    Bs has shape (n, 6) (per pose) or (1, 6) (shared right-hand side b = -w_e).
    """
    m = Ws.shape[2]
    k = m - 6
    AE = np.empty((6, m + 6))
    piv = np.empty(6, np.int64)
    nonb = np.empty(max(k, 1), np.int64)
    used = np.empty(m, np.bool_)
    Z = np.empty((m, k))
    eb = np.empty(6)
    tp = np.empty(m)
    ax = np.empty(2 * m)
    ay = np.empty(2 * m)
    c = np.empty(2 * m)
    Zg = np.empty((m, m))
    lam = np.empty(m)
    gi = _gi_buffers(m)
    shared = Bs.shape[0] == 1
    tscale = 1.0
    for i in range(m):
        tscale = max(tscale, abs(tmin[i]), abs(tmax[i]))
    for q in range(start, stop):
        W = Ws[q]
        b = Bs[0] if shared else Bs[q]
        degenerate = False
        for i in range(m):
            if W[0, i] == 0.0 and W[1, i] == 0.0 and W[2, i] == 0.0:
                degenerate = True
        if degenerate:  # zero-length cable: undefined direction, as in the margin kernel
            status[q] = INFEASIBLE
            for i in range(m):
                tau[q, i] = np.nan
            continue
        rank = _reduce(W, 1.0, AE, piv, nonb, used, Z, rank_tol)
        for r in range(6):
            acc = 0.0
            for j in range(6):
                acc += AE[r, m + j] * b[j]
            eb[r] = acc
        if rank < 6:
            # rows rank..5 of E W vanish; W tau = b is solvable only if those rows of E b do
            wscale = 0.0
            bscale = 0.0
            for i in range(6):
                bscale = max(bscale, abs(b[i]))
                for j in range(m):
                    wscale = max(wscale, abs(W[i, j]))
            consistent = True
            for r in range(rank, 6):
                en = 0.0
                for j in range(6):
                    en = max(en, abs(AE[r, m + j]))
                if abs(eb[r]) > 1e-9 * en * (bscale + wscale * tscale):
                    consistent = False
            if not consistent:
                status[q] = INFEASIBLE
                for i in range(m):
                    tau[q, i] = np.nan
                continue
            _null_basis(AE, piv, nonb, used, rank, Zg)
            status[q] = _tensions_general(Zg, m - rank, piv, eb, rank, tmin, tmax, tscale, tp, lam, gi)
            _store_tensions(Zg, m - rank, tp, lam, tmin, tmax, status[q], tau[q])
            continue
        if k > 2:
            status[q] = _tensions_general(Z, k, piv, eb, 6, tmin, tmax, tscale, tp, lam, gi)
            _store_tensions(Z, k, tp, lam, tmin, tmax, status[q], tau[q])
            continue
        # particular solution on the basic columns, then remove its null-space component
        for i in range(m):
            tp[i] = 0.0
        for r in range(6):
            tp[piv[r]] = eb[r]
        for cc in range(k):
            d = 0.0
            for i in range(m):
                d += Z[i, cc] * tp[i]
            for i in range(m):
                tp[i] -= d * Z[i, cc]
        pscale = tscale
        for i in range(m):
            pscale = max(pscale, abs(tp[i]))
        ftol = 1e-9 * pscale
        ok = True
        lx = 0.0
        ly = 0.0
        if k == 0:
            for i in range(m):
                if tp[i] < tmin[i] - ftol or tp[i] > tmax[i] + ftol:
                    ok = False
        elif k == 1:
            lo = -np.inf
            hi = np.inf
            for i in range(m):
                zi = Z[i, 0]
                a = tmin[i] - tp[i]
                bb = tmax[i] - tp[i]
                if abs(zi) <= 1e-12:
                    if a > ftol or bb < -ftol:
                        ok = False
                elif zi > 0.0:
                    lo = max(lo, (a - ftol) / zi)
                    hi = min(hi, (bb + ftol) / zi)
                else:
                    lo = max(lo, (bb + ftol) / zi)
                    hi = min(hi, (a - ftol) / zi)
            if lo > hi:
                ok = False
            elif ok:
                lx = min(max(0.0, lo), hi)
        else:
            # 2-D: closest point to the origin of the polygon {l : a_j . l <= c_j}
            nh = 0
            for i in range(m):
                zx = Z[i, 0]
                zy = Z[i, 1]
                a = tmin[i] - tp[i]
                bb = tmax[i] - tp[i]
                if zx * zx + zy * zy <= 1e-24:
                    if a > ftol or bb < -ftol:
                        ok = False
                    continue
                ax[nh] = zx
                ay[nh] = zy
                c[nh] = bb
                nh += 1
                ax[nh] = -zx
                ay[nh] = -zy
                c[nh] = -a
                nh += 1
            if ok:
                origin = True
                for j in range(nh):
                    if c[j] < -ftol:
                        origin = False
                        break
                if not origin:
                    best = np.inf
                    # projections of the origin onto the lines of violated constraints
                    for j in range(nh):
                        if c[j] < -ftol:
                            s = c[j] / (ax[j] * ax[j] + ay[j] * ay[j])
                            px = s * ax[j]
                            py = s * ay[j]
                            nrm = px * px + py * py
                            if nrm < best and _feasible2(px, py, ax, ay, c, nh, ftol):
                                best = nrm
                                lx = px
                                ly = py
                    if best == np.inf:
                        # optimum at a vertex: intersection of two constraint lines, at least
                        # one of them violated by the origin (if both held at the origin, KKT
                        # would give ||l||^2 = -(mu_j c_j + mu_l c_l) <= 0, i.e. l = 0)
                        for j in range(nh):
                            if c[j] >= -ftol:
                                continue
                            for l in range(nh):
                                if l == j or (l < j and c[l] < -ftol):
                                    continue  # pair (l, j) already tried
                                det = ax[j] * ay[l] - ay[j] * ax[l]
                                nj = ax[j] * ax[j] + ay[j] * ay[j]
                                nl = ax[l] * ax[l] + ay[l] * ay[l]
                                if det * det <= 1e-24 * nj * nl:
                                    continue
                                px = (c[j] * ay[l] - ay[j] * c[l]) / det
                                py = (ax[j] * c[l] - c[j] * ax[l]) / det
                                nrm = px * px + py * py
                                if nrm < best and _feasible2(px, py, ax, ay, c, nh, ftol):
                                    best = nrm
                                    lx = px
                                    ly = py
                    if best == np.inf:
                        ok = False
        if not ok:
            status[q] = INFEASIBLE
            for i in range(m):
                tau[q, i] = np.nan
            continue
        for i in range(m):
            t = tp[i]
            if k >= 1:
                t += Z[i, 0] * lx
            if k == 2:
                t += Z[i, 1] * ly
            tau[q, i] = min(max(t, tmin[i]), tmax[i])
        status[q] = OK


@njit(cache=True, parallel=True)
def tensions_parallel(Ws, Bs, tmin, tmax, rank_tol, n_chunks, tau, status):
    n = Ws.shape[0]
    for cidx in prange(n_chunks):
        _tension_range(Ws, Bs, tmin, tmax, rank_tol, cidx * n // n_chunks, (cidx + 1) * n // n_chunks,
                       tau, status)


@njit(cache=True)
def tensions_serial(Ws, Bs, tmin, tmax, rank_tol, tau, status):
    _tension_range(Ws, Bs, tmin, tmax, rank_tol, 0, Ws.shape[0], tau, status)


# --------------------------------------------------------------------------- any m: facet tree
# For m > 8 the per-subset null-space form above costs k + 1 determinants of k x k per facet.
# The kernel below enumerates the C(m, 5) column subsets S = (s1 < ... < s5) as a tree of
# shared prefixes instead: after choosing s1, s2, s3 every column and every wrench vertex is
# expressed in an orthonormal basis of the orthogonal complement of the chosen columns (one
# Householder reflection per level, applied to the parent level's coordinates), so at the
# third level the complement is 3-D and the facet normal of S is the cross product of the
# coordinates of s4 and s5 there. The normal's projections p_i = n . W_i on the complement
# columns (all that the support-function offsets need) and n . x_v are then 3-term dot
# products, and ||n|| is the norm of the cross product (the basis is orthonormal). Work per
# facet ~ 7 (m - 3) + 7 n_v flops; the levels cost ~ C(m, 3) (m + n_v) x 16 flops in all.
# A zero residual at any level (the chosen columns are dependent) prunes the whole subtree.

@njit(cache=True, inline="always")
def _house_level(src, d, a_idx, dst, nvec, tol):
    """Coordinates in the orthogonal complement of ``src[a_idx]`` (dimension d) of every row.

    ``src`` (nvec, >= d) holds vectors in an orthonormal basis of a d-dimensional space;
    ``dst[:, :d - 1]`` receives their coordinates in an orthonormal basis of the complement of
    ``a = src[a_idx]`` (the rows 1.. of the Householder reflection H with H a = -+||a|| e_0).
    Returns ``||a||`` (the distance of that column to the span of the previous levels' ones);
    nothing is written when it is ``<= tol``.
    """
    a0 = src[a_idx, 0]
    nrm2 = 0.0
    for c in range(d):
        nrm2 += src[a_idx, c] * src[a_idx, c]
    nrm = np.sqrt(nrm2)
    if nrm <= tol:
        return nrm
    v0 = a0 + nrm if a0 >= 0.0 else a0 - nrm
    beta = 1.0 / (nrm * (nrm + abs(a0)))  # 2 / (v . v)
    for i in range(nvec):
        s = v0 * src[i, 0]
        for c in range(1, d):
            s += src[a_idx, c] * src[i, c]
        s *= beta
        for c in range(1, d):
            dst[i, c - 1] = src[i, c] - s * src[a_idx, c]
    return nrm


@njit(cache=True)
def _margin_tree_pose(V0, V1, V2, V3, H3, Y3, cols, m, nv, tmid, thalf, tol, sign_only):
    """Eq. 19 for one pose whose normalized columns / points are the rows of V0 (m + n_v, 6).

    With ``c = (tmin + tmax) / 2`` and ``h = (tmax - tmin) / 2`` the facet offsets of the
    normal n are ``d_+- = +- sum_i c_i p_i + sum_i h_i |p_i|``, so the distance of the
    facet pair to the points is ``(sum_i h_i |p_i| - max_v |n . (x_v - sum_i c_i W_i)|) / ||n||``:
    per third-level node the columns are pre-scaled by h (H3) and the points shifted (Y3).
    Returns the capacity margin (``inf`` when no 5 columns are independent). With
    ``sign_only`` it returns at the first facet that the points violate (a value <= 0 that
    bounds the margin from above); positive margins are always exact.
    """
    nvec = m + nv
    best = np.inf  # monotone key num |num| / ||n||^2 of the margin (no sqrt per facet)
    tol2 = tol * tol
    for s1 in range(m - 4):
        if _house_level(V0, 6, s1, V1, nvec, tol) <= tol:
            continue
        for s2 in range(s1 + 1, m - 3):
            if _house_level(V1, 5, s2, V2, nvec, tol) <= tol:
                continue
            for s3 in range(s2 + 1, m - 2):
                if _house_level(V2, 4, s3, V3, nvec, tol) <= tol:
                    continue
                # the columns outside the prefix, scaled by h; the points minus sum c_i W_i
                nc = 0
                cx = 0.0
                cy = 0.0
                cz = 0.0
                for i in range(m):
                    if i == s1 or i == s2 or i == s3:
                        continue
                    cols[nc] = i
                    H3[nc, 0] = thalf[i] * V3[i, 0]
                    H3[nc, 1] = thalf[i] * V3[i, 1]
                    H3[nc, 2] = thalf[i] * V3[i, 2]
                    cx += tmid[i] * V3[i, 0]
                    cy += tmid[i] * V3[i, 1]
                    cz += tmid[i] * V3[i, 2]
                    nc += 1
                for v in range(nv):
                    Y3[v, 0] = V3[m + v, 0] - cx
                    Y3[v, 1] = V3[m + v, 1] - cy
                    Y3[v, 2] = V3[m + v, 2] - cz
                for s4 in range(s3 + 1, m - 1):
                    ax = V3[s4, 0]
                    ay = V3[s4, 1]
                    az = V3[s4, 2]
                    na2 = ax * ax + ay * ay + az * az
                    if na2 <= tol2:
                        continue
                    for s5 in range(s4 + 1, m):
                        bx = V3[s5, 0]
                        by = V3[s5, 1]
                        bz = V3[s5, 2]
                        nx = ay * bz - az * by
                        ny = az * bx - ax * bz
                        nz = ax * by - ay * bx
                        nn = nx * nx + ny * ny + nz * nz
                        if nn <= tol2 * na2:
                            continue  # s5 depends on s1..s4: no facet
                        # p_i = n . V3[i] vanishes on S (s4, s5 included: ~1e-16, like the reference)
                        hs = 0.0
                        for a in range(nc):
                            hs += abs(nx * H3[a, 0] + ny * H3[a, 1] + nz * H3[a, 2])
                        q = 0.0
                        for v in range(nv):
                            q = max(q, abs(nx * Y3[v, 0] + ny * Y3[v, 1] + nz * Y3[v, 2]))
                        num = hs - q
                        if sign_only and num <= 0.0:
                            return num / np.sqrt(nn)
                        best = min(best, num * abs(num) / nn)
    if best == np.inf:
        return np.inf
    return np.sqrt(best) if best >= 0.0 else -np.sqrt(-best)


@njit(cache=True)
def _margin_tree_range(Ws, inv_rg, tmin, tmax, X, rank_tol, deg_tol, sign_only, start, stop, out):
    """Capacity margin (eq. 19) of poses start..stop-1 for any m >= 6 (facet tree).

    Same inputs and conventions as :func:`_margin_range`; ``deg_tol`` is relative to the
    largest column norm of the normalized W.
    """
    m = Ws.shape[2]
    nv = X.shape[0]
    nvec = m + nv
    AE = np.empty((6, m + 6))
    piv = np.empty(6, np.int64)
    nonb = np.empty(m, np.int64)
    used = np.empty(m, np.bool_)
    Z = np.empty((m, m - 6))
    V0 = np.empty((nvec, 6))
    V1 = np.empty((nvec, 5))
    V2 = np.empty((nvec, 4))
    V3 = np.empty((nvec, 3))
    H3 = np.empty((m, 3))
    Y3 = np.empty((nv, 3))
    cols = np.empty(m, np.int64)
    tmid = 0.5 * (tmin + tmax)
    thalf = 0.5 * (tmax - tmin)
    for q in range(start, stop):
        W = Ws[q]
        degenerate = False
        for i in range(m):
            if W[0, i] == 0.0 and W[1, i] == 0.0 and W[2, i] == 0.0:
                degenerate = True
        if degenerate:
            out[q] = -np.inf
            continue
        if _reduce(W, inv_rg, AE, piv, nonb, used, Z, rank_tol) < 6:
            out[q] = -np.inf
            continue
        wscale = 0.0
        for i in range(m):
            nrm2 = 0.0
            for r in range(6):
                a = W[r, i] * (1.0 if r < 3 else inv_rg)
                V0[i, r] = a
                nrm2 += a * a
            wscale = max(wscale, nrm2)
        for v in range(nv):
            for r in range(6):
                V0[m + v, r] = X[v, r]
        out[q] = _margin_tree_pose(V0, V1, V2, V3, H3, Y3, cols, m, nv, tmid, thalf,
                                   deg_tol * np.sqrt(wscale), sign_only)


@njit(cache=True, parallel=True)
def margin_tree_parallel(Ws, inv_rg, tmin, tmax, X, rank_tol, deg_tol, sign_only, n_chunks, out):
    n = Ws.shape[0]
    for c in prange(n_chunks):
        _margin_tree_range(Ws, inv_rg, tmin, tmax, X, rank_tol, deg_tol, sign_only,
                           c * n // n_chunks, (c + 1) * n // n_chunks, out)


@njit(cache=True)
def margin_tree_serial(Ws, inv_rg, tmin, tmax, X, rank_tol, deg_tol, sign_only, out):
    _margin_tree_range(Ws, inv_rg, tmin, tmax, X, rank_tol, deg_tol, sign_only, 0, Ws.shape[0], out)


# --------------------------------------------------------------------------- any k: dual QP
# For a null space of dimension k > 2 (m > 8, or rank W < 6) the minimum-norm tensions are the
# least-distance problem  min ||lambda||^2  s.t.  tau_min <= tau_p + Z lambda <= tau_max  in the
# k-dimensional null-space coordinates (||tau||^2 = ||tau_p||^2 + ||lambda||^2 since Z is
# orthonormal and tau_p is orthogonal to it). It is solved exactly by the dual active-set method
# of Goldfarb & Idnani (1983) with the identity Hessian: start at the unconstrained optimum
# lambda = 0, add the most violated constraint, step in the primal / dual directions, drop the
# constraint whose multiplier would turn negative. Hand-written because it runs once per pose
# (k <= 18, 2 m constraints, a few iterations): a general QP solver per pose costs ~1 ms.
# The active normals are kept as Q R (Q orthonormal, R upper triangular): an added constraint
# is one Gram-Schmidt step (with re-orthogonalization), a dropped one refactors the few left.

@njit(cache=True)
def _gi_buffers(m):
    return (np.empty((m, m)), np.empty((m, m)), np.empty(m, np.int64), np.empty(m), np.empty(m),
            np.empty(m), np.empty(m), np.empty(m))


@njit(cache=True, inline="always")
def _gi_normal(Z, k, j, nvec):
    """Normal of constraint j (even: lower bound of cable j // 2, odd: upper) into nvec."""
    i = j // 2
    sgn = 1.0 if j % 2 == 0 else -1.0
    for a in range(k):
        nvec[a] = sgn * Z[i, a]


@njit(cache=True)
def _gi_factor(Z, k, act, q, Q, R, nvec):
    """Q R of the normals of the q active constraints (modified Gram-Schmidt, twice)."""
    for b in range(q):
        _gi_normal(Z, k, act[b], nvec)
        for a in range(b):
            R[a, b] = 0.0
        for _ in range(2):
            for a in range(b):
                d = 0.0
                for e in range(k):
                    d += Q[e, a] * nvec[e]
                R[a, b] += d
                for e in range(k):
                    nvec[e] -= d * Q[e, a]
        nrm = 0.0
        for e in range(k):
            nrm += nvec[e] * nvec[e]
        nrm = np.sqrt(nrm)
        R[b, b] = nrm
        for e in range(k):
            Q[e, b] = nvec[e] / nrm


@njit(cache=True)
def _ldp_goldfarb_idnani(Z, k, tp, tmin, tmax, ftol, lam, gi):
    """``min ||lam||`` s.t. ``tmin - ftol <= tp + Z[:, :k] lam <= tmax + ftol``; returns a status.

    Constraint j: ``n_j . lam >= c_j`` with ``n_{2i} = Z_i, c_{2i} = tmin_i - tp_i`` and
    ``n_{2i+1} = -Z_i, c_{2i+1} = tp_i - tmax_i``. Rows of Z that vanish give constraints
    independent of lam, checked directly.
    """
    m = Z.shape[0]
    Q, R, act, u, nvec, z, d1, r = gi
    for a in range(k):
        lam[a] = 0.0
    for i in range(m):
        zz = 0.0
        for a in range(k):
            zz += Z[i, a] * Z[i, a]
        if zz <= 1e-24 and (tp[i] < tmin[i] - ftol or tp[i] > tmax[i] + ftol):
            return INFEASIBLE
    q = 0
    max_iter = 20 * m + 50
    it = 0
    while True:
        # step 1: the most violated constraint (active ones hold with equality)
        p = -1
        smin = -ftol
        for i in range(m):
            zz = 0.0
            zl = 0.0
            for a in range(k):
                zz += Z[i, a] * Z[i, a]
                zl += Z[i, a] * lam[a]
            if zz <= 1e-24:
                continue
            s_lo = tp[i] + zl - tmin[i]
            s_hi = tmax[i] - tp[i] - zl
            if s_lo < smin:
                smin = s_lo
                p = 2 * i
            if s_hi < smin:
                smin = s_hi
                p = 2 * i + 1
        if p < 0:
            return OK
        for b in range(q):
            if act[b] == p:
                return OK  # active within rounding: nothing left to add
        ip = p // 2
        cp = tmin[ip] - tp[ip] if p % 2 == 0 else tp[ip] - tmax[ip]
        up = 0.0
        while True:
            it += 1
            if it > max_iter:
                return FALLBACK
            _gi_normal(Z, k, p, nvec)
            # d1 = Q^T n_p, z = (I - Q Q^T) n_p (re-orthogonalized), r = R^-1 d1
            for e in range(k):
                z[e] = nvec[e]
            for a in range(q):
                d1[a] = 0.0
            for _ in range(2):
                for a in range(q):
                    d = 0.0
                    for e in range(k):
                        d += Q[e, a] * z[e]
                    d1[a] += d
                    for e in range(k):
                        z[e] -= d * Q[e, a]
            for a in range(q - 1, -1, -1):
                s = d1[a]
                for b in range(a + 1, q):
                    s -= R[a, b] * r[b]
                r[a] = s / R[a, a]
            t1 = np.inf
            drop = -1
            for a in range(q):
                if r[a] > 1e-14 and u[a] / r[a] < t1:
                    t1 = u[a] / r[a]
                    drop = a
            zz = 0.0
            nn = 0.0
            sp = -cp
            for e in range(k):
                zz += z[e] * z[e]
                nn += nvec[e] * nvec[e]
                sp += nvec[e] * lam[e]
            t2 = np.inf if zz <= 1e-20 * nn else -sp / zz
            t = min(t1, t2)
            if t == np.inf:
                return INFEASIBLE  # n_p depends on the active normals with no way to relax them
            for a in range(q):
                u[a] -= t * r[a]
            up += t
            if t2 < np.inf:
                for e in range(k):
                    lam[e] += t * z[e]
            if t2 <= t1:
                nrm = np.sqrt(zz)
                for a in range(q):
                    R[a, q] = d1[a]
                R[q, q] = nrm
                for e in range(k):
                    Q[e, q] = z[e] / nrm
                act[q] = p
                u[q] = up
                q += 1
                break
            for a in range(drop, q - 1):
                act[a] = act[a + 1]
                u[a] = u[a + 1]
            q -= 1
            _gi_factor(Z, k, act, q, Q, R, nvec)


@njit(cache=True)
def _tensions_general(Z, k, piv, eb, rank, tmin, tmax, tscale, tp, lam, gi):
    """Particular solution ``tp`` (basic columns, null-space component removed) and the dual
    QP in the k-dimensional null space; returns the status (``lam`` holds the optimum).
    """
    m = Z.shape[0]
    for i in range(m):
        tp[i] = 0.0
    for r in range(rank):
        tp[piv[r]] = eb[r]
    for cc in range(k):
        d = 0.0
        for i in range(m):
            d += Z[i, cc] * tp[i]
        for i in range(m):
            tp[i] -= d * Z[i, cc]
    pscale = tscale
    for i in range(m):
        pscale = max(pscale, abs(tp[i]))
    return _ldp_goldfarb_idnani(Z, k, tp, tmin, tmax, 1e-9 * pscale, lam, gi)


@njit(cache=True)
def _store_tensions(Z, k, tp, lam, tmin, tmax, st, out):
    """``out = clip(tp + Z lam)`` where the status is OK, NaN otherwise."""
    m = Z.shape[0]
    for i in range(m):
        if st != OK:
            out[i] = np.nan
            continue
        t = tp[i]
        for a in range(k):
            t += Z[i, a] * lam[a]
        out[i] = min(max(t, tmin[i]), tmax[i])
