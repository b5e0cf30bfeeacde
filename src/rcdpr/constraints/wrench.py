"""Wrench feasibility: capacity margin and minimum-norm tension distribution.

Paper §2.2 (eq. 3, ``W tau + w_e = 0``: the cables balance the external wrench), §3.5.1
(eqs. 5–6: a pose is *wrench feasible* when every wrench of the required set can be
balanced with ``tau_min <= tau <= tau_max``) and the capacity margin of eqs. 19–21.

Sign convention (eq. 3): the cables produce ``W tau = -w_e``, so a pose is wrench feasible
iff for every vertex ``w_e`` of the required wrench set ``-w_e`` lies in the *available
wrench set* (a zonotope) ``{W tau : tau_min <= tau <= tau_max}``.

Capacity margin (eq. 19): with ``W_n``, ``w_{e,n}`` normalized by eqs. 20–21 (moment rows
divided by the radius of gyration ``r_g``),
``S = min_vertices min_facets (d_l - n_l . (-w_{e,n}))`` where ``n_l . y <= d_l`` are the
facets of ``{W_n tau}`` with unit normals, found by the hyperplane-shifting method
(Gouttefarde & Gosselin 2006 / Gouttefarde & Krut 2010). ``S > 0`` iff the pose is wrench
feasible; ``S`` is in newtons (normalized units). Conventions for degenerate input:

* ``rank W < 6``: the available wrench set is flat, the pose is never wrench feasible
  (the required set is a full box in ``f_x, f_y``, and even a single wrench can only be
  balanced on a measure-zero set): ``S = -inf``.
* a zero force column (zero-length cable, see :data:`rcdpr.constraints.statics.MIN_CABLE_LENGTH`):
  the cable direction is undefined, ``S = -inf`` and no tension distribution exists.

Two implementations: :func:`capacity_margin_reference` (plain numpy, one SVD per column
subset) and :func:`capacity_margin` (compiled kernel of :mod:`rcdpr.constraints._wrench_kernels`), which
the tests compare.
"""

from __future__ import annotations

import functools
import itertools
import math
import warnings
from typing import Optional

import numpy as np
from numpy.typing import ArrayLike

from rcdpr.admission import MAX_CABLES, MIN_CABLES
from rcdpr.errors import ProblemError
from rcdpr.constraints.validation import as_float_array

#: A wrench matrix is rank deficient when its 6th singular value (reference) / 6th pivot of
#: the complete-pivoting elimination (fast kernel) is below this fraction of its largest
#: singular value / entry.
RANK_TOL = 1e-10
#: A 5-column subset spans no facet when its 5-volume (row-orthonormalized coordinates, fast
#: kernel) / its smallest singular value relative to ``||W_n||`` (reference) is below this.
DEGENERATE_TOL = 1e-12
#: Smaller batches run the serial kernel: waking the thread pool costs more than it saves.
_PARALLEL_MIN_BATCH = 2048
#: ... measured in facets (poses x C(m, 5)) for the capacity margin: 2048 poses at m = 8.
_PARALLEL_MIN_FACETS = 2048 * 56
#: Largest m of the per-subset null-space kernel; above it the facet tree is faster.
_SUBSET_KERNEL_MAX_M = 8


# --------------------------------------------------------------------------- validation

def _check_wrench_matrix(W: ArrayLike) -> np.ndarray:
    Wa = as_float_array(W, "W")
    if Wa.ndim < 2 or Wa.shape[-2] != 6:
        raise ProblemError("W", f"expected shape (..., 6, m), got {Wa.shape}")
    if Wa.shape[-1] < MIN_CABLES:
        raise ProblemError("W", f"needs at least 6 cables (columns) for 6 DoF, got m = {Wa.shape[-1]}")
    if Wa.shape[-1] > MAX_CABLES:
        raise ProblemError("W", f"m = {Wa.shape[-1]} cables (columns) is more than the supported "
                                f"{MAX_CABLES}")
    return Wa


def _check_bounds(tau_min: ArrayLike, tau_max: ArrayLike, m: int) -> tuple[np.ndarray, np.ndarray]:
    lo = as_float_array(tau_min, "tau_min")
    hi = as_float_array(tau_max, "tau_max")
    if lo.shape != (m,):
        raise ProblemError("tau_min", f"expected shape ({m},) (one bound per cable), got {lo.shape}")
    if hi.shape != (m,):
        raise ProblemError("tau_max", f"expected shape ({m},) (one bound per cable), got {hi.shape}")
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        i = int(bad[0])
        raise ProblemError(f"tau_max[{i}]", f"is below tau_min[{i}] ({hi[i]} < {lo[i]})")
    return np.ascontiguousarray(lo), np.ascontiguousarray(hi)


