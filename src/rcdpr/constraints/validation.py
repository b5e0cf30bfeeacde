"""Input checks shared by the batched kernels' public wrappers.

Every check raises :class:`rcdpr.errors.ProblemError` naming the argument, so a bad array never
reaches a compiled kernel (where it would give NaN or a crash instead of a message).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from rcdpr.errors import ProblemError


def as_float_array(value: ArrayLike, name: str) -> np.ndarray:
    """``value`` as a float64 array; ProblemError if it is not numeric or not finite."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ProblemError(name, f"must be an array of numbers ({exc})") from None
    if not np.all(np.isfinite(arr)):
        raise ProblemError(name, "contains NaN or infinite values")
    return arr


def points(name: str, a: ArrayLike, *, trailing=(3,)) -> np.ndarray:
    """``a`` as a float array of shape ``(..., *trailing)``, finite; ProblemError naming ``name``."""
    a = np.asarray(a, dtype=float)
    if a.ndim < len(trailing) or a.shape[a.ndim - len(trailing):] != tuple(trailing):
        raise ProblemError(name, f"expected shape (..., {', '.join(map(str, trailing))}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ProblemError(name, "contains NaN or inf")
    return a


def segments(p0: ArrayLike, p1: ArrayLike, names=("p0", "p1")) -> tuple[np.ndarray, np.ndarray]:
    """Segment end points ``(..., 3)``, finite, broadcast together; ProblemError naming them."""
    p0 = points(names[0], p0)
    p1 = points(names[1], p1)
    try:
        p0, p1 = np.broadcast_arrays(p0, p1)
    except ValueError:
        raise ProblemError(names[1], f"shape {p1.shape} does not broadcast with {names[0]} {p0.shape}") from None
    return p0, p1
