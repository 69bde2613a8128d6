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


@njit(cache=True, inline="always")
def hermite(t: float, times: np.ndarray, dist: np.ndarray, slope: np.ndarray,
            count: int) -> tuple:
    """Distance, speed, acceleration and segment at time t; holds outside the keys."""
    if t < times[0]:
        return dist[0], 0.0, 0.0, 0
    if t > times[count - 1]:
        return dist[count - 1], 0.0, 0.0, count - 2
    return _hermite_in(t, bracket(times, count, t), times, dist, slope)


@njit(cache=True, inline="always")
def _hermite_in(t: float, lo: int, times: np.ndarray, dist: np.ndarray,
                slope: np.ndarray) -> tuple:
    """:func:`hermite` at a time t within the keys, in the interval from key ``lo``."""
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


@njit(cache=True, inline="always")
def _bezier(u: float, p: float, q: float) -> tuple:
    """The unit cubic Bezier 0, p, 1 - q, 1 at u: value, first and second derivative."""
    w = 1.0 - u
    value = 3.0 * p * u * w * w + 3.0 * (1.0 - q) * u * u * w + u * u * u
    first = 3.0 * (p * w * w + 2.0 * (1.0 - p - q) * u * w + q * u * u)
    second = 6.0 * ((1.0 - q - 2.0 * p) * w + (2.0 * q - 1.0 + p) * u)
    return value, first, second


@njit(cache=True, inline="always")
def eased(t: float, times: np.ndarray, dist: np.ndarray, slope: np.ndarray,
          ease_in: np.ndarray, ease_out: np.ndarray, count: int) -> tuple:
    """:func:`hermite` with the keys' eases (NaN: the plain curve, exactly :func:`hermite`).

    A segment from key i to i + 1 is a cubic Bezier in (time, distance) whose handles leave
    key i along its speed for ``ease_out[i]`` of the segment's time and reach key i + 1
    along its speed over the last ``ease_in[i + 1]`` (graph editors' weighted tangents; a
    third each is the Hermite curve). The keys' times, distances and speeds stay, so speed
    stays continuous; a longer handle keeps the speed near the key's for longer. Handles
    sharing more than the whole segment are scaled to fit, and shortened where the curve
    would otherwise run backwards (the Bezier's distance must not decrease).
    """
    if t < times[0] or t > times[count - 1]:
        return hermite(t, times, dist, slope, count)
    lo = bracket(times, count, t)
    a, b = ease_out[lo], ease_in[lo + 1]
    h, ds = times[lo + 1] - times[lo], dist[lo + 1] - dist[lo]
    if (math.isnan(a) and math.isnan(b)) or ds <= 0.0:
        return _hermite_in(t, lo, times, dist, slope)
    a = 1.0 / 3.0 if math.isnan(a) else a
    b = 1.0 / 3.0 if math.isnan(b) else b
    if a + b > 1.0:
        a, b = a / (a + b), b / (a + b)
    p, q = a * slope[lo] * h / ds, b * slope[lo + 1] * h / ds  # shares of the distance
    excess = p + q - math.sqrt(p * q)  # the Bezier's distance is monotone while <= 1
    if excess > 1.0:
        a, b, p, q = a / excess, b / excess, p / excess, q / excess
    x = (t - times[lo]) / h
    # u with time(u) = x: Newton, kept inside a shrinking bracket (time(u) increases).
    u, u_lo, u_hi = x, 0.0, 1.0
    for _ in range(40):
        value, first, _ = _bezier(u, a, b)
        miss = value - x
        if abs(miss) < 1e-13:
            break
        if miss > 0.0:
            u_hi = u
        else:
            u_lo = u
        step = u - miss / first
        u = step if u_lo < step < u_hi else 0.5 * (u_lo + u_hi)
    _, tu, tuu = _bezier(u, a, b)
    su_value, su, suu = _bezier(u, p, q)
    s = dist[lo] + ds * su_value
    v = ds / h * su / tu
    acc = ds / (h * h) * (suu * tu - su * tuu) / (tu * tu * tu)
    return s, v, acc, lo


def evaluate_eased(t: np.ndarray, times: np.ndarray, dist: np.ndarray, slope: np.ndarray,
                   ease_in: np.ndarray, ease_out: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance and speed at times t with eases (for tests and tools)."""
    out = np.array([eased(float(x), times, dist, slope, ease_in, ease_out, len(times))[:2]
                    for x in t])
    return out[:, 0], out[:, 1]
