"""Angle helpers compiled for numba kernels; the one copy is ``realtime.model.conventions``."""

from __future__ import annotations

import math

from numba import njit

from realtime.model.conventions import TAU
from realtime.model.conventions import wrap_angle as _wrap_angle

_wrap_any = njit(cache=True, inline="always")(_wrap_angle)


@njit(cache=True, inline="always")
def wrap_angle(angle: float) -> float:
    """:func:`realtime.model.conventions.wrap_angle` of one float, bit for bit. An angle
    already within half a turn skips the modulo (a library call), which would return its
    shifted value as it is; the kernels' angles nearly always are."""
    shifted = angle + math.pi
    if 0.0 <= shifted < TAU:
        return shifted - math.pi
    return _wrap_any(angle)
