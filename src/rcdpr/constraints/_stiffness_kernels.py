"""Compiled kernel: stiffness matrix + pose errors per pose (paper eqs. 4, 8, 9).

Hand-written because the feasibility map evaluates ~6.5 million poses: the numpy reference
(:func:`rcdpr.constraints.stiffness.stiffness_matrix` + :func:`rcdpr.constraints.stiffness.pose_errors`) builds
(n, m, 3, 3) temporaries and a batched SVD, ~20x slower (bench/bench_stiffness_collision.py).
This kernel builds K (closed form of docs/elastostatics.md, eqs. S4-S6) in a 6x6 scratch
array reused over a chunk of poses, inverts it by Gauss-Jordan with partial pivoting, tests the
exact 1-norm reciprocal condition number and applies K^{-1} to the process vertices: no
allocation per pose. Tested against the numpy reference in tests/test_stiffness.py.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

_CHUNK = 256  # poses per scratch allocation


def _impl(r, u, length, tau, k, verts, rcond_min, pos, ori, dt, dphi):
    n, m = length.shape
    nv = verts.shape[0]
    nchunk = (n + _CHUNK - 1) // _CHUNK
    for ch in prange(nchunk):
        K = np.empty((6, 6))
        A = np.empty((6, 12))
        for p in range(ch * _CHUNK, min(n, (ch + 1) * _CHUNK)):
            for i in range(6):
                for j in range(6):
                    K[i, j] = 0.0
            has_nan = False
            for c in range(m):
                ux, uy, uz = u[p, c, 0], u[p, c, 1], u[p, c, 2]
                rx, ry, rz = r[p, c, 0], r[p, c, 1], r[p, c, 2]
                t = tau[p, c]
                if t != t:
                    has_nan = True
                kc = k[p, c]
                g = t / length[p, c]
                cx = ry * uz - rz * uy
                cy = rz * ux - rx * uz
                cz = rx * uy - ry * ux
                uu = (ux, uy, uz)
                cv = (cx, cy, cz)
                rv = (rx, ry, rz)
                rr = rx * rx + ry * ry + rz * rz
                ur = ux * rx + uy * ry + uz * rz
                for i in range(3):
                    for j in range(3):
                        d = 1.0 if i == j else 0.0
                        # K_tt = k u u^T + g (I - u u^T)                         (S4)
                        K[i, j] += kc * uu[i] * uu[j] + g * (d - uu[i] * uu[j])
                        # K_tp = k u c^T - g ([r]x + u c^T)                       (S5)
                        ktp = kc * uu[i] * cv[j] - g * uu[i] * cv[j]
                        K[i, 3 + j] += ktp
                        K[3 + j, i] += ktp
                        # K_pp = k c c^T + g((r.r)I - r r^T - c c^T) + tau((u.r)I - r u^T)  (S6)
                        K[3 + i, 3 + j] += (kc * cv[i] * cv[j]
                                            + g * (d * rr - rv[i] * rv[j] - cv[i] * cv[j])
                                            + t * (d * ur - rv[i] * uu[j]))
                # -g [r]x in K_tp and +g [r]x in K_pt (= K_tp^T since [r]x^T = -[r]x)
                K[0, 4] += g * rz
                K[0, 5] -= g * ry
                K[1, 3] -= g * rz
                K[1, 5] += g * rx
                K[2, 3] += g * ry
                K[2, 4] -= g * rx
                K[4, 0] += g * rz
                K[5, 0] -= g * ry
                K[3, 1] -= g * rz
                K[5, 1] += g * rx
                K[3, 2] += g * ry
                K[4, 2] -= g * rx
            if has_nan:
                pos[p] = np.nan
                ori[p] = np.nan
                for i in range(3):
                    dt[p, i] = np.nan
                    dphi[p, i] = np.nan
                continue
            # ||K||_1 and Gauss-Jordan inverse of [K | I]
            norm1 = 0.0
            for j in range(6):
                s = 0.0
                for i in range(6):
                    s += abs(K[i, j])
                    A[i, j] = K[i, j]
                    A[i, 6 + j] = 1.0 if i == j else 0.0
                if s > norm1:
                    norm1 = s
            singular = False
            for col in range(6):
                piv = col
                best = abs(A[col, col])
                for i in range(col + 1, 6):
                    if abs(A[i, col]) > best:
                        best = abs(A[i, col])
                        piv = i
                if best == 0.0 or best <= 1e-300:
                    singular = True
                    break
                if piv != col:
                    for j in range(12):
                        tmp = A[col, j]
                        A[col, j] = A[piv, j]
                        A[piv, j] = tmp
                inv = 1.0 / A[col, col]
                for j in range(12):
                    A[col, j] *= inv
                for i in range(6):
                    if i != col:
                        f = A[i, col]
                        if f != 0.0:
                            for j in range(12):
                                A[i, j] -= f * A[col, j]
            if not singular:
                norm1i = 0.0
                for j in range(6):
                    s = 0.0
                    for i in range(6):
                        s += abs(A[i, 6 + j])
                    if s > norm1i:
                        norm1i = s
                rc = 1.0 / (norm1 * norm1i)
                if not (rc >= rcond_min):
                    singular = True
            if singular:
                pos[p] = np.inf
                ori[p] = np.inf
                for i in range(3):
                    dt[p, i] = np.inf
                    dphi[p, i] = np.inf
                continue
            pmax = 0.0
            omax = 0.0
            for i in range(3):
                dt[p, i] = 0.0
                dphi[p, i] = 0.0
            for w in range(nv):
                sp = 0.0
                so = 0.0
                for i in range(6):
                    s = 0.0
                    for j in range(6):
                        s += A[i, 6 + j] * verts[w, j]
                    if i < 3:
                        sp += s * s
                        if abs(s) > dt[p, i]:
                            dt[p, i] = abs(s)
                    else:
                        so += s * s
                        if abs(s) > dphi[p, i - 3]:
                            dphi[p, i - 3] = abs(s)
                if sp > pmax:
                    pmax = sp
                if so > omax:
                    omax = so
            pos[p] = np.sqrt(pmax)
            ori[p] = np.sqrt(omax)


pose_errors_parallel = njit(parallel=True, cache=True)(_impl)
pose_errors_serial = njit(cache=True)(_impl)
