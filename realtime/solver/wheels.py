"""Wheels: Ackermann steering per front wheel (spin is accumulated in :mod:`assemble`)."""

from __future__ import annotations

import numpy as np

from realtime.solver.rigarrays import FRONT, SIDE, RigArrays


def ackermann(rigs: RigArrays, steer: np.ndarray) -> np.ndarray:
    """Per-wheel steer (V, F, 4) from the bicycle angle (V, F).

    Each front wheel points at the turning centre on the extended rear axle line
    (Darwin's criterion), blended with parallel steer by the rig's ``ackermann``:
    ``delta_w = delta + a * (atan(L / (R -+ track/2)) - delta)``, written in curvature so
    it stays finite when driving straight.
    """
    kappa = np.tan(steer) / rigs.wheelbase[:, None]  # (V, F)
    half = (SIDE * rigs.track / 2)[:, None, :]  # (V, 1, 4), + on the right
    wb = rigs.wheelbase[:, None, None]
    k = kappa[..., None]
    ideal = np.arctan2(wb * k, 1.0 + k * half)
    # arctan2 picks the branch past 90 deg when the centre is inside the track; keep it.
    ideal = np.where(ideal > np.pi / 2, ideal - np.pi, ideal)
    ideal = np.where(ideal < -np.pi / 2, ideal + np.pi, ideal)
    delta = steer[..., None]
    a = rigs.ackermann[:, None, None]
    return np.where(FRONT, delta + a * (ideal - delta), 0.0)