def _check_vertices(wrench_vertices: ArrayLike) -> np.ndarray:
    v = as_float_array(wrench_vertices, "wrench_vertices")
    if v.ndim == 1 and v.shape == (6,):
        v = v[None, :]
    if v.ndim != 2 or v.shape[1] != 6 or v.shape[0] < 1:
        raise ProblemError("wrench_vertices", f"expected shape (n_v, 6) with n_v >= 1, got {v.shape}")
    return v


def _check_rg(r_g: float) -> float:
    try:
        rg = float(r_g)
    except (TypeError, ValueError):
        raise ProblemError("r_g", f"must be a positive number, got {r_g!r}") from None
    if not np.isfinite(rg) or rg <= 0.0:
        raise ProblemError("r_g", f"must be a positive finite radius of gyration [m], got {rg}")
    return rg


def _threads(threads: Optional[int]) -> int:
    import numba

    if threads is None:
        return numba.get_num_threads()
    if int(threads) != threads or threads < 1:
        raise ProblemError("threads", f"must be a positive integer or None, got {threads!r}")
    return min(int(threads), numba.config.NUMBA_NUM_THREADS)


# --------------------------------------------------------------------------- normalization
def normalize_wrench_matrix(W: ArrayLike, r_g: float) -> np.ndarray:
    """Eq. 20: ``W_n = diag(I_3, I_3 / r_g) W``.

    Parameters
    ----------
    W : array_like, shape (..., 6, m)
        Wrench matrix (force rows [-], moment rows [m]).
    r_g : float
        Radius of gyration of the platform, ``r_g^2 = (1/m) sum ||b_i||^2`` [m].

    Returns
    -------
    ndarray, shape (..., 6, m)
        Dimensionless normalized wrench matrix.
    """
    Wn = np.array(W, dtype=np.float64, copy=True)
    Wn[..., 3:6, :] /= r_g
    return Wn


def normalize_wrench(w: ArrayLike, r_g: float) -> np.ndarray:
    """Eq. 21: ``w_n = diag(I_3, I_3 / r_g) w``; ``w`` of shape (..., 6) [N, N m] -> [N]."""
    wn = np.array(w, dtype=np.float64, copy=True)
    wn[..., 3:6] /= r_g
    return wn


@functools.lru_cache(maxsize=None)
def _complement_subsets(m: int) -> np.ndarray:
    """Complements T (m - 5 columns) of every 5-column subset S, shape (C(m, 5), m - 5)."""
    return np.array(list(itertools.combinations(range(m), m - 5)), dtype=np.int64).reshape(-1, m - 5)


