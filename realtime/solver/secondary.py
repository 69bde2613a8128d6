"""Secondary motion: body pitch, roll and yaw from accelerations, carried by a spring.

Longitudinal acceleration pitches the nose up (accelerating) or down (braking); lateral
acceleration ``v^2 * kappa`` rolls the body out of the turn and yaws it a little behind
the turn. Each target goes through a damped spring so the body lags and settles.

Scale: in ``reference`` mode a rig's reference acceleration maps to its limit angle, so
each frame depends only on its neighbourhood (editing one corner never changes another).
``timeline`` mode is the thesis's: the largest acceleration of the whole take maps to the
limit.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from realtime.model.rig import Rig


@njit(cache=True)
def _step_matrix(w: float, z: float, dt: float) -> np.ndarray:
    """exp(A dt) for the spring x' = A x, x = (angle - goal, rate), A = [[0, 1], [-w^2, -2zw]]:
    exact over a frame for a goal held constant (Taylor series with scaling and squaring)."""
    squarings = 8
    h = dt / 2**squarings
    a = np.array([[0.0, h], [-w * w * h, -2.0 * z * w * h]])
    m = np.eye(2)
    term = np.eye(2)
    for k in range(1, 16):
        term = term @ a / k
        m = m + term
    for _ in range(squarings):
        m = m @ m
    return m


@njit(cache=True, inline="always")
def spring_advance(drive: float, limit: float, ref: float, m: np.ndarray, state: np.ndarray,
                   first: bool) -> float:
    """One frame of one channel: its target ``limit * clip(drive / ref)`` carried by the
    damped spring with step matrix ``m``; ``state`` (2,) is (angle, rate), updated in
    place (``first`` starts it settled on the target). Returns the angle within the limit.
    """
    goal = limit * max(-1.0, min(1.0, drive / ref))
    if first:
        state[0], state[1] = goal, 0.0
    else:
        off = state[0] - goal
        vel = state[1]
        state[0] = goal + m[0, 0] * off + m[0, 1] * vel
        state[1] = m[1, 0] * off + m[1, 1] * vel
    return max(-limit, min(limit, state[0]))


@njit(cache=True)
def _secondary(accel: np.ndarray, lateral: np.ndarray, limit: np.ndarray, ref: np.ndarray,
               steps: np.ndarray) -> np.ndarray:
    """Pitch, roll, yaw (V, F, 3): each channel's target from its drive (accel, lateral,
    -lateral), carried by the damped spring with step matrix ``steps[v]`` (2, 2) and kept
    within the limit. The spring starts settled on the first frame's target."""
    n_v, n_f = accel.shape
    out = np.empty((n_v, n_f, 3))
    state = np.empty(2)
    for v in range(n_v):
        m = steps[v]
        for c in range(3):
            for f in range(n_f):
                drive = accel[v, f] if c == 0 else (lateral[v, f] if c == 1 else -lateral[v, f])
                out[v, f, c] = spring_advance(drive, limit[v, c], ref[v, c], m, state, f == 0)
    return out


def spring_matrix(rig: Rig, dt: float) -> np.ndarray:
    """The rig's spring step matrix for a frame of ``dt`` seconds (2, 2)."""
    return _step_matrix(2.0 * np.pi * rig.secondary.frequency, rig.secondary.damping, dt)


def channel_scales(rig: Rig) -> tuple[np.ndarray, np.ndarray]:
    """Limit angles (rad) and reference accelerations (m/s^2) of pitch, roll, yaw (3,)
    in ``reference`` mode (a live drive has no whole timeline to normalise by)."""
    sec = rig.secondary
    limit = np.radians([sec.pitch_limit_deg, sec.roll_limit_deg, sec.yaw_limit_deg])
    ref = np.array([sec.reference_accel, sec.reference_lateral_accel,
                    sec.reference_lateral_accel])
    return limit, ref


def secondary_angles(rigs: list[Rig], accel: np.ndarray, lateral: np.ndarray,
                     dt: float) -> np.ndarray:
    """Pitch, roll, yaw (V, F, 3) in radians from longitudinal and lateral accelerations (V, F)."""
    limit = np.radians([[r.secondary.pitch_limit_deg, r.secondary.roll_limit_deg,
                         r.secondary.yaw_limit_deg] for r in rigs])  # (V, 3)
    ref = np.array([[r.secondary.reference_accel, r.secondary.reference_lateral_accel,
                     r.secondary.reference_lateral_accel] for r in rigs])
    timeline = np.array([r.secondary.mode == "timeline" for r in rigs])
    if timeline.any():  # the thesis's normalisation: the take's largest acceleration
        peak = np.stack([np.abs(accel).max(axis=1), np.abs(lateral).max(axis=1)], axis=1)
        peak = np.where(peak > 1e-9, peak, 1.0)[:, [0, 1, 1]]
        ref = np.where(timeline[:, None], peak, ref)
    return _secondary(np.ascontiguousarray(accel, dtype=float),
                      np.ascontiguousarray(lateral, dtype=float), limit, ref,
                      step_matrices(rigs, dt))


def step_matrices(rigs: list[Rig], dt: float) -> np.ndarray:
    """Every rig's spring step matrix (V, 2, 2), each distinct spring worked out once."""
    distinct: dict[tuple[float, float], np.ndarray] = {}
    steps = np.empty((len(rigs), 2, 2))
    for v, rig in enumerate(rigs):
        spring = (float(rig.secondary.frequency), float(rig.secondary.damping))
        if spring not in distinct:
            distinct[spring] = _step_matrix(2.0 * np.pi * spring[0], spring[1], dt)
        steps[v] = distinct[spring]
    return steps
