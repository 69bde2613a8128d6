"""The fixed conventions every module shares (DESIGN "Conventions"): units, wheel order, angles.

Plain Python and NumPy only, so every layer can import it; :func:`wrap_angle` is also
compiled for the solver's kernels (``realtime.solver.angles``).
"""

from __future__ import annotations

import math

KMH = 1.0 / 3.6  # m/s per km/h: speed_kmh * KMH is m/s, speed / KMH is km/h
WHEEL_NAMES = ("FL", "FR", "RL", "RR")  # wheel order everywhere, index 0..3
TAU = 2.0 * math.pi


def wrap_angle(angle):
    """``angle`` (rad; a float or a NumPy array) wrapped into ``[-pi, pi)``.

    Both ends of a half turn come out as ``-pi``. The difference of two headings wrapped
    this way is the shortest turn from one to the other.
    """
    return (angle + math.pi) % TAU - math.pi