# --------------------------------------------------------------------------- capacity margin
def capacity_margin(W: ArrayLike, tau_min: ArrayLike, tau_max: ArrayLike, wrench_vertices: ArrayLike,
                    r_g: float, *, threads: Optional[int] = None, sign_only: bool = False) -> np.ndarray:
    """Capacity margin of eq. 19 (with eqs. 20–21), fast compiled kernel.

    Hyperplane-shifting method, see :mod:`rcdpr.constraints._wrench_kernels`: for m <= 8 every
    5-column subset through the null-space (Gale dual) trick, for m > 8 the tree of shared
    column prefixes; agrees with :func:`capacity_margin_reference`.

    Parameters
    ----------
    W : array_like, shape (..., 6, m)
        Wrench matrices of eq. 3 (un-normalized), ``m >= 6``.
    tau_min, tau_max : array_like, shape (m,)
        Cable tension bounds of eq. 5 [N].
    wrench_vertices : array_like, shape (n_v, 6)
        Vertices ``w_e`` of the required external wrench set [N, N m] (weight included).
    r_g : float
        Radius of gyration of eqs. 20–21 [m].
    threads : int, optional
        Number of threads; default all numba threads. ``threads=1`` runs a serial kernel that
        never touches the parallel runtime: use it from worker processes / threads of your own
        pool (avoids oversubscription; also, unlike the ``omp``/``tbb`` layers — this
        environment resolves to ``omp``, where concurrent calls from several Python threads were
        checked to give identical results — numba's fallback ``workqueue`` layer must not be
        entered concurrently). Batches below 2048 poses (at m = 8; 2048 x 56 / C(m, 5) poses
        in general) always run serially.
    sign_only : bool
        For m > 8: stop at the first facet that a required wrench violates. A margin ``> 0``
        is still exact; a margin ``<= 0`` is then only an upper bound (still ``<= 0``, so the
        sign, i.e. wrench feasibility, is exact). For m <= 8 the exact margin is returned.

    Returns
    -------
    S : ndarray, shape (...)
        Capacity margin [N] (normalized units of eq. 21); ``> 0`` iff ``-w_e`` is in the
        available wrench set for every vertex (wrench feasible). ``-inf`` when ``rank W < 6``
        or a cable has zero length. An empty batch gives an empty result.

    Raises
    ------
    ProblemError
        Wrong shapes, non-finite values, ``tau_min > tau_max``, ``r_g <= 0``, bad ``threads``.
    """
    from rcdpr.constraints import _wrench_kernels as K

    Wa = _check_wrench_matrix(W)
    m = Wa.shape[-1]
    lo, hi = _check_bounds(tau_min, tau_max, m)
    verts = _check_vertices(wrench_vertices)
    rg = _check_rg(r_g)
    nthreads = _threads(threads)
    lead = Wa.shape[:-2]
    Wf = np.ascontiguousarray(Wa.reshape(-1, 6, m))  # normalized inside the kernel (eq. 20)
    X = np.ascontiguousarray(-normalize_wrench(verts, rg))
    n = Wf.shape[0]
    out = np.empty(n)
    if n == 0:
        return out.reshape(lead)
    serial = nthreads == 1 or n * math.comb(m, 5) < _PARALLEL_MIN_FACETS
    if m <= _SUBSET_KERNEL_MAX_M:
        subsets = _complement_subsets(m)
        if serial:
            K.margin_serial(Wf, 1.0 / rg, lo, hi, X, subsets, RANK_TOL, DEGENERATE_TOL, out)
        else:
            _run_parallel(K.margin_parallel, nthreads, (Wf, 1.0 / rg, lo, hi, X, subsets, RANK_TOL,
                                                        DEGENERATE_TOL, min(n, 8 * nthreads), out))
    elif serial:
        K.margin_tree_serial(Wf, 1.0 / rg, lo, hi, X, RANK_TOL, DEGENERATE_TOL, bool(sign_only), out)
    else:
        _run_parallel(K.margin_tree_parallel, nthreads, (Wf, 1.0 / rg, lo, hi, X, RANK_TOL, DEGENERATE_TOL,
                                                         bool(sign_only), min(n, 8 * nthreads), out))
    return out.reshape(lead)


def _run_parallel(kernel, nthreads, args):
    import numba

    previous = numba.get_num_threads()
    numba.set_num_threads(nthreads)
    try:
        kernel(*args)
    finally:
        numba.set_num_threads(previous)


def capacity_margin_reference(W: ArrayLike, tau_min: ArrayLike, tau_max: ArrayLike,
                              wrench_vertices: ArrayLike, r_g: float) -> np.ndarray:
    """Capacity margin of eq. 19 (eqs. 20–21), plain-numpy hyperplane-shifting reference.

    For every 5-column subset ``S`` of ``W_n`` the facet normal ``n`` is the left singular
    vector of ``W_n[:, S]`` with zero singular value (subsets with smallest singular value
    below ``DEGENERATE_TOL * ||W_n||_2`` span no facet and are skipped); the two parallel
    facets ``+-n . y <= d_+-`` have the offsets given by the support function of the
    zonotope, ``d_+ = sum_i max(c_i tau_max_i, c_i tau_min_i)`` with ``c = W_n^T n``. Vectorized
    over poses, one loop over the ``C(m, 5)`` subsets. Same parameters, return value and
    conventions as :func:`capacity_margin` (general ``m >= 6``).
    """
    Wa = _check_wrench_matrix(W)
    m = Wa.shape[-1]
    lo, hi = _check_bounds(tau_min, tau_max, m)
    verts = _check_vertices(wrench_vertices)
    rg = _check_rg(r_g)
    lead = Wa.shape[:-2]
    Wn = normalize_wrench_matrix(Wa, rg).reshape(-1, 6, m)
    X = -normalize_wrench(verts, rg)  # points to test, (n_v, 6)
    if Wn.shape[0] == 0:
        return np.empty(lead)
    sv = np.linalg.svd(Wn, compute_uv=False)  # (N, 6)
    full_rank = sv[:, 5] > RANK_TOL * sv[:, 0]
    zero_column = np.any(np.all(Wn[:, 0:3, :] == 0.0, axis=1), axis=1)
    out = np.full(Wn.shape[0], np.inf)
    for S in itertools.combinations(range(m), 5):
        U, s, _ = np.linalg.svd(Wn[:, :, list(S)])  # U (N, 6, 6), s (N, 5)
        normal = U[:, :, 5]  # unit normal orthogonal to the 5 columns
        facet = s[:, 4] > DEGENERATE_TOL * sv[:, 0]
        c = np.einsum("nk,nkm->nm", normal, Wn)
        d_plus = np.maximum(c * hi, c * lo).sum(axis=1)
        d_minus = np.maximum(-c * hi, -c * lo).sum(axis=1)
        q = normal @ X.T  # (N, n_v)
        dist = np.minimum(d_plus - q.max(axis=1), d_minus + q.min(axis=1))
        out = np.where(facet, np.minimum(out, dist), out)
    out[~full_rank | zero_column] = -np.inf
    return out.reshape(lead)


