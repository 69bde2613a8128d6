"""Wheels: Ackermann steering per front wheel and rolling spin per wheel."""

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


def spin(rigs: RigArrays, wheel_center: np.ndarray, rolling_dir: np.ndarray) -> np.ndarray:
    """Accumulated spin (V, F, 4): each wheel's rolling distance along its own path / radius.

    ``wheel_center`` (V, F, 4, 3) world centres; ``rolling_dir`` (V, F, 4, 3) the world
    direction each wheel rolls forward. Reverse rolling counts negative.
    """
    step = np.diff(wheel_center, axis=1)  # (V, F-1, 4, 3)
    mid_dir = 0.5 * (rolling_dir[:, 1:] + rolling_dir[:, :-1])
    rolled = np.sum(step * mid_dir, axis=-1)
    dist = np.concatenate([np.zeros(rolled.shape[:1] + (1, 4)), np.cumsum(rolled, axis=1)], 1)
    return dist / rigs.wheel_radius[:, None, :]
