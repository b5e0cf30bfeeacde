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