def wrench_feasible_lp(W: ArrayLike, tau_min: ArrayLike, tau_max: ArrayLike,
                       wrench_vertices: ArrayLike) -> np.ndarray:
    """Wrench feasibility by linear programming (reference, eq. 3 and eq. 5).

    One feasibility LP per pose and vertex (scipy ``linprog``, HiGHS): find ``tau`` with
    ``W tau = -w_e`` and ``tau_min <= tau <= tau_max``. Python loop over poses: for tests and
    benchmarks only.

    Parameters
    ----------
    W : array_like, shape (..., 6, m)
    tau_min, tau_max : array_like, shape (m,) [N]
    wrench_vertices : array_like, shape (n_v, 6) [N, N m]

    Returns
    -------
    ndarray of bool, shape (...)
        True where every vertex can be balanced.
    """
    from scipy.optimize import linprog

    Wa = _check_wrench_matrix(W)
    m = Wa.shape[-1]
    lo, hi = _check_bounds(tau_min, tau_max, m)
    verts = _check_vertices(wrench_vertices)
    flat = Wa.reshape(-1, 6, m)
    out = np.ones(flat.shape[0], dtype=bool)
    bounds = np.column_stack([lo, hi])
    for p in range(flat.shape[0]):
        for w in verts:
            res = linprog(np.zeros(m), A_eq=flat[p], b_eq=-w, bounds=bounds, method="highs")
            if res.status != 0:
                out[p] = False
                break
    return out.reshape(Wa.shape[:-2])


# --------------------------------------------------------------------------- tensions
def _check_tension_inputs(W, w_e, tau_min, tau_max):
    Wa = _check_wrench_matrix(W)
    m = Wa.shape[-1]
    lo, hi = _check_bounds(tau_min, tau_max, m)
    we = as_float_array(w_e, "w_e")
    if we.ndim < 1 or we.shape[-1] != 6:
        raise ProblemError("w_e", f"expected shape (6,) or (..., 6), got {we.shape}")
    lead = Wa.shape[:-2]
    if we.ndim > 1:
        try:
            lead = np.broadcast_shapes(lead, we.shape[:-1])
        except ValueError:
            raise ProblemError("w_e", f"leading shape {we.shape[:-1]} does not broadcast with "
                                      f"W {Wa.shape[:-2]}") from None
    return Wa, we, lo, hi, lead


