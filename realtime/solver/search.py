"""Binary search in sorted tables, shared by the compiled solver kernels."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def bracket(values: np.ndarray, n: int, x: float) -> int:
    """Index i with ``values[i] <= x < values[i + 1]`` in sorted ``values[:n]``, clipped
    to [0, n - 2], so (i, i + 1) always names an interval to interpolate in."""
    lo, hi = 0, n - 1
    if x >= values[n - 1]:
        return n - 2
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if values[mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo
