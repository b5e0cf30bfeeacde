"""Elasto-static model of the platform: stiffness matrix and pose errors (paper §2.3, §3.5.4).

The stiffness matrix ``K`` of eq. 4 (``delta w_e = K delta p``) is the one of Behzadipour &
Khajepour (2006), paper ref. [27]. It is defined here precisely as

    K = - d w_c / d p ,   w_c(p) = sum_i T_i(p) [u_i; r_i x u_i]

the derivative of the wrench of the cables, each modelled as a straight spring with
``T_i = k_i (l_i - l0_i)`` whose rest length makes ``T_i = tau_i`` at the nominal pose, with
respect to ``p = [t; phi]``, ``t`` the platform position and ``phi`` a small rotation applied as
``R = exp([phi]x) R0`` (``phi`` in the base frame). The closed form, derived in
``docs/elastostatics.md`` (eqs. S1-S6), is, per cable (``c_i = r_i x u_i``, ``g_i = tau_i / l_i``):

    K_tt = k u u^T + g (I - u u^T)
    K_tp = k u c^T - g ([r]x + u c^T)
    K_pt = K_tp^T = k c u^T + g ([r]x - c u^T)
    K_pp = k c c^T + g ((r.r) I - r r^T - c c^T) + tau ((u.r) I - r u^T)

``k_i`` is ``dT_i/dl_i`` at the nominal pose. For a constant cable stiffness it is the given
``k_i``; for the ``E A / l`` model with ``T = E A (l - l0) / l0`` it is ``E A / l0 =
(E A + tau) / l`` (:func:`ea_axial_stiffness`), not ``E A / l``; the two differ by the relative
amount ``tau / (E A)`` (< 0.5 % for the paper's cables).

A cable at zero tension is still a straight taut spring: its axial term stays, its
tension-dependent terms vanish.

Pose errors (eqs. 4, 8, 9): ``delta p = K^{-1} delta w`` for every vertex of the process-wrench
box (weight excluded). A singular or ill-conditioned ``K`` (reciprocal 1-norm condition number
below ``rcond_min``) gives ``inf`` errors.

:func:`stiffness_pose_errors` fuses both steps in a compiled kernel
(:mod:`rcdpr.constraints._stiffness_kernels`) for the feasibility map; the numpy functions
:func:`stiffness_matrix` and :func:`pose_errors` are the reference it is tested against.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from rcdpr.errors import ProblemError

#: Default threshold on the reciprocal 1-norm condition number of K below which K counts as
#: singular and the pose errors are ``inf``.
RCOND_MIN = 1e-12


class PoseErrors(NamedTuple):
    """Pose errors of eq. 4 over the process-wrench vertices (unpacks like a 4-tuple).

    Attributes
    ----------
    position_error : ndarray, shape (...,)
        Largest ``||delta t||_2`` over the vertices [m].
    orientation_error : ndarray, shape (...,)
        Largest ``||delta phi||_2`` over the vertices [rad].
    max_abs_dt : ndarray, shape (..., 3)
        Largest ``|delta t_x|, |delta t_y|, |delta t_z|`` over the vertices [m] (eq. 8).
    max_abs_dphi : ndarray, shape (..., 3)
        Largest ``|delta phi_x|, |delta phi_y|, |delta phi_z|`` over the vertices [rad] (eq. 9).
    """

    position_error: np.ndarray
    orientation_error: np.ndarray
    max_abs_dt: np.ndarray
    max_abs_dphi: np.ndarray


# ----------------------------------------------------------------------------- validation
def _geometry_arrays(geometry):
    """(r, unit, length) from a CableGeometry-like object or a 3-tuple, validated."""
    if isinstance(geometry, tuple) and len(geometry) == 3:
        r, unit, length = geometry
    elif all(hasattr(geometry, a) for a in ("r", "unit", "length")):
        r, unit, length = geometry.r, geometry.unit, geometry.length
    else:
        raise ProblemError("geometry", "expected an object with attributes r, unit, length "
                                       "(rcdpr.constraints.statics.CableGeometry) or a tuple (r, unit, length)")
    r = np.asarray(r, dtype=float)
    unit = np.asarray(unit, dtype=float)
    length = np.asarray(length, dtype=float)
    if r.ndim < 2 or r.shape[-1] != 3:
        raise ProblemError("geometry.r", f"expected shape (..., m, 3), got {r.shape}")
    if unit.shape != r.shape:
        raise ProblemError("geometry.unit", f"expected shape {r.shape} like geometry.r, got {unit.shape}")
    if length.shape != r.shape[:-1]:
        raise ProblemError("geometry.length", f"expected shape {r.shape[:-1]}, got {length.shape}")
    for name, a in (("r", r), ("unit", unit), ("length", length)):
        if not np.all(np.isfinite(a)):
            raise ProblemError(f"geometry.{name}", "contains NaN or inf")
    if np.any(length <= 0.0):
        raise ProblemError("geometry.length", "cable lengths must be > 0 (platform point on an exit point)")
    return r, unit, length


def _per_cable(name, a, shape, *, allow_nan=False):
    """Broadcast a per-cable array (..., m) to ``shape`` and validate it."""
    a = np.asarray(a, dtype=float)
    try:
        a = np.broadcast_to(a, shape)
    except ValueError:
        raise ProblemError(name, f"expected shape broadcastable to {shape}, got {a.shape}") from None
    bad = ~np.isfinite(a)
    if allow_nan:
        bad &= ~np.isnan(a)
    if np.any(bad):
        raise ProblemError(name, "contains NaN or inf" if not allow_nan else "contains inf")
    return a


def _validate_tensions_k(tensions, k, shape):
    tensions = _per_cable("tensions", tensions, shape, allow_nan=True)
    if np.any(tensions < -1e-9 * (1.0 + np.nanmax(np.abs(tensions), initial=0.0))):
        raise ProblemError("tensions", "cable tensions must be >= 0 (cables can only pull, eq. 5)")
    k = _per_cable("k", k, shape)
    if np.any(k <= 0.0):
        raise ProblemError("k", "cable stiffness must be > 0 [N/m]")
    return tensions, k


def _validate_vertices(process_vertices):
    v = np.asarray(process_vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 6 or v.shape[0] < 1:
        raise ProblemError("process_vertices", f"expected shape (n_pv >= 1, 6), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ProblemError("process_vertices", "contains NaN or inf")
    return v


# ----------------------------------------------------------------------------- public API
def ea_axial_stiffness(lengths: ArrayLike, tensions: ArrayLike, ea: ArrayLike) -> np.ndarray:
    """Axial stiffness ``dT/dl`` of the ``E A / l`` cable model at the nominal pose.

    With ``T = E A (l - l0) / l0`` and ``l0`` such that ``T = tau`` at length ``l``,
    ``dT/dl = E A / l0 = (E A + tau) / l``. Feed the result as ``k`` to
    :func:`stiffness_matrix` to get the exact derivative of that spring model.

    Parameters
    ----------
    lengths : array_like, shape (..., m)
        Cable lengths ``l_i`` at the nominal pose [m], > 0.
    tensions : array_like, shape (..., m)
        Nominal tensions ``tau_i`` [N].
    ea : array_like, shape (m,) or scalar
        Axial rigidity ``E A`` of the cables [N].

    Returns
    -------
    k : ndarray, shape (..., m)
        Axial stiffness [N/m].
    """
    lengths = np.asarray(lengths, dtype=float)
    if np.any(~np.isfinite(lengths)) or np.any(lengths <= 0):
        raise ProblemError("lengths", "cable lengths must be finite and > 0")
    ea = np.asarray(ea, dtype=float)
    if np.any(~np.isfinite(ea)) or np.any(ea <= 0):
        raise ProblemError("ea", "E A must be finite and > 0 [N]")
    tensions = np.asarray(tensions, dtype=float)
    return (ea + tensions) / lengths


def stiffness_matrix(geometry, tensions: ArrayLike, k: ArrayLike) -> np.ndarray:
    """Stiffness matrix ``K = -d w_c / d p`` of the cable-spring model (eq. 4, ref. [27]).

    Parameters
    ----------
    geometry : CableGeometry or tuple (r, unit, length)
        ``r`` (..., m, 3): ``R b_i`` in the base frame [m]; ``unit`` (..., m, 3): unit vectors
        from ``B_i`` to ``A_i``; ``length`` (..., m): cable lengths [m], > 0.
    tensions : array_like, shape (..., m)
        Nominal cable tensions ``tau_i >= 0`` [N]. NaN (no tension distribution) is allowed and
        gives NaN rows of ``K`` for that pose.
    k : array_like, shape (..., m) or (m,)
        Axial stiffness ``dT_i/dl_i`` [N/m] (constant ``k_i``, or :func:`ea_axial_stiffness`).

    Returns
    -------
    K : ndarray, shape (..., 6, 6)
        Stiffness matrix in the base frame, pose ``p = [t; phi]`` with ``R = exp([phi]x) R0``
        [N/m, N/rad, N m/m, N m/rad]. Not symmetric in general (the ``tau (u.r) I - tau r u^T``
        term of the rotational block).
    """
    r, u, length = _geometry_arrays(geometry)
    tau, k = _validate_tensions_k(tensions, k, length.shape)
    c = np.cross(r, u)
    g = tau / length
    eye = np.eye(3)
    uu = u[..., :, None] * u[..., None, :]
    cc = c[..., :, None] * c[..., None, :]
    uc = u[..., :, None] * c[..., None, :]
    rr = r[..., :, None] * r[..., None, :]
    ru = r[..., :, None] * u[..., None, :]
    rx = np.zeros(r.shape + (3,))
    rx[..., 0, 1], rx[..., 0, 2] = -r[..., 2], r[..., 1]
    rx[..., 1, 0], rx[..., 1, 2] = r[..., 2], -r[..., 0]
    rx[..., 2, 0], rx[..., 2, 1] = -r[..., 1], r[..., 0]
    kk, gg, tt = k[..., None, None], g[..., None, None], tau[..., None, None]
    ktt = kk * uu + gg * (eye - uu)
    ktp = kk * uc - gg * (rx + uc)
    kpp = (kk * cc + gg * (np.sum(r * r, -1)[..., None, None] * eye - rr - cc)
           + tt * (np.sum(u * r, -1)[..., None, None] * eye - ru))
    K = np.empty(length.shape[:-1] + (6, 6))
    K[..., :3, :3] = ktt.sum(-3)
    K[..., :3, 3:] = ktp.sum(-3)
    K[..., 3:, :3] = np.swapaxes(ktp, -1, -2).sum(-3)
    K[..., 3:, 3:] = kpp.sum(-3)
    return K


def pose_errors(K: ArrayLike, process_vertices: ArrayLike, *, rcond_min: float = RCOND_MIN) -> PoseErrors:
    """Pose errors ``delta p = K^{-1} delta w`` over the process-wrench vertices (eqs. 4, 8, 9).

    Parameters
    ----------
    K : array_like, shape (..., 6, 6)
        Stiffness matrices (:func:`stiffness_matrix`).
    process_vertices : array_like, shape (n_pv, 6)
        Vertices of the process-wrench box, weight excluded
        (``Task.process_wrench_vertices()``), [N, N m].
    rcond_min : float
        ``K`` with reciprocal 1-norm condition number ``1 / (||K||_1 ||K^{-1}||_1)`` below this
        counts as singular: its errors are ``inf``.

    Returns
    -------
    PoseErrors
        ``position_error`` (...,) [m], ``orientation_error`` (...,) [rad], ``max_abs_dt``
        (..., 3) [m], ``max_abs_dphi`` (..., 3) [rad]. ``inf`` where ``K`` is singular or
        ill-conditioned, NaN where ``K`` contains NaN (undefined tensions).
    """
    K = np.asarray(K, dtype=float)
    if K.ndim < 2 or K.shape[-2:] != (6, 6):
        raise ProblemError("K", f"expected shape (..., 6, 6), got {K.shape}")
    if np.any(np.isinf(K)):
        raise ProblemError("K", "contains inf")
    v = _validate_vertices(process_vertices)
    batch = K.shape[:-2]
    Kf = K.reshape(-1, 6, 6)
    nan = np.any(np.isnan(Kf), axis=(-1, -2))
    Ks = np.where(nan[:, None, None], np.eye(6), Kf)
    # SVD never raises on a finite singular matrix; the inverse from it gives the exact 1-norm
    # condition number (same criterion as the compiled kernel, which uses Gauss-Jordan).
    U, s, Vt = np.linalg.svd(Ks)
    pos = s[:, -1] > 0.0
    sinv = np.where(pos[:, None], 1.0 / np.where(s > 0, s, 1.0), 0.0)
    Kinv = np.einsum("nji,nj,nkj->nik", Vt, sinv, U)
    norm1 = np.abs(Ks).sum(axis=-2).max(axis=-1)
    norm1_inv = np.abs(Kinv).sum(axis=-2).max(axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        rcond = np.where(pos, 1.0 / (norm1 * norm1_inv), 0.0)
    singular = ~(rcond >= rcond_min)
    dp = np.einsum("nij,vj->nvi", Kinv, v)  # (n, n_pv, 6)
    dt, dphi = dp[..., :3], dp[..., 3:]
    out = [np.linalg.norm(dt, axis=-1).max(-1), np.linalg.norm(dphi, axis=-1).max(-1),
           np.abs(dt).max(-2), np.abs(dphi).max(-2)]
    for a in out:
        a[singular] = np.inf
        a[nan] = np.nan
    return PoseErrors(out[0].reshape(batch), out[1].reshape(batch),
                      out[2].reshape(batch + (3,)), out[3].reshape(batch + (3,)))


def pose_error_ok(max_abs_dt: ArrayLike, max_abs_dphi: ArrayLike, dt_max: ArrayLike,
                  dphi_max: ArrayLike) -> np.ndarray:
    """Pose-error constraint of eqs. 8-9: every per-axis error within its threshold.

    Parameters
    ----------
    max_abs_dt : array_like, shape (..., 3)
        Largest ``|delta t|`` per axis of ``F_b`` over the process vertices [m].
    max_abs_dphi : array_like, shape (..., 3)
        Largest ``|delta phi|`` per axis [rad].
    dt_max : array_like, shape (3,)
        Thresholds ``delta t_c`` of eq. 8 [m], >= 0.
    dphi_max : array_like, shape (3,)
        Thresholds ``delta phi_c`` of eq. 9 [rad], >= 0.

    Returns
    -------
    ok : ndarray of bool, shape (...,)
        ``True`` where eqs. 8 and 9 hold; ``False`` for ``inf`` or NaN errors.
    """
    dt = np.asarray(max_abs_dt, dtype=float)
    dphi = np.asarray(max_abs_dphi, dtype=float)
    if dt.ndim < 1 or dt.shape[-1] != 3:
        raise ProblemError("max_abs_dt", f"expected shape (..., 3), got {dt.shape}")
    if dphi.shape != dt.shape:
        raise ProblemError("max_abs_dphi", f"expected shape {dt.shape}, got {dphi.shape}")
    thresholds = []
    for name, a in (("dt_max", dt_max), ("dphi_max", dphi_max)):
        a = np.asarray(a, dtype=float)
        if a.shape != (3,):
            raise ProblemError(name, f"expected shape (3,), got {a.shape}")
        if not np.all(np.isfinite(a)) or np.any(a < 0):
            raise ProblemError(name, "thresholds must be finite and >= 0")
        thresholds.append(a)
    return np.all(dt <= thresholds[0], axis=-1) & np.all(dphi <= thresholds[1], axis=-1)


def stiffness_pose_errors(geometry, tensions: ArrayLike, k: ArrayLike, process_vertices: ArrayLike,
                          *, rcond_min: float = RCOND_MIN, backend: str = "numba",
                          parallel: bool = True) -> PoseErrors:
    """Fused :func:`stiffness_matrix` + :func:`pose_errors` for many poses (eqs. 4, 8, 9).

    Parameters
    ----------
    geometry, tensions, k
        As in :func:`stiffness_matrix`, batch shape (...,).
    process_vertices : array_like, shape (n_pv, 6)
        As in :func:`pose_errors`.
    rcond_min : float
        As in :func:`pose_errors`.
    backend : {"numba", "numpy"}
        ``"numba"``: compiled kernel, no per-pose allocation; ``"numpy"``: the reference.
    parallel : bool
        Numba only: spread the poses over the numba threads (``prange``); ``False`` runs on
        the calling thread.

    Returns
    -------
    PoseErrors
        As in :func:`pose_errors`.
    """
    if backend == "numpy":
        return pose_errors(stiffness_matrix(geometry, tensions, k), process_vertices,
                           rcond_min=rcond_min)
    if backend != "numba":
        raise ProblemError("backend", f"expected 'numba' or 'numpy', got {backend!r}")
    from rcdpr.constraints import _stiffness_kernels as kern

    r, u, length = _geometry_arrays(geometry)
    tau, k = _validate_tensions_k(tensions, k, length.shape)
    v = _validate_vertices(process_vertices)
    batch, m = length.shape[:-1], length.shape[-1]
    n = int(np.prod(batch, dtype=np.int64))
    pos = np.empty(n)
    ori = np.empty(n)
    dt = np.empty((n, 3))
    dphi = np.empty((n, 3))
    fn = kern.pose_errors_parallel if parallel else kern.pose_errors_serial
    fn(np.ascontiguousarray(r.reshape(n, m, 3)), np.ascontiguousarray(u.reshape(n, m, 3)),
       np.ascontiguousarray(length.reshape(n, m)), np.ascontiguousarray(tau.reshape(n, m)),
       np.ascontiguousarray(k.reshape(n, m)), np.ascontiguousarray(v), float(rcond_min),
       pos, ori, dt, dphi)
    return PoseErrors(pos.reshape(batch), ori.reshape(batch), dt.reshape(batch + (3,)),
                      dphi.reshape(batch + (3,)))
