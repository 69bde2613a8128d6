"""Timing (the path step): travel distance along the path as a function of time.

A monotone cubic Hermite curve s(t) through (t_i, S_i), S_i the travel distance at key i.
Slopes follow Fritsch and Butland's weighted harmonic mean and are clamped to three times
the neighbouring secants, so the curve never runs backwards (Fritsch-Carlson); they are
zero at holds, at changes of direction (cusps) and at the first and last key (a vehicle
starts and ends at rest) and pinned where a key gives ``speed_kmh``. Unlike the thesis's
parametric path step, speed here does not depend on how the Bezier is parametrised.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from realtime.solver.search import bracket


@njit(cache=True)
def build_slopes(times: np.ndarray, dist: np.ndarray, direction: np.ndarray,
                 pinned: np.ndarray, count: int, slope: np.ndarray) -> None:
    """Speeds (m/s, >= 0) at ``count`` keys; ``pinned`` is NaN where free."""
    for i in range(count):
        slope[i] = 0.0
    for i in range(1, count - 1):
        ha, hb = times[i] - times[i - 1], times[i + 1] - times[i]
        a, b = (dist[i] - dist[i - 1]) / ha, (dist[i + 1] - dist[i]) / hb
        if a > 0 and b > 0 and direction[i - 1] == direction[i]:
            w1, w2 = 2 * hb + ha, hb + 2 * ha
            slope[i] = (w1 + w2) / (w1 / a + w2 / b)
    for i in range(count):
        if not math.isnan(pinned[i]):
            slope[i] = pinned[i]
        cap = 1e300
        if i > 0:
            cap = min(cap, 3 * (dist[i] - dist[i - 1]) / (times[i] - times[i - 1]))
        if i < count - 1:
            cap = min(cap, 3 * (dist[i + 1] - dist[i]) / (times[i + 1] - times[i]))
        if 0 < i < count - 1 and direction[i - 1] != direction[i]:
            cap = 0.0
        slope[i] = max(0.0, min(slope[i], cap))


@njit(cache=True)
def hermite(t: float, times: np.ndarray, dist: np.ndarray, slope: np.ndarray,
            count: int) -> tuple:
    """Distance, speed, acceleration and segment at time t; holds outside the keys."""
    if t < times[0]:
        return dist[0], 0.0, 0.0, 0
    if t > times[count - 1]:
        return dist[count - 1], 0.0, 0.0, count - 2
    lo = bracket(times, count, t)
    h = times[lo + 1] - times[lo]
    x = (t - times[lo]) / h
    s0, s1 = dist[lo], dist[lo + 1]
    m0, m1 = slope[lo] * h, slope[lo + 1] * h
    x2, x3 = x * x, x * x * x
    s = (2 * x3 - 3 * x2 + 1) * s0 + (x3 - 2 * x2 + x) * m0 + (-2 * x3 + 3 * x2) * s1 \
        + (x3 - x2) * m1
    v = ((6 * x2 - 6 * x) * s0 + (3 * x2 - 4 * x + 1) * m0 + (-6 * x2 + 6 * x) * s1
         + (3 * x2 - 2 * x) * m1) / h
    a = ((12 * x - 6) * s0 + (6 * x - 4) * m0 + (-12 * x + 6) * s1 + (6 * x - 2) * m1) / (h * h)
    return s, v, a, lo


def evaluate_timing(t: np.ndarray, times: np.ndarray, dist: np.ndarray,
                    slope: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance and speed at times t (for tests and tools; the solver calls the kernel)."""
    out = np.array([hermite(float(x), times, dist, slope, len(times))[:2] for x in t])
    return out[:, 0], out[:, 1]
