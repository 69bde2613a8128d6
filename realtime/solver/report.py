"""The per-key report: how late and how far off the zero rig reached each driver key."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from realtime.solver.layout import K_T, K_X, K_Y

REACHED = 0.01  # m along the path: a key counts as reached this close


@njit(cache=True)
def key_report_kernel(time: np.ndarray, progress: np.ndarray, x: np.ndarray, y: np.ndarray,
                      key_distance: np.ndarray, keys: np.ndarray,
                      counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """When each vehicle's zero rig reached each key's place along the path, and how close
    it passed: lateness (V, K) in seconds (inf: never) and miss (V, K) in metres.

    Reached means within ``REACHED`` of the key's travel distance; the miss is the closest
    approach of the zero rig's polyline to the key within half a second of that moment.
    """
    n_v, n_f = progress.shape
    k_max = keys.shape[1]
    lateness = np.full((n_v, k_max), np.inf)
    miss = np.full((n_v, k_max), np.inf)
    window = max(1, int(round(0.5 / (time[1] - time[0])))) if n_f > 1 else 1
    for v in range(n_v):
        for k in range(min(counts[v], k_max)):
            target = key_distance[v, k] - REACHED
            best = -1.0
            j_hit = n_f
            for j in range(n_f):
                best = max(best, progress[v, j])
                if best >= target:
                    j_hit = j
                    break
            kx, ky = keys[v, k, K_X], keys[v, k, K_Y]
            if j_hit < n_f:
                t_hit = time[j_hit]
                if j_hit > 0 and progress[v, j_hit] > progress[v, j_hit - 1]:
                    frac = (target - progress[v, j_hit - 1]) / (
                        progress[v, j_hit] - progress[v, j_hit - 1])
                    frac = min(1.0, max(0.0, frac))
                    t_hit = time[j_hit - 1] + frac * (time[j_hit] - time[j_hit - 1])
                lateness[v, k] = max(0.0, t_hit - keys[v, k, K_T])
                lo, hi = max(0, j_hit - window), min(n_f - 1, j_hit + window)
            else:
                lo, hi = max(0, n_f - 1 - window), n_f - 1
            closest = math.hypot(x[v, lo] - kx, y[v, lo] - ky)
            for j in range(lo, hi):
                ax, ay = x[v, j], y[v, j]
                bx, by = x[v, j + 1] - ax, y[v, j + 1] - ay
                seg2 = bx * bx + by * by
                t = 0.0 if seg2 <= 1e-18 else ((kx - ax) * bx + (ky - ay) * by) / seg2
                t = min(1.0, max(0.0, t))
                closest = min(closest, math.hypot(ax + t * bx - kx, ay + t * by - ky))
            miss[v, k] = closest
    return lateness, miss
