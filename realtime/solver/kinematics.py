"""The one vehicle kinematics: the exact-arc step of the rear axle and the limit clamps.

Both the solver's zero rig (compiled, every vehicle in one call) and the live car
(:class:`realtime.capture.drive.LiveVehicle`, from Python at 120 Hz) step through these
functions, so a recorded drive and the solve of its keys run on the same model and the
same limits. All are numba ``@njit`` functions on floats; called from Python they run
compiled too (a few hundred nanoseconds a call).

The model is a kinematic bicycle with its reference at the rear-axle centre: no lateral
slip, curvature ``kappa = tan(steer) / wheelbase``. Over one step the speed and the
steering angle change linearly from their old to their new values; the step drives the
mean speed along a circular arc of the mean steering angle's curvature. That is exact for
a constant acceleration and a constant steering angle, and the stopping distance under
constant braking is the continuous ``v^2 / (2 b)``.

"No limit" is :data:`NO_LIMIT` (infinity) for every limit; every clamp here is safe
with it. The steering angle is the exception: a rig that sets none steers up to
:data:`realtime.model.rig.DEFAULT_MAX_STEER_DEG` (one default for driving and solving).

Flags report the state, not a request: a clamp returns a limit's bit only when the value
it returns lies on that limit (within :data:`AT_LIMIT`).
"""

from __future__ import annotations

import math

from numba import njit

from realtime.model.motion import (
    LIMIT_ACCEL,
    LIMIT_BRAKE,
    LIMIT_SPEED,
    LIMIT_STEER,
    LIMIT_STEER_RATE,
)
from realtime.model.rig import DEFAULT_MAX_STEER_DEG

__all__ = [
    "AT_LIMIT",
    "DEFAULT_MAX_STEER_DEG",
    "GRAVITY",
    "NO_LIMIT",
    "advance",
    "arc_step",
    "clamp_speed",
    "clamp_steer",
    "curvature",
    "slope_accel",
    "stopping_speed",
    "stopping_speed_after",
]

NO_LIMIT = math.inf
GRAVITY = 9.81  # m/s^2
AT_LIMIT = 1e-9  # relative margin within which a value counts as on its limit


@njit(cache=True, inline="always")
def _on(value: float, limit: float) -> bool:
    """``value`` (>= 0) is at ``limit``: within a relative hair of it (never for no limit)."""
    return limit < NO_LIMIT and value >= limit - AT_LIMIT * max(1.0, limit)


@njit(cache=True)
def curvature(steer: float, wheelbase: float) -> float:
    """Signed path curvature (1/m) of the rear axle at bicycle steering angle ``steer``."""
    return math.tan(steer) / wheelbase


@njit(cache=True)
def arc_step(x: float, y: float, psi: float, distance: float, kappa: float) -> tuple:
    """Drive ``distance`` (signed, negative backwards) along a circle of curvature ``kappa``
    from rear-axle pose ``(x, y, psi)``; returns the new ``(x, y, psi)`` exactly."""
    dpsi = distance * kappa
    half = 0.5 * dpsi
    chord = distance * (math.sin(half) / half if abs(half) > 1e-9 else 1.0 - half * half / 6.0)
    mid = psi + half
    return x - math.sin(mid) * chord, y + math.cos(mid) * chord, psi + dpsi


@njit(cache=True, inline="always")
def advance(x: float, y: float, psi: float, speed0: float, speed1: float, steer0: float,
            steer1: float, wheelbase: float, dt: float) -> tuple:
    """One step of ``dt`` seconds in which the signed speed goes ``speed0 -> speed1`` and the
    steering angle ``steer0 -> steer1``: returns ``(x, y, psi, distance, kappa)``, the new pose,
    the signed distance driven and the curvature of the arc it took."""
    distance = 0.5 * (speed0 + speed1) * dt
    kappa = curvature(0.5 * (steer0 + steer1), wheelbase)
    nx, ny, npsi = arc_step(x, y, psi, distance, kappa)
    return nx, ny, npsi, distance, kappa


@njit(cache=True, inline="always")
def clamp_steer(target: float, current: float, max_steer: float, max_rate: float,
                dt: float) -> tuple:
    """The steering angle reachable in ``dt`` towards ``target`` from ``current`` within
    ``|steer| <= max_steer`` and ``|d steer / dt| <= max_rate``; returns ``(steer, bits)``
    with ``LIMIT_STEER`` / ``LIMIT_STEER_RATE`` set where the result lies on that limit."""
    goal = min(max(target, -max_steer), max_steer)
    step = max_rate * dt
    steer = goal
    if goal - current > step:
        steer = current + step
    elif current - goal > step:
        steer = current - step
    steer = min(max(steer, -max_steer), max_steer)
    bits = 0
    if _on(abs(steer), max_steer):
        bits |= LIMIT_STEER
    if _on(abs(steer - current), step):
        bits |= LIMIT_STEER_RATE
    return steer, bits


@njit(cache=True, inline="always")
def clamp_speed(current: float, target: float, max_speed: float, max_accel: float,
                max_brake: float, dt: float) -> tuple:
    """Speed magnitude (>= 0, along the direction of travel) reachable in ``dt`` towards
    ``target`` from ``current`` within ``max_speed``, ``max_accel`` and ``max_brake``;
    returns ``(speed, bits)`` with the bits of the limits the result lies on."""
    goal = min(max(target, 0.0), max_speed)
    speed = goal
    if goal - current > max_accel * dt:
        speed = current + max_accel * dt
    elif current - goal > max_brake * dt:
        speed = current - max_brake * dt
    speed = max(speed, 0.0)
    bits = 0
    if _on(speed, max_speed):
        bits |= LIMIT_SPEED
    if speed > current and _on(speed - current, max_accel * dt):
        bits |= LIMIT_ACCEL
    if speed < current and _on(current - speed, max_brake * dt):
        bits |= LIMIT_BRAKE
    return speed, bits


@njit(cache=True, inline="always")
def stopping_speed(distance: float, max_brake: float) -> float:
    """Highest speed from which braking at ``max_brake`` stops within ``distance`` (with the
    mean-speed step of :func:`advance` the continuous ``sqrt(2 b d)`` holds exactly)."""
    if max_brake >= NO_LIMIT:
        return NO_LIMIT
    return math.sqrt(2.0 * max_brake * max(distance, 0.0))


@njit(cache=True, inline="always")
def stopping_speed_after(distance: float, speed0: float, max_brake: float, dt: float) -> float:
    """Highest speed at the end of a step of ``dt`` that starts at ``speed0`` from which
    braking at ``max_brake`` still stops within ``distance`` of the step's start (the step
    itself drives the mean speed, as in :func:`advance`)."""
    if max_brake >= NO_LIMIT:
        return max(2.0 * distance / dt - speed0, 0.0) if distance > 0 else 0.0
    bdt = max_brake * dt
    disc = bdt * bdt - 4.0 * (bdt * speed0 - 2.0 * max_brake * max(distance, 0.0))
    if disc <= 0.0:
        return 0.0
    return max(0.5 * (math.sqrt(disc) - bdt), 0.0)


@njit(cache=True)
def slope_accel(height_ahead: float, height_behind: float, span: float) -> float:
    """Acceleration (m/s^2) along the heading from gravity on a slope that rises
    ``height_ahead - height_behind`` over ``span`` metres of the ground ahead: negative
    climbing, positive descending; 0 where a height is unknown (NaN)."""
    rise = height_ahead - height_behind
    if not (rise == rise) or span <= 0.0:
        return 0.0
    return -GRAVITY * rise / math.sqrt(span * span + rise * rise)
