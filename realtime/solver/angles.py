"""Angle helpers compiled for numba kernels; the one copy is ``realtime.model.conventions``."""

from __future__ import annotations

from numba import njit

from realtime.model.conventions import wrap_angle as _wrap_angle

wrap_angle = njit(cache=True, inline="always")(_wrap_angle)
