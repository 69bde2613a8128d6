"""Timing (the path step): travel distance along the path as a function of time.

A monotone cubic Hermite curve s(t) through (t_i, S_i), S_i the cumulative arc length at
key i. Slopes follow Fritsch and Butland's harmonic mean, are clamped to three times
the secant so the curve never runs backwards (Fritsch-Carlson), are zero at holds, at
direction changes (cusps) and at the first and last key (the vehicle starts and ends at
rest), and are pinned where a key gives ``speed_kmh``. Unlike the thesis's parametric
path step, speed here does not depend on how the Bezier is parametrised.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Timing:
    times: np.ndarray  # (K,) key times
    distance: np.ndarray  # (K,) travel distance at each key
    slope: np.ndarray  # (K,) speed (m/s, >= 0) at each key

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Distance, speed and acceleration at times t (any shape). Holds outside the keys."""
        t = np.asarray(t, dtype=float)
        times, s, m = self.times, self.distance, self.slope
        inside = (t >= times[0]) & (t <= times[-1])
        tc = np.clip(t, times[0], times[-1])
        seg = np.clip(np.searchsorted(times, tc, side="right") - 1, 0, len(times) - 2)
        h = times[seg + 1] - times[seg]
        x = (tc - times[seg]) / h
        s0, s1, m0, m1 = s[seg], s[seg + 1], m[seg] * h, m[seg + 1] * h
        x2, x3 = x * x, x * x * x
        dist = (2 * x3 - 3 * x2 + 1) * s0 + (x3 - 2 * x2 + x) * m0 + (-2 * x3 + 3 * x2) * s1 \
            + (x3 - x2) * m1
        speed = ((6 * x2 - 6 * x) * s0 + (3 * x2 - 4 * x + 1) * m0 + (-6 * x2 + 6 * x) * s1
                 + (3 * x2 - 2 * x) * m1) / h
        accel = ((12 * x - 6) * s0 + (6 * x - 4) * m0 + (-12 * x + 6) * s1 + (6 * x - 2) * m1) \
            / (h * h)
        return dist, np.where(inside, speed, 0.0), np.where(inside, accel, 0.0)


def build_timing(
    times: np.ndarray,
    distance: np.ndarray,
    direction: np.ndarray,
    pinned: np.ndarray,
) -> Timing:
    """Slopes for the key times (K,), distances (K,), segment directions (K-1,) and
    pinned speeds (K,) (NaN where free)."""
    times = np.asarray(times, dtype=float)
    distance = np.asarray(distance, dtype=float)
    h = np.diff(times)
    secant = np.diff(distance) / h  # (K-1,), >= 0
    k = len(times)
    slope = np.zeros(k)
    if k > 2:
        a, b = secant[:-1], secant[1:]
        ha, hb = h[:-1], h[1:]
        w1, w2 = 2 * hb + ha, hb + 2 * ha
        with np.errstate(divide="ignore", invalid="ignore"):
            harmonic = (w1 + w2) / (w1 / a + w2 / b)
        slope[1:-1] = np.where((a > 0) & (b > 0), harmonic, 0.0)
        cusp = direction[:-1] != direction[1:]
        slope[1:-1][cusp] = 0.0
    slope = np.where(np.isnan(pinned), slope, pinned)
    # Monotone: each slope at most three times the secant of both neighbouring segments.
    cap = np.full(k, np.inf)
    cap[:-1] = np.minimum(cap[:-1], 3 * secant)
    cap[1:] = np.minimum(cap[1:], 3 * secant)
    if k > 2:
        cusp_keys = np.concatenate([[False], direction[:-1] != direction[1:], [False]])
        cap[cusp_keys] = 0.0
    slope = np.clip(slope, 0.0, cap)
    return Timing(times=times, distance=distance, slope=slope)
