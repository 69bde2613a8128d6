"""The zero rig: the motion a real vehicle can make while chasing the intent.

A kinematic bicycle (rear-axle reference, no lateral slip) steps through the frames.
While the intent is feasible it is copied exactly (so the zero rig equals the Bezier rig
wherever no limit binds). When a limit would be broken the vehicle leaves the intent and
drives under the limits: steering clipped to its angle and rate, speed to its maximum and
to a braking envelope that lets it stop where the keys stop, acceleration and braking
clipped. A path-following law (curvature feed-forward plus critically damped feedback on
lateral and heading error) and a timing law (intent speed plus catch-up) bring it back;
once within a millimetre, a hundredth of a degree and 2 cm/s of the intent it rejoins.

Time-stepping is inherent here, so the loop is compiled with numba and runs every
vehicle in one call.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from realtime.solver.kinematics import NO_LIMIT, advance, clamp_speed, clamp_steer, stopping_speed
from realtime.solver.motion import (
    LIMIT_ACCEL,
    LIMIT_BRAKE,
    LIMIT_SPEED,
    LIMIT_STEER,
    LIMIT_STEER_RATE,
)
from realtime.solver.search import bracket

REJOIN_DISTANCE = 1e-3  # m
REJOIN_HEADING = 1.5e-4  # rad (0.0086 deg)
REJOIN_SPEED = 0.02  # m/s
CATCH_UP_GAIN = 1.5  # 1/s, how fast lateness is made up
CATCH_UP_BRAKE = 3.0  # m/s^2, gentlest deceleration used to settle onto the intent
EPS = 1e-7


@njit(cache=True)
def _lookup(table: np.ndarray, n: int, s: float) -> tuple:
    """Interpolate the distance table (rows: s, x, y, heading, curvature, direction) at s."""
    dist = table[0]
    if s <= dist[0]:
        i, t = 0, 0.0
    elif s >= dist[n - 1]:
        i, t = n - 2, 1.0
    else:
        i = bracket(dist, n, s)
        span = dist[i + 1] - dist[i]
        t = (s - dist[i]) / span if span > 0 else 0.0
    a = table[:, i]
    b = table[:, i + 1]
    return (a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t, a[3] + (b[3] - a[3]) * t,
            a[4] + (b[4] - a[4]) * t, a[5] if t < 0.5 else b[5])


@njit(cache=True)
def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def integrate_zero_rig(
    dt: float,
    intent: np.ndarray,  # (V, >=6, F): x, y, heading, curvature, speed, distance, ...
    intent_dir: np.ndarray,  # (V, F)
    tables: np.ndarray,  # (V, 6, N): distance, x, y, heading, curvature, direction
    table_n: np.ndarray,  # (V,)
    stops: np.ndarray,  # (V, R + 1) distance where each run starts (and the last ends)
    run_dir: np.ndarray,  # (V, R) direction of each run (runs are split at stops)
    run_rests: np.ndarray,  # (V, R) 1 where the run ends at rest, 0 where the path ends moving
    intent_run: np.ndarray,  # (V, F) run the intent is on at each frame
    limits: np.ndarray,  # (V, 6): wheelbase, max speed, steer, steer rate, accel, brake
    out: np.ndarray,  # (V, 6, F): x, y, heading, speed, steer, progress
    flags: np.ndarray,  # (V, F) int
) -> None:
    n_vehicles = intent.shape[0]
    frames = intent.shape[2]
    for v in range(n_vehicles):
        wb, vmax, dmax, rate, amax, bmax = limits[v]
        table = tables[v]
        n = table_n[v]
        x, y, psi = intent[v, 0, 0], intent[v, 1, 0], intent[v, 2, 0]
        speed = intent[v, 4, 0]
        delta = math.atan(wb * intent[v, 3, 0])
        prog = intent[v, 5, 0]
        cdir = intent_dir[v, 0]
        run = intent_run[v, 0]
        locked = True
        if abs(delta) > dmax:  # the first key already asks too much: start at the limit
            delta = max(-dmax, min(dmax, delta))
            flags[v, 0] |= LIMIT_STEER
            locked = False
        if abs(speed) > vmax:
            speed = vmax if speed > 0 else -vmax
            flags[v, 0] |= LIMIT_SPEED
            locked = False
        out[v, 0, 0], out[v, 1, 0], out[v, 2, 0] = x, y, psi
        out[v, 3, 0], out[v, 4, 0], out[v, 5, 0] = speed, delta, prog
        for j in range(1, frames):
            bits = 0
            if locked:
                dref = math.atan(wb * intent[v, 3, j])
                sp_ref = abs(intent[v, 4, j])
                sp = abs(speed)
                if intent_dir[v, j] == cdir:
                    acc, dec = (sp_ref - sp) / dt, 0.0
                else:  # crossing a cusp between frames: stop, then pull away
                    acc, dec = sp_ref / dt, -sp / dt
                if abs(dref) > dmax + EPS:
                    bits |= LIMIT_STEER
                if abs(dref - delta) > rate * dt + EPS:
                    bits |= LIMIT_STEER_RATE
                if sp_ref > vmax + EPS:
                    bits |= LIMIT_SPEED
                if acc > amax + EPS:
                    bits |= LIMIT_ACCEL
                if -min(acc, dec) > bmax + EPS:
                    bits |= LIMIT_BRAKE
                # Anticipate: can it still stop where its run ends? (The intent moves
                # continuously, so the continuous stopping distance applies.)
                r = intent_run[v, j]
                if run_rests[v, r] > 0 and bmax < NO_LIMIT:
                    to_stop = max(stops[v, r + 1] - intent[v, 5, j], 0.0)
                    if sp_ref > math.sqrt(2.0 * bmax * to_stop) + 1e-6:
                        bits |= LIMIT_BRAKE
                if bits == 0:
                    x, y, psi = intent[v, 0, j], intent[v, 1, j], intent[v, 2, j]
                    speed, delta, prog = intent[v, 4, j], dref, intent[v, 5, j]
                    cdir = intent_dir[v, j]
                    run = intent_run[v, j]
                    out[v, 0, j], out[v, 1, j], out[v, 2, j] = x, y, psi
                    out[v, 3, j], out[v, 4, j], out[v, 5, j] = speed, delta, prog
                    continue
                locked = False
                bits = 0
            # Off the intent. A run ends at a stop (a hold or a change of gear); move to the
            # next one once stopped there and the intent has gone on.
            sp = abs(speed)
            lo, hi = stops[v, run], stops[v, run + 1]
            if sp < 1e-9 and prog >= hi - 1e-6 and intent_run[v, j] > run:
                run += 1
                cdir = run_dir[v, run]
                lo, hi = stops[v, run], stops[v, run + 1]
            # Where along the run are we?
            for _ in range(2):
                px, py, ph, pk, _ = _lookup(table, n, prog)
                tx, ty = -math.sin(ph) * cdir, math.cos(ph) * cdir
                prog = max(lo, min(hi, prog + (x - px) * tx + (y - py) * ty))
            px, py, ph, pk, _ = _lookup(table, n, prog)
            # Timing: follow the intent's speed and make up lateness, never pass it.
            lag = intent[v, 5, j] - prog
            # Closing speed that brakes gently onto the intent in finite time (a geometric
            # approach would never quite arrive), and no faster than the catch-up gain.
            gentle = min(bmax, CATCH_UP_BRAKE)
            settle = stopping_speed(abs(lag), gentle)
            settle = min(settle, max(CATCH_UP_GAIN * abs(lag), gentle * dt))
            target = abs(intent[v, 4, j]) + (settle if lag >= 0 else -settle)
            target = max(0.0, target)
            # Never pass the intent, and be able to stop where the run ends.
            brake_to = bmax if run_rests[v, run] > 0 else NO_LIMIT
            cap = min(max(2.0 * max(lag, 0.0) / dt - sp, 0.0), stopping_speed(hi - prog, brake_to))
            target = min(target, cap)
            sp_new, speed_bits = clamp_speed(sp, target, vmax, amax, bmax, dt)
            bits |= speed_bits
            # Steering: curvature feed-forward with critically damped error feedback.
            ey = -(x - px) * math.cos(ph) - (y - py) * math.sin(ph)
            epsi = _wrap(psi - ph)
            reach = max(wb, 0.6 * sp_new)
            if abs(epsi) < 0.5 and abs(ey) < reach:
                kcmd = pk - ey / (reach * reach) - 2.0 * cdir * epsi / reach
            else:
                # Far off: pure pursuit of a point ahead on the run, robust to any error.
                look = min(hi, prog + reach + abs(ey))
                gx, gy, _, _, _ = _lookup(table, n, look)
                dx, dy = gx - x, gy - y
                dist = math.hypot(dx, dy)
                if dist > 1e-6:
                    # angle from the direction of travel to the goal, CCW positive
                    fx, fy = -math.sin(psi) * cdir, math.cos(psi) * cdir
                    alpha = math.atan2(fx * dy - fy * dx, fx * dx + fy * dy)
                    kcmd = cdir * 2.0 * math.sin(alpha) / dist
                else:
                    kcmd = pk
            delta_new, steer_bits = clamp_steer(math.atan(wb * kcmd), delta, dmax, rate, dt)
            bits |= steer_bits
            # Exact circular-arc step of the rear axle (the live car's own).
            x, y, psi, _, _ = advance(x, y, psi, cdir * sp, cdir * sp_new, delta, delta_new,
                                      wb, dt)
            delta = delta_new
            speed = cdir * sp_new
            prog = min(hi, prog + 0.5 * (sp + sp_new) * dt)
            # Rejoin the intent once indistinguishable from it.
            ix, iy, ipsi = intent[v, 0, j], intent[v, 1, j], intent[v, 2, j]
            dref = math.atan(wb * intent[v, 3, j])
            if (
                math.hypot(x - ix, y - iy) < REJOIN_DISTANCE
                and abs(_wrap(psi - ipsi)) < REJOIN_HEADING
                and abs(speed - intent[v, 4, j]) < REJOIN_SPEED
                and intent_dir[v, j] == cdir
                and abs(dref) <= dmax
                and abs(dref - delta) <= rate * dt
            ):
                locked = True
                x, y, psi, speed, delta, prog = ix, iy, ipsi, intent[v, 4, j], dref, intent[v, 5, j]
            else:
                # keep heading continuous with the intent's unwrapped heading
                psi = ipsi + _wrap(psi - ipsi)
            out[v, 0, j], out[v, 1, j], out[v, 2, j] = x, y, psi
            out[v, 3, j], out[v, 4, j], out[v, 5, j] = speed, delta, prog
            flags[v, j] = bits
