"""Inverse kinematics and static model of a cable-driven parallel robot (paper §2.1–2.2).

Cables are straight segments from the platform anchor ``B_i = t + R b_i^p`` to the exit point
``A_i`` (§2.1, ``l_i = ||a_i^b - t - R b_i^p||_2``). The cables balance the external wrench
through eq. 3, ``W tau + w_e = 0``, with the wrench matrix ``W`` whose ``i``-th column is the
unit wrench ``[u_i; (R b_i^p) x u_i]`` of cable ``i`` (``u_i`` points from ``B_i`` to ``A_i``,
i.e. a positive tension pulls the platform towards the exit point).

Everything is batched over arbitrary leading dimensions, which broadcast against each other.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from rcdpr.errors import ProblemError
from rcdpr.constraints.validation import as_float_array

#: Cables shorter than this [m] have no defined direction: their unit vector is set to zero
#: (and :func:`rcdpr.constraints.wrench.capacity_margin` then reports ``-inf``).
MIN_CABLE_LENGTH = 1e-12


class CableGeometry(NamedTuple):
    """Cable vectors of a batch of poses (paper §2.1).

    Attributes
    ----------
    r : ndarray, shape (..., m, 3)
        ``R b_i^p``: platform anchors relative to the platform origin, base frame [m].
    vec : ndarray, shape (..., m, 3)
        ``A_i - B_i``: cable vectors from the platform anchor to the exit point [m].
    length : ndarray, shape (..., m)
        Cable lengths ``l_i = ||A_i - B_i||_2`` [m].
    unit : ndarray, shape (..., m, 3)
        Unit vectors ``u_i = (A_i - B_i) / l_i``; exactly zero where ``l_i <= 1e-12 m``.
    """

    r: np.ndarray
    vec: np.ndarray
    length: np.ndarray
    unit: np.ndarray


def _check_trailing(arr: np.ndarray, name: str, trailing: tuple, text: str) -> None:
    nd = len(trailing)
    if arr.ndim < nd or any(t is not None and s != t for s, t in zip(arr.shape[arr.ndim - nd:], trailing)):
        raise ProblemError(name, f"expected shape {text}, got {arr.shape}")


def cable_geometry(exit_points: ArrayLike, positions: ArrayLike, rotations: ArrayLike,
                   anchors: ArrayLike) -> CableGeometry:
    """Cable vectors, lengths and unit vectors (inverse kinematics, paper §2.1).

    Parameters
    ----------
    exit_points : array_like, shape (..., m, 3)
        Exit points ``a_i^b`` in the base frame [m].
    positions : array_like, shape (..., 3)
        Platform positions ``t`` (centre of mass, origin of ``F_p``) in the base frame [m].
    rotations : array_like, shape (..., 3, 3)
        Platform orientations ``R`` (base-from-platform rotation matrices).
    anchors : array_like, shape (m, 3)
        Platform anchors ``b_i^p`` in the platform frame [m] (eqs. 25–32 for the case study).

    Returns
    -------
    CableGeometry
        Fields of shape ``(..., m, 3)`` / ``(..., m)`` where ``...`` is the broadcast of the
        leading dimensions of ``exit_points[..., :, :]``, ``positions[..., :]`` and
        ``rotations[..., :, :]``.

    Raises
    ------
    ProblemError
        Wrong trailing shapes, non-broadcastable leading shapes, non-finite values.
    """
    b = as_float_array(anchors, "anchors")
    if b.ndim != 2 or b.shape[1] != 3:
        raise ProblemError("anchors", f"expected shape (m, 3), got {b.shape}")
    m = b.shape[0]
    a = as_float_array(exit_points, "exit_points")
    _check_trailing(a, "exit_points", (m, 3), f"(..., {m}, 3) (m = {m} anchors)")
    t = as_float_array(positions, "positions")
    _check_trailing(t, "positions", (3,), "(..., 3)")
    rot = as_float_array(rotations, "rotations")
    _check_trailing(rot, "rotations", (3, 3), "(..., 3, 3)")
    try:
        lead = np.broadcast_shapes(a.shape[:-2], t.shape[:-1], rot.shape[:-2])
    except ValueError:
        raise ProblemError("positions", f"leading shapes do not broadcast: exit_points {a.shape}, "
                           f"positions {t.shape}, rotations {rot.shape}") from None
    # r_i = R b_i, (..., m, 3)
    r = np.einsum("...jk,ik->...ij", rot, b)
    vec = a - t[..., None, :] - r
    vec = np.broadcast_to(vec, lead + (m, 3))
    r = np.broadcast_to(r, lead + (m, 3))
    length = np.sqrt(np.einsum("...k,...k->...", vec, vec))
    ok = length > MIN_CABLE_LENGTH
    unit = np.divide(vec, length[..., None], out=np.zeros(lead + (m, 3)), where=ok[..., None])
    return CableGeometry(r=np.ascontiguousarray(r), vec=np.ascontiguousarray(vec), length=length, unit=unit)


def wrench_matrix(unit: ArrayLike, r: ArrayLike) -> np.ndarray:
    """Wrench matrix ``W`` of eq. 3 (``W tau + w_e = 0``).

    Parameters
    ----------
    unit : array_like, shape (..., m, 3)
        Cable unit vectors ``u_i`` (from ``B_i`` to ``A_i``), base frame.
    r : array_like, shape (..., m, 3)
        ``R b_i^p``, base frame [m]. Leading dimensions broadcast against ``unit``.

    Returns
    -------
    W : ndarray, shape (..., 6, m)
        Column ``i`` is ``[u_i; r_i x u_i]`` (force [-], moment about the platform origin [m]).
        C-contiguous.

    Raises
    ------
    ProblemError
        Wrong trailing shapes, mismatched ``m``, non-finite values.
    """
    u = as_float_array(unit, "unit")
    _check_trailing(u, "unit", (None, 3), "(..., m, 3)")
    rr = as_float_array(r, "r")
    _check_trailing(rr, "r", (u.shape[-2], 3), f"(..., {u.shape[-2]}, 3) like `unit`")
    try:
        lead = np.broadcast_shapes(u.shape[:-2], rr.shape[:-2])
    except ValueError:
        raise ProblemError("r", f"leading shapes do not broadcast: unit {u.shape}, r {rr.shape}") from None
    m = u.shape[-2]
    out = np.empty(lead + (6, m))
    out[..., 0:3, :] = np.swapaxes(u, -1, -2)
    out[..., 3:6, :] = np.swapaxes(np.cross(rr, u), -1, -2)
    return out
