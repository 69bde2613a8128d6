"""The reference optimum: offline, the feasible motion closest to the intent.

For the test oracle and ``run.py bench limits``, never the real-time path. Under the same
rig limits and the same kinematics (:func:`realtime.solver.kinematics.advance`), find the
steering and speed per frame that minimise

    sum_j |p_j - q_j|^2 dt + |p_F - key|^2 * 1 s

(``q`` the intent at matched time, ``key`` the last key): the integral of squared
position error plus the final miss, among the motions that land on the last key and on
each cusp within 5 cm and 1 degree (as the real-time solver must where the keys leave
room; ``land=False`` drops that, and the optimum may then rest well short of a stop to
stay nearer the path).
The controls are piecewise linear between knots every ``KNOT`` frames, so every bound is
a linear constraint on the knots: ``|steer| <=
max_steer``, ``|d steer| <= rate dt``, ``0 <= |v| <= max_speed``, ``-brake dt <= d|v| <=
accel dt``. The gear schedule (which way the car drives on each frame) is taken from the
real-time solution, and the car rests at each change of gear. Solved with scipy's SLSQP
from the real-time solution (so the result is never worse than it), with gradients by
finite differences of a compiled simulation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.optimize import minimize

from realtime.model.motion import Motion
from realtime.model.rig import Rig
from realtime.model.take import DriverKey
from realtime.solver.kinematics import advance

KNOT = 3  # frames between control knots
FINAL_WEIGHT = 1.0  # s: weight of the final miss against the error integral
LAND_MISS = 0.05  # m: the last frame is this close to the last key, at most (with land)
LAND_HEADING = math.radians(1.0)  # and faces its heading this closely


@dataclass(frozen=True)
class Optimum:
    """The optimiser's motion on the real-time solution's frames."""

    time: np.ndarray  # (F,)
    xy: np.ndarray  # (F, 2)
    heading: np.ndarray  # (F,)
    speed: np.ndarray  # (F,) signed
    steer: np.ndarray  # (F,)
    cost: float
    iterations: int
    success: bool


@njit(cache=True)
def _expand(knots: np.ndarray, frames: int, out: np.ndarray) -> None:
    """Piecewise-linear controls per frame from knots every KNOT frames."""
    for j in range(frames):
        k = j // KNOT
        t = (j - k * KNOT) / KNOT
        if k + 1 < knots.shape[0]:
            out[j] = knots[k] + (knots[k + 1] - knots[k]) * t
        else:
            out[j] = knots[knots.shape[0] - 1]


@njit(cache=True)
def simulate(z: np.ndarray, n_knots: int, gear: np.ndarray, start: np.ndarray, wheelbase: float,
             dt: float, xy: np.ndarray, psi: np.ndarray, speed: np.ndarray,
             steer: np.ndarray) -> None:
    """Drive the controls z = (steer knots, speed knots) from start (x, y, psi)."""
    frames = gear.shape[0]
    _expand(z[:n_knots], frames, steer)
    _expand(z[n_knots:], frames, speed)
    x, y, h = start[0], start[1], start[2]
    xy[0, 0], xy[0, 1], psi[0] = x, y, h
    speed[0] *= gear[0]
    for j in range(1, frames):
        speed[j] *= gear[j]
        x, y, h, _, _ = advance(x, y, h, speed[j - 1], speed[j], steer[j - 1], steer[j],
                                wheelbase, dt)
        xy[j, 0], xy[j, 1], psi[j] = x, y, h


@njit(cache=True)
def _cost(z: np.ndarray, n_knots: int, gear: np.ndarray, start: np.ndarray, wheelbase: float,
          dt: float, intent: np.ndarray, key: np.ndarray, xy: np.ndarray, psi: np.ndarray,
          speed: np.ndarray, steer: np.ndarray) -> float:
    simulate(z, n_knots, gear, start, wheelbase, dt, xy, psi, speed, steer)
    total = 0.0
    for j in range(gear.shape[0]):
        dx, dy = xy[j, 0] - intent[j, 0], xy[j, 1] - intent[j, 1]
        total += (dx * dx + dy * dy) * dt
    f = gear.shape[0] - 1
    dx, dy = xy[f, 0] - key[0], xy[f, 1] - key[1]
    return total + (dx * dx + dy * dy) * FINAL_WEIGHT


@njit(cache=True)
def _gradient(z: np.ndarray, n_knots: int, gear: np.ndarray, start: np.ndarray,
              wheelbase: float, dt: float, intent: np.ndarray, key: np.ndarray,
              xy: np.ndarray, psi: np.ndarray, speed: np.ndarray, steer: np.ndarray) -> np.ndarray:
    base = _cost(z, n_knots, gear, start, wheelbase, dt, intent, key, xy, psi, speed, steer)
    grad = np.empty(z.shape[0])
    w = z.copy()
    for i in range(z.shape[0]):
        step = 1e-6 * max(1.0, abs(z[i]))
        w[i] = z[i] + step
        grad[i] = (_cost(w, n_knots, gear, start, wheelbase, dt, intent, key, xy, psi, speed,
                         steer) - base) / step
        w[i] = z[i]
    return grad


def _difference_rows(n: int) -> np.ndarray:
    d = np.zeros((n - 1, n))
    d[np.arange(n - 1), np.arange(n - 1)] = -1.0
    d[np.arange(n - 1), np.arange(1, n)] = 1.0
    return d


def _stops(keys: list[DriverKey] | tuple[DriverKey, ...], flips: np.ndarray,
           frames: int) -> list[tuple[int, DriverKey]]:
    """The frames where the motion must rest on a key: each change of gear on its cusp key
    (the key after which the direction changes; where they do not pair up one to one, no
    cusp is held to), and the last frame on the last key."""
    cusps = [keys[i] for i in range(len(keys) - 1) if keys[i + 1].reverse != keys[i].reverse]
    stops = list(zip(flips.tolist(), cusps, strict=True)) if len(cusps) == len(flips) else []
    return stops + [(frames - 1, keys[-1])]


def optimum(rig: Rig, keys: list[DriverKey] | tuple[DriverKey, ...], motion: Motion,
            max_iterations: int = 300, land: bool = True) -> Optimum:
    """The closest feasible motion to ``motion``'s intent on its frames (see the module);
    with ``land``, among those that land on the last key and the cusps."""
    frames = motion.frame_count
    dt = 1.0 / motion.fps
    wb = rig.dimensions.wheelbase
    gear = np.where(motion.speed < 0, -1.0, 1.0)
    # Hold the gear of the last moving frame through rests; rest at each change.
    moving = np.abs(motion.speed) > 1e-9
    last = 1.0
    for j in range(frames):
        if moving[j]:
            last = gear[j]
        gear[j] = last
    n_knots = (frames - 1) // KNOT + 2
    knot_frames = np.minimum(np.arange(n_knots) * KNOT, frames - 1)
    z0 = np.concatenate([motion.steer[knot_frames], np.abs(motion.speed[knot_frames])])
    start = np.array([motion.zero_xy[0, 0], motion.zero_xy[0, 1], motion.heading[0]])
    intent = np.ascontiguousarray(motion.intent_xy)
    key = np.array([keys[-1].x, keys[-1].y])
    xy, psi = np.zeros((frames, 2)), np.zeros(frames)
    speed, steer = np.zeros(frames), np.zeros(frames)
    args = (n_knots, gear, start, wb, dt, intent, key, xy, psi, speed, steer)

    lim_speed = rig.max_speed if np.isfinite(rig.max_speed) else 1e3
    bounds = [(-rig.max_steer, rig.max_steer)] * n_knots + [(0.0, lim_speed)] * n_knots
    # Speed knots where the gear changes (and the first, at rest when the intent is) rest.
    flips = np.flatnonzero(np.diff(gear) != 0) + 1
    for f in flips:
        for k in {f // KNOT, (f + KNOT - 1) // KNOT}:
            if k < n_knots:
                bounds[n_knots + k] = (0.0, 0.0)
    if abs(motion.speed[0]) < 1e-9:
        bounds[n_knots] = (0.0, 0.0)
    if abs(motion.steer[0]) <= rig.max_steer:
        bounds[0] = (motion.steer[0], motion.steer[0])
    diff = _difference_rows(n_knots)
    zero = np.zeros_like(diff)
    rows, lower, upper = [], [], []
    rate = rig.max_steer_rate * dt * KNOT
    if np.isfinite(rate):
        rows.append(np.hstack([diff, zero]))
        lower.append(np.full(n_knots - 1, -rate))
        upper.append(np.full(n_knots - 1, rate))
    accel, brake = rig.max_accel * dt * KNOT, rig.max_brake * dt * KNOT
    if np.isfinite(accel) or np.isfinite(brake):
        rows.append(np.hstack([zero, diff]))
        lower.append(np.full(n_knots - 1, -brake if np.isfinite(brake) else -1e6))
        upper.append(np.full(n_knots - 1, accel if np.isfinite(accel) else 1e6))
    constraints = []
    if rows:
        a = np.vstack(rows)
        lo, hi = np.concatenate(lower), np.concatenate(upper)
        stacked = np.vstack([a, -a])
        offset = np.concatenate([-lo, hi])
        constraints.append({"type": "ineq", "fun": lambda z: stacked @ z + offset,
                            "jac": lambda z: stacked})
    stops = _stops(keys, flips, frames)

    def landing(z: np.ndarray) -> np.ndarray:
        """>= 0 where z lands on every stop: 1 - (miss / LAND_MISS)^2 and
        1 - (turn / LAND_HEADING)^2 per stop."""
        simulate(z, n_knots, gear, start, wb, dt, xy, psi, speed, steer)
        rows = []
        for f, k in stops:
            miss = math.hypot(xy[f, 0] - k.x, xy[f, 1] - k.y)
            turn = math.remainder(psi[f] - k.heading, math.tau)
            rows += [1.0 - (miss / LAND_MISS) ** 2, 1.0 - (turn / LAND_HEADING) ** 2]
        return np.array(rows)

    if land:
        constraints.append({"type": "ineq", "fun": landing})
    z0 = np.clip(z0, [b[0] for b in bounds], [b[1] for b in bounds])
    result = minimize(_cost, z0, args=args, jac=_gradient, bounds=bounds,
                      constraints=constraints, method="SLSQP",
                      options={"maxiter": max_iterations, "ftol": 1e-10})
    # the better of the result and the start, among those that land (if either does)
    candidates = [z for z in (result.x, z0) if not land or landing(z).min() >= -1e-6]
    z = min(candidates or [z0], key=lambda c: _cost(c, *args))
    cost = _cost(z, *args)
    simulate(z, n_knots, gear, start, wb, dt, xy, psi, speed, steer)
    return Optimum(motion.time.copy(), xy.copy(), psi.copy(), speed.copy(), steer.copy(),
                   float(cost), int(result.nit), bool(result.success))
