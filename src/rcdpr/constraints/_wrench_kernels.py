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

Capacity margin (eq. 19) via the null-space (Gale dual) trick: a facet normal ``n`` of the
zonotope ``{W tau}`` spanned by a 5-column subset ``S`` has ``p = W^T n`` zero on ``S`` and
orthogonal to the null space, so ``p`` is supported on the complement ``T`` (``k + 1``
columns) and ``p_T`` is the generalized cross product of the ``k`` columns of ``Z_T``.
Then ``n = E^T p_B`` (one 6 x 6 factorization per pose), and the support-function offsets
only need ``p``. With orthonormal ``Z``, ``||p_T||`` equals the 5-volume of the subset ``S``
in row-orthonormalized coordinates, which is used as the (scale-free) degeneracy test.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

# status codes of the tension kernel
OK = 0
INFEASIBLE = 1
FALLBACK = 2  # rank-deficient but consistent, or null space dimension > 2: use the QP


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
    k = m - 6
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
        for r in range(6):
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
    return 6


@njit(cache=True)
def _det_inplace(M, n):
    """Determinant of the leading n x n block of M by LU with partial pivoting (destroys M)."""
    det = 1.0
    for col in range(n):
        best = 0.0
        ib = col
        for i in range(col, n):
            a = abs(M[i, col])
            if a > best:
                best = a
                ib = i
        if best == 0.0:
            return 0.0
        if ib != col:
            for j in range(n):
                tmp = M[col, j]
                M[col, j] = M[ib, j]
                M[ib, j] = tmp
            det = -det
        d = M[col, col]
        det *= d
        for i in range(col + 1, n):
            f = M[i, col] / d
            if f != 0.0:
                for j in range(col + 1, n):
                    M[i, j] -= f * M[col, j]
    return det


@njit(cache=True)
def _gen_cross(Z, T, p, M):
    """Generalized cross product of the k columns of Z[T, :] ((k+1) x k) into p (k+1,)."""
    k = Z.shape[1]
    if k == 0:
        p[0] = 1.0
    elif k == 1:
        p[0] = Z[T[1], 0]
        p[1] = -Z[T[0], 0]
    elif k == 2:
        a0 = Z[T[0], 0]
        a1 = Z[T[1], 0]
        a2 = Z[T[2], 0]
        b0 = Z[T[0], 1]
        b1 = Z[T[1], 1]
        b2 = Z[T[2], 1]
        p[0] = a1 * b2 - a2 * b1
        p[1] = a2 * b0 - a0 * b2
        p[2] = a0 * b1 - a1 * b0
    else:
        for j in range(k + 1):
            rr = 0
            for i in range(k + 1):
                if i != j:
                    for c in range(k):
                        M[rr, c] = Z[T[i], c]
                    rr += 1
            sgn = 1.0 if (j % 2 == 0) else -1.0
            p[j] = sgn * _det_inplace(M, k)


@njit(cache=True)
def _margin_range(Ws, inv_rg, tmin, tmax, X, subsets, rank_tol, deg_tol, start, stop, out):
    """Capacity margin of poses start..stop-1 (eq. 19).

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
    M = np.empty((max(k, 1), max(k, 1)))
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
            _gen_cross(Z, T, p, M)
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
            status[q] = FALLBACK if consistent else INFEASIBLE
            for i in range(m):
                tau[q, i] = np.nan
            continue
        if k > 2:
            status[q] = FALLBACK
            for i in range(m):
                tau[q, i] = np.nan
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