def min_norm_tensions(W: ArrayLike, w_e: ArrayLike, tau_min: ArrayLike, tau_max: ArrayLike, *,
                      threads: Optional[int] = None) -> tuple[np.ndarray, np.ndarray]:
    """Tension distribution of minimum 2-norm (paper §2.2), fast compiled kernel.

    Solves ``min ||tau||_2  s.t.  W tau + w_e = 0  (eq. 3),  tau_min <= tau <= tau_max  (eq. 5)``.
    With ``k = m - 6 <= 2`` and ``rank W = 6``: ``tau = tau_p + Z lambda`` with the minimum-norm
    particular solution ``tau_p = -W^+ w_e`` and an orthonormal null-space basis ``Z``, so
    ``||tau||^2 = ||tau_p||^2 + ||lambda||^2`` and the answer is the point of the interval /
    convex polygon ``{lambda : tau_min <= tau_p + Z lambda <= tau_max}`` closest to the origin,
    found exactly (origin; else the feasible projections onto violated constraint lines;
    else the best feasible vertex). For ``k > 2`` (``m > 8``) and for rank-deficient but
    consistent systems (null space of dimension ``m - rank W``) the same least-distance
    problem is solved exactly by the Goldfarb–Idnani dual active-set method in the null-space
    coordinates (compiled, see :mod:`rcdpr.constraints._wrench_kernels`);
    rank-deficient inconsistent systems (no exact solution of eq. 3) have no solution.
    :func:`min_norm_tensions_qp` is the reference.

    Parameters
    ----------
    W : array_like, shape (..., 6, m)
        Wrench matrices of eq. 3 (un-normalized).
    w_e : array_like, shape (6,) or (..., 6)
        External wrench [N, N m], e.g. the nominal wrench (weight only); broadcasts with W.
    tau_min, tau_max : array_like, shape (m,)
        Tension bounds [N].
    threads : int, optional
        As for :func:`capacity_margin`.

    Returns
    -------
    tensions : ndarray, shape (..., m)
        Minimum-norm tensions [N]; rows of NaN where no distribution exists.
    exists : ndarray of bool, shape (...)
    """
    from rcdpr.constraints import _wrench_kernels as K

    Wa, we, lo, hi, lead = _check_tension_inputs(W, w_e, tau_min, tau_max)
    nthreads = _threads(threads)
    m = Wa.shape[-1]
    Wf = np.ascontiguousarray(np.broadcast_to(Wa, lead + (6, m)).reshape(-1, 6, m))
    if we.ndim == 1:
        B = np.ascontiguousarray(-we[None, :])
    else:
        B = np.ascontiguousarray(-np.broadcast_to(we, lead + (6,)).reshape(-1, 6))
    n = Wf.shape[0]
    tau = np.empty((n, m))
    status = np.empty(n, dtype=np.int8)
    if n:
        if nthreads == 1 or n < _PARALLEL_MIN_BATCH:
            K.tensions_serial(Wf, B, lo, hi, RANK_TOL, tau, status)
        else:
            _run_parallel(K.tensions_parallel, nthreads, (Wf, B, lo, hi, RANK_TOL, min(n, 8 * nthreads), tau, status))
    fb = np.flatnonzero(status == K.FALLBACK)
    if fb.size:
        wb = -B[0] if B.shape[0] == 1 else -B[fb]
        t_fb, e_fb = min_norm_tensions_qp(Wf[fb], wb, lo, hi)
        tau[fb] = t_fb
        status[fb] = np.where(e_fb, K.OK, K.INFEASIBLE)
    return tau.reshape(lead + (m,)), (status == K.OK).reshape(lead)


def min_norm_tensions_qp(W: ArrayLike, w_e: ArrayLike, tau_min: ArrayLike, tau_max: ArrayLike,
                         *, tol: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Tension distribution of minimum 2-norm by quadratic programming (general path).

    Same problem, parameters and returns as :func:`min_norm_tensions`, any ``m >= 6``:
    one OSQP problem per pose through qpsolvers (``P = I``, ``q = 0``, equality
    ``W tau = -w_e``, box bounds; tolerances 1e-10, polishing on). A returned solution is
    accepted only if ``||W tau + w_e||_inf <= tol * (1 + ||w_e||_inf + ||W||_inf ||tau_max||_inf)``;
    it is then clipped to the bounds. Python loop over poses: general but slow.
    """
    import scipy.sparse as sp
    from qpsolvers import solve_qp

    Wa, we, lo, hi, lead = _check_tension_inputs(W, w_e, tau_min, tau_max)
    m = Wa.shape[-1]
    Wf = np.broadcast_to(Wa, lead + (6, m)).reshape(-1, 6, m)
    wf = np.broadcast_to(we, lead + (6,)).reshape(-1, 6)
    n = Wf.shape[0]
    tau = np.full((n, m), np.nan)
    exists = np.zeros(n, dtype=bool)
    P = sp.eye(m, format="csc")
    q = np.zeros(m)
    scale_t = float(np.max(np.abs(np.concatenate([lo, hi])), initial=1.0))
    for p in range(n):
        if np.any(np.all(Wf[p, 0:3, :] == 0.0, axis=0)):
            continue  # zero-length cable: undefined direction (as in the fast kernel)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            x = solve_qp(P, q, A=sp.csc_matrix(Wf[p]), b=-wf[p], lb=lo, ub=hi, solver="osqp",
                         eps_abs=1e-10, eps_rel=1e-10, max_iter=200000, polishing=True, verbose=False)
        if x is None or not np.all(np.isfinite(x)):
            continue
        x = np.clip(x, lo, hi)
        resid = np.max(np.abs(Wf[p] @ x + wf[p]))
        if resid <= tol * (1.0 + np.max(np.abs(wf[p])) + np.max(np.abs(Wf[p])) * scale_t):
            tau[p] = x
            exists[p] = True
    return tau.reshape(lead + (m,)), exists.reshape(lead)
