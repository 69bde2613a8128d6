"""Wheels: Ackermann steering per front wheel (spin is accumulated in :mod:`assemble`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from realtime.solver.rigarrays import FRONT, SIDE, RigArrays


def ackermann(rigs: RigArrays, steer: np.ndarray) -> np.ndarray:
    """Per-wheel steer (V, F, 4) from the bicycle angle (V, F).

    Each front wheel points at the turning centre on the extended rear axle line
    (Darwin's criterion), blended with parallel steer by the rig's ``ackermann``:
    ``delta_w = delta + a * (atan(L / (R -+ track/2)) - delta)``, written in curvature so
    it stays finite when driving straight.
    """
    half = SIDE * rigs.track / 2  # (V, 4), + on the right
    return _ackermann(np.ascontiguousarray(steer, dtype=float), rigs.wheelbase, half,
                      rigs.ackermann, FRONT)


@njit(cache=True)
def _ackermann(steer: np.ndarray, wheelbase: np.ndarray, half: np.ndarray, blend: np.ndarray,
               front: np.ndarray) -> np.ndarray:
    n_v, n_f = steer.shape
    out = np.empty((n_v, n_f, 4))
    for v in range(n_v):
        wb = wheelbase[v]
        for f in range(n_f):
            delta = steer[v, f]
            kappa = math.tan(delta) / wb
            for w in range(4):
                out[v, f, w] = 0.0  # (one slot at a time: a row view per frame costs more)
                if delta == 0.0 or not front[w]:
                    continue
                ideal = math.atan2(wb * kappa, 1.0 + kappa * half[v, w])
                # past 90 deg the centre lies inside the track: keep the wheel's near branch
                if ideal > math.pi / 2:
                    ideal -= math.pi
                elif ideal < -math.pi / 2:
                    ideal += math.pi
                out[v, f, w] = delta + blend[v] * (ideal - delta)
    return out
