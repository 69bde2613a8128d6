"""The zero rig: the motion a real vehicle can make while chasing the intent.

A kinematic bicycle (rear-axle reference, no lateral slip; :mod:`realtime.solver.kinematics`,
the live car's own) steps through the frames. While the intent is feasible it is copied
exactly, so the zero rig equals the Bezier rig wherever no limit binds. Where it is not,
the vehicle drives under its limits along a *reference*: the intent path, bent outwards
only as far as the steering limits force and ahead of time (:mod:`realtime.solver.preview`),
so the car turns in early and swings out before a hairpin as well as after it. Each frame
off the intent is a chain of small steps:

- ``_intent_breaks``: would copying the intent's next frame break a limit, or does the
  reference leave the intent there (anticipation)? Then the car leaves the intent.
- ``_next_run`` / ``_project``: which run (stretch between stops) the car is on and its
  progress along it, found by a local projection that can never jump to a far leg.
- ``_timing``: the intent's speed plus catch-up on the lag *in progress along the path*
  (so a car that is off the path never stalls), within the braking envelope that lands
  it at the run's stop.
- ``_steering``: curvature feed-forward of the reference plus critically damped feedback
  on lateral and heading error (pure pursuit when far off).
- the arc step (:func:`~realtime.solver.kinematics.advance`), then ``_rejoins``: once
  within half a millimetre, a hundredth of a degree and 2 cm/s of a feasible intent, take
  on its motion, where that keeps every limit from the frame before; the car is then the
  intent shifted by the sub-millimetre gap it rejoined from, which closes by a thousandth
  of each step (``_close_gap``: no sideways jump).

The tracker cannot see what a choice costs later, so its motion is then refined
(``_refine``): each stretch where it leaves the intent is re-planned as the feasible
motion closest to the intent (:mod:`realtime.solver.refine`), kept only where that is
closer, within every limit and lands no worse; a stretch that pulls away from a cusp
together with the way into it.

Flags come from the state (:func:`_state_bits`): a limit is flagged on a frame only when
the vehicle's speed, steering angle, steering rate, acceleration or braking is at it.

Time-stepping is inherent here, so the loop is compiled with numba and runs every vehicle
in one call. Array layouts (rows of ``limits``, ``out`` and the reference table, slots of
the per-vehicle state) are named in :mod:`realtime.solver.layout`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from realtime.model.motion import (
    LIMIT_ACCEL,
    LIMIT_BRAKE,
    LIMIT_SPEED,
    LIMIT_STEER,
    LIMIT_STEER_RATE,
)
from realtime.solver.angles import wrap_angle
from realtime.solver.kinematics import (
    NO_LIMIT,
    advance,
    clamp_speed,
    clamp_steer,
    stopping_speed,
    stopping_speed_after,
)
from realtime.solver.layout import (
    I_CURVATURE,
    I_DIRECTION,
    I_DISTANCE,
    I_HEADING,
    I_RUN,
    I_SPEED,
    I_X,
    I_Y,
    L_MAX_ACCEL,
    L_MAX_BRAKE,
    L_MAX_SPEED,
    L_MAX_STEER,
    L_MAX_STEER_RATE,
    L_WHEELBASE,
    LIMIT_COLUMNS,
    Q_HEADING,
    Q_SLOTS,
    Q_SPEED,
    Q_STEER,
    Q_X,
    Q_Y,
    R_CURVATURE,
    R_DISTANCE,
    R_HEADING,
    R_OFFSET,
    R_STRETCH,
    R_TOP_SPEED,
    R_X,
    R_Y,
    U_ACCEL,
    U_RATE,
    U_SLOTS,
    W_GEAR,
    W_HEADING,
    W_LAND_HEADING,
    W_LAND_WEIGHT,
    W_LAND_X,
    W_LAND_Y,
    W_SLOTS,
    W_TOP,
    W_X,
    W_Y,
    Z_HEADING,
    Z_PROGRESS,
    Z_SPEED,
    Z_STEER,
    Z_X,
    Z_Y,
    ZERO_ROWS,
    ZS_DIRECTION,
    ZS_GAP_X,
    ZS_GAP_Y,
    ZS_HEADING,
    ZS_HINT,
    ZS_PROGRESS,
    ZS_REF_HEADING,
    ZS_REF_STRETCH,
    ZS_REF_TOP,
    ZS_REF_X,
    ZS_REF_Y,
    ZS_RUN,
    ZS_SHADOW,
    ZS_SLOTS,
    ZS_SPEED,
    ZS_STEER,
    ZS_X,
    ZS_Y,
)
from realtime.solver.refine import COARSE_STRIDE, refine_window, step_state, window_cost
from realtime.solver.search import bracket

REJOIN_DISTANCE = 5e-4  # m
REJOIN_HEADING = 1.5e-4  # rad (0.0086 deg)
REJOIN_SPEED = 0.02  # m/s
GAP_CLOSE = 1e-3  # of each step: how fast the rest of a rejoin's gap closes (0.06 deg slip)
CATCH_UP_GAIN = 1.5  # 1/s, how fast lateness is made up
CATCH_UP_BRAKE = 3.0  # m/s^2, gentlest deceleration used to settle onto the intent
AHEAD_TIME = 0.5  # s: a car ahead of the intent by this much of its speed waits for it
LANDING_REACH = 0.5  # wheelbases: the tightest feedback length, on the way into a stop
LANDING_SPAN = 3.0  # feedback lengths of path left before a stop, at most
PREVIEW_CAP = 0.6  # s: the steering feed-forward looks at most this far ahead
AT_STOP = 0.02  # m: progress this close to a run's end counts as arrived at its stop
RAMP_GAP = 1.0  # rad: the most a ramp may differ from the intent's steering
RAMP_RATE = 20.0  # and the fastest the intent may turn, relative to the steering rate
STEER_SLACK = 0.1  # relative: steering this far past the lock still counts as marginal
SHADOW_REACH = 0.5  # wheelbases: the shadow's feedback length, at least
SHADOW_TIME = 0.4  # s of travel: and at speed
RAMP_REACH = 3.0  # feedback lengths inside a ramp, relative to outside (softer there)
MARGINAL, RAMP = 1, 2  # values of the per-frame marginal mask (0: far off the limits)
SHADOW_DISTANCE = 2.0  # m: this close to the intent the car shadows its steering
SHADOW_HEADING = 0.5  # rad, and this close in heading
SHADOW_OFFSET = 0.01  # m: a reference bent less than this still counts as the intent
OFFSET_EPS = 1e-6  # m: reference offsets below this are the intent itself
EPS = 1e-7
AT_LIMIT = 1e-6  # relative: a state within this of a limit is at it
ITERATIONS = 60  # at most, per refinement window, on the coarse grid with the rate
# limits soft (per penalty; refine.py: then on it with them hard, then on every frame)
SKIP_ERROR = 0.05  # m: a window the tracker keeps this close to the intent is left as it is
REJOIN_WEIGHT = 20.0  # s: how much the window's end state counts, where it rejoins
STOP_WEIGHT = 500.0  # s: and where it must land on a stop
LEAD_TIME = 1.5  # s: a refinement window starts this long before the car leaves the intent
TAIL_TIME = 1.5  # s: and ends at most this long after its last limit bite
LAND_MISS = 0.05  # m: a refined window lands on its stop within this (or as the tracker did)
LAND_HEADING = math.radians(1.0)
LAND_SPEED = 0.05  # m/s: and this slow there (the tracker brakes it to rest in a frame)


@njit(cache=True, inline="always")
def _at(value: float, limit: float) -> bool:
    return limit < NO_LIMIT and value >= limit * (1.0 - AT_LIMIT) - 1e-12


@njit(cache=True, inline="always")
def _index(dist: np.ndarray, n: int, s: float, hint: int) -> int:
    """Interval i of the sorted distances with dist[i] <= s < dist[i + 1], walked from the
    last one found (progress moves a few points a frame), by bisection when far."""
    i = min(max(hint, 0), n - 2)
    for _ in range(16):
        if i < n - 2 and dist[i + 1] <= s:
            i += 1
        elif i > 0 and dist[i] > s:
            i -= 1
        else:
            return i
    return bracket(dist, n, s)


@njit(cache=True, inline="always")
def _lookup(table: np.ndarray, n: int, s: float, state: np.ndarray) -> tuple:
    """The reference at distance s: x, y, heading, curvature, offset, stretch, top speed
    (interpolated; the top speed is the lower of its two points)."""
    dist = table[R_DISTANCE]
    i = _index(dist, n, s, int(state[ZS_HINT]))
    state[ZS_HINT] = i
    span = dist[i + 1] - dist[i]
    t = min(max((s - dist[i]) / span, 0.0), 1.0) if span > 0 else 0.0
    j = i + 1
    return (table[R_X, i] + (table[R_X, j] - table[R_X, i]) * t,
            table[R_Y, i] + (table[R_Y, j] - table[R_Y, i]) * t,
            table[R_HEADING, i] + (table[R_HEADING, j] - table[R_HEADING, i]) * t,
            table[R_CURVATURE, i] + (table[R_CURVATURE, j] - table[R_CURVATURE, i]) * t,
            table[R_OFFSET, i] + (table[R_OFFSET, j] - table[R_OFFSET, i]) * t,
            table[R_STRETCH, i] + (table[R_STRETCH, j] - table[R_STRETCH, i]) * t,
            min(table[R_TOP_SPEED, i], table[R_TOP_SPEED, j]))


@njit(cache=True, inline="always")
def _state_bits(speed0: float, speed1: float, steer0: float, steer1: float,
                lim: np.ndarray, dt: float) -> int:
    """The limits the step ``(speed0, steer0) -> (speed1, steer1)`` lies on."""
    bits = 0
    if _at(abs(speed1), lim[L_MAX_SPEED]):
        bits |= LIMIT_SPEED
    if _at(abs(steer1), lim[L_MAX_STEER]):
        bits |= LIMIT_STEER
    if _at(abs(steer1 - steer0), lim[L_MAX_STEER_RATE] * dt):
        bits |= LIMIT_STEER_RATE
    if speed0 * speed1 >= 0.0:
        change = abs(speed1) - abs(speed0)
        if change > 0 and _at(change, lim[L_MAX_ACCEL] * dt):
            bits |= LIMIT_ACCEL
        if change < 0 and _at(-change, lim[L_MAX_BRAKE] * dt):
            bits |= LIMIT_BRAKE
    elif _at(abs(speed0), lim[L_MAX_BRAKE] * dt) or _at(abs(speed1), lim[L_MAX_ACCEL] * dt):
        bits |= LIMIT_BRAKE if abs(speed0) >= abs(speed1) else LIMIT_ACCEL
    return bits


@njit(cache=True)
def feasible_steer(intent: np.ndarray, lim: np.ndarray, dt: float, out: np.ndarray,
                   marginal: np.ndarray) -> None:
    """The intent's steering angle per frame made feasible with the least change: clipped
    to the steering limit, and wherever it turns faster than the steering rate, replaced by
    a ramp at that rate through the middle of the too-fast stretch (it starts early and
    ends late by the same amount, so the heading it gives comes out the same), where that
    ramp stays within RAMP_GAP of the intent's steering and the intent turns at most
    RAMP_RATE times the rate (a chicane's steering steps become ramps that start early, as
    a driver turns in early; a ramp further off is left to the path tracker). ``marginal``
    (F,) marks the frames whose steering is at most that far off (within STEER_SLACK of
    the lock and not in a too-fast stretch left unramped): MARGINAL, or RAMP inside a ramp."""
    frames = intent.shape[1]
    wb, top, step = lim[L_WHEELBASE], lim[L_MAX_STEER], lim[L_MAX_STEER_RATE] * dt
    for j in range(frames):
        want = math.atan(wb * intent[I_CURVATURE, j])
        out[j] = min(max(want, -top), top)
        marginal[j] = MARGINAL if abs(want) <= top * (1.0 + STEER_SLACK) else 0
    if lim[L_MAX_STEER_RATE] >= NO_LIMIT:
        return
    j = 1
    while j < frames:
        rise = out[j] - out[j - 1]
        if abs(rise) <= step + EPS:
            j += 1
            continue
        sgn = 1.0 if rise > 0 else -1.0
        e = j
        fastest = abs(rise)
        while e + 1 < frames and (out[e + 1] - out[e]) * sgn > step + EPS:
            e += 1
            fastest = max(fastest, abs(out[e] - out[e - 1]))
        c = 0.5 * (j - 1 + e)  # the too-fast stretch runs from frame j - 1 to frame e
        ci = int(c)
        vc = out[ci] + (out[min(ci + 1, frames - 1)] - out[ci]) * (c - ci)
        lo = j - 1
        while lo > 0 and (vc + sgn * step * (lo - c) - out[lo]) * sgn > 0.0:
            lo -= 1
        hi = e
        while hi < frames - 1 and (vc + sgn * step * (hi - c) - out[hi]) * sgn < 0.0:
            hi += 1
        gap = 0.0
        for q in range(lo + 1, hi):
            gap = max(gap, abs(vc + sgn * step * (q - c) - out[q]))
        if gap <= RAMP_GAP and fastest <= RAMP_RATE * step:
            for q in range(lo + 1, hi):
                out[q] = min(max(vc + sgn * step * (q - c), -top), top)
                if marginal[q]:
                    marginal[q] = RAMP
        else:
            for q in range(j - 1, e + 1):
                marginal[q] = 0
        j = max(hi, j + 1)


@njit(cache=True, inline="always")
def _intent_breaks(intent: np.ndarray, j: int, state: np.ndarray, lim: np.ndarray,
                   table: np.ndarray, n: int, stops: np.ndarray, run_rests: np.ndarray,
                   feasible: np.ndarray, marginal: np.ndarray, dt: float) -> int:
    """Copying intent frame j from the current state would break a limit, or the
    reference leaves the intent there (the preview saw a limit coming): 1 where only its
    steering does so, marginally (the car then shadows it), 2 for any other reason, 0
    where the intent can be copied."""
    wb = lim[L_WHEELBASE]
    dref = math.atan(wb * intent[I_CURVATURE, j])
    steers = (abs(dref) > lim[L_MAX_STEER] + EPS
              or abs(dref - state[ZS_STEER]) > lim[L_MAX_STEER_RATE] * dt + EPS
              or abs(feasible[j] - dref) > EPS)  # (a ramp starts ahead of a fast turn)
    sp_ref, sp = abs(intent[I_SPEED, j]), abs(state[ZS_SPEED])
    if sp_ref > lim[L_MAX_SPEED] + EPS:
        return 2
    if intent[I_DIRECTION, j] == state[ZS_DIRECTION]:
        if sp_ref - sp > lim[L_MAX_ACCEL] * dt + EPS or sp - sp_ref > lim[L_MAX_BRAKE] * dt + EPS:
            return 2
    elif sp > lim[L_MAX_BRAKE] * dt + EPS or sp_ref > lim[L_MAX_ACCEL] * dt + EPS:
        return 2  # crossing a cusp between frames: stop, then pull away
    # Anticipate: can it still stop where its run ends? (The intent moves continuously,
    # so the continuous stopping distance applies.)
    r = int(intent[I_RUN, j])
    if run_rests[r] > 0 and lim[L_MAX_BRAKE] < NO_LIMIT:
        to_stop = max(stops[r + 1] - intent[I_DISTANCE, j], 0.0)
        if sp_ref > stopping_speed(to_stop, lim[L_MAX_BRAKE]) + 1e-6:
            return 2
    _, _, _, _, offset, _, _ = _lookup(table, n, intent[I_DISTANCE, j], state)
    if abs(offset) > SHADOW_OFFSET:
        return 2
    if steers or abs(offset) > OFFSET_EPS:
        return 1 if marginal[j] else 2
    return 0


@njit(cache=True, inline="always")
def _copy_intent(intent: np.ndarray, j: int, state: np.ndarray, wb: float) -> None:
    """Intent frame j as the state, beside it by the gap still open (see _close_gap)."""
    state[ZS_X], state[ZS_Y] = intent[I_X, j] + state[ZS_GAP_X], intent[I_Y, j] + state[ZS_GAP_Y]
    state[ZS_HEADING] = intent[I_HEADING, j]
    state[ZS_SPEED], state[ZS_STEER] = intent[I_SPEED, j], math.atan(wb * intent[I_CURVATURE, j])
    state[ZS_PROGRESS], state[ZS_DIRECTION] = intent[I_DISTANCE, j], intent[I_DIRECTION, j]
    state[ZS_RUN] = intent[I_RUN, j]


@njit(cache=True, inline="always")
def _close_gap(state: np.ndarray, sp0: float, sp1: float, dt: float) -> None:
    """Narrow the gap between car and intent by GAP_CLOSE of this frame's step: a rejoin
    starts on the intent's motion where the car is, a fraction of a millimetre beside it,
    and drifts onto it without a sideways jump (none at rest)."""
    gap = math.hypot(state[ZS_GAP_X], state[ZS_GAP_Y])
    if gap == 0.0:
        return
    close = GAP_CLOSE * 0.5 * (abs(sp0) + abs(sp1)) * dt
    scale = max(gap - close, 0.0) / gap
    state[ZS_GAP_X] *= scale
    state[ZS_GAP_Y] *= scale


@njit(cache=True, inline="always")
def _next_run(intent: np.ndarray, j: int, state: np.ndarray, stops: np.ndarray,
              run_dir: np.ndarray) -> None:
    """At rest at the end of its run while the intent has gone on: take the next run."""
    run = int(state[ZS_RUN])
    if (abs(state[ZS_SPEED]) < 1e-9 and state[ZS_PROGRESS] >= stops[run + 1] - AT_STOP
            and intent[I_RUN, j] > run):
        state[ZS_RUN] = run + 1
        state[ZS_DIRECTION] = run_dir[run + 1]
        state[ZS_PROGRESS] = stops[run + 1]


@njit(cache=True, inline="always")
def _project(state: np.ndarray, table: np.ndarray, n: int, lo: float, hi: float,
             dt: float) -> None:
    """Progress: the nearest reference point, searched only near the last progress (at
    most a few frames' travel away), so a car off the path never jumps to another leg."""
    reach = 3.0 * max(abs(state[ZS_SPEED]), 1.0) * dt
    start = state[ZS_PROGRESS]
    prog = start
    cdir = state[ZS_DIRECTION]
    for _ in range(2):
        px, py, ph, pk, _, stretch, _ = _lookup(table, n, prog, state)
        tx, ty = -math.sin(ph) * cdir, math.cos(ph) * cdir
        along = (state[ZS_X] - px) * tx + (state[ZS_Y] - py) * ty
        ey = -(state[ZS_X] - px) * math.cos(ph) - (state[ZS_Y] - py) * math.sin(ph)
        shrink = max(1.0 - pk * ey, 0.2) * stretch  # progress is slower outside a turn
        prog = min(max(prog + along / shrink, start - reach), start + reach)
        prog = min(max(prog, lo), hi)
    state[ZS_PROGRESS] = prog
    px, py, ph, pk, _, stretch, top = _lookup(table, n, prog, state)
    state[ZS_REF_X], state[ZS_REF_Y], state[ZS_REF_HEADING] = px, py, ph
    state[ZS_REF_STRETCH], state[ZS_REF_TOP] = stretch, top


@njit(cache=True, inline="always")
def _timing(intent: np.ndarray, j: int, state: np.ndarray, lim: np.ndarray, table: np.ndarray,
            n: int, hi: float, rests: bool, dt: float) -> float:
    """The speed magnitude for this step: the intent's plus catch-up on the lag along the
    path, no faster than lets it stop at the run's end; within the speed limits."""
    run = int(state[ZS_RUN])
    same_run = int(intent[I_RUN, j]) == run
    v_ref = abs(intent[I_SPEED, j]) if same_run else 0.0
    # Progress is in the intent's distance; along a longer (bent) reference the car must
    # drive that much faster to keep the intent's pace.
    stretch = state[ZS_REF_STRETCH]
    # Lag after the step, were the car to keep the intent's pace through it.
    ahead = state[ZS_PROGRESS] + 0.5 * (abs(state[ZS_SPEED]) / stretch + v_ref) * dt
    lag = intent[I_DISTANCE, j] - ahead if same_run else hi - ahead
    gentle = min(lim[L_MAX_BRAKE], CATCH_UP_BRAKE)
    if not same_run or (v_ref == 0.0 and intent[I_DISTANCE, j] >= hi - 1e-9):
        # The intent waits at (or has gone on past) this run's stop: get there.
        target = stopping_speed_after(hi - state[ZS_PROGRESS], abs(state[ZS_SPEED]), gentle, dt)
    elif lag >= 0.0:
        # Brake gently onto the intent in finite time (a proportional approach would never
        # quite arrive), no faster than the catch-up gain once far behind.
        settle = min(stopping_speed(lag, gentle), max(CATCH_UP_GAIN * lag, gentle * dt))
        target = (v_ref + settle) * stretch
    else:  # ahead of the intent: ease off, down to a wait when far ahead
        target = v_ref * stretch * max(0.0, 1.0 + lag / max(v_ref * AHEAD_TIME, 1e-9))
    target = min(target, state[ZS_REF_TOP])  # slow enough for the steering to follow
    if rests:
        target = min(target, stopping_speed_after(hi - state[ZS_PROGRESS], abs(state[ZS_SPEED]),
                                                  lim[L_MAX_BRAKE], dt))
    sp, _ = clamp_speed(abs(state[ZS_SPEED]), target, lim[L_MAX_SPEED], lim[L_MAX_ACCEL],
                        lim[L_MAX_BRAKE], dt)
    return sp


@njit(cache=True, inline="always")
def _steering(state: np.ndarray, speed: float, lim: np.ndarray, table: np.ndarray, n: int,
              hi: float, run_rests: bool, dt: float) -> float:
    """Steering angle for this step: the reference's curvature a step ahead plus
    critically damped feedback on lateral and heading error; pure pursuit when far off."""
    wb = lim[L_WHEELBASE]
    cdir = state[ZS_DIRECTION]
    x, y, psi = state[ZS_X], state[ZS_Y], state[ZS_HEADING]
    prog = state[ZS_PROGRESS]
    px, py, ph = state[ZS_REF_X], state[ZS_REF_Y], state[ZS_REF_HEADING]
    stretch = state[ZS_REF_STRETCH]
    # Feed-forward from a little ahead: half the time the steering needs to get to the
    # curvature there (rate-limited steering then meets the curve in the middle).
    ahead = 0.5 * speed * dt
    pk = 0.0
    for _ in range(3):
        _, _, _, pk, _, _, _ = _lookup(table, n, min(hi, prog + ahead / stretch), state)
        need = abs(math.atan(wb * pk) - state[ZS_STEER]) / lim[L_MAX_STEER_RATE]
        ahead = speed * (0.5 * dt + min(0.5 * need, PREVIEW_CAP))
    ey = -(x - px) * math.cos(ph) - (y - py) * math.sin(ph)
    epsi = wrap_angle(psi - ph)
    reach = max(wb, 0.6 * speed)
    if run_rests:  # close the errors before the stop: tighter as it comes up
        reach = max(LANDING_REACH * wb, min(reach, (hi - prog) * stretch / LANDING_SPAN))
    if abs(epsi) < 0.5 and abs(ey) < reach:
        kcmd = pk - ey / (reach * reach) - 2.0 * cdir * epsi / reach
    else:
        look = min(hi, prog + reach + abs(ey))
        gx, gy, _, _, _, _, _ = _lookup(table, n, look, state)
        dx, dy = gx - x, gy - y
        dist = math.hypot(dx, dy)
        kcmd = pk
        if dist > 1e-6:
            fx, fy = -math.sin(psi) * cdir, math.cos(psi) * cdir
            alpha = math.atan2(fx * dy - fy * dx, fx * dx + fy * dy)
            kcmd = cdir * 2.0 * math.sin(alpha) / dist
    steer, _ = clamp_steer(math.atan(wb * kcmd), state[ZS_STEER], lim[L_MAX_STEER],
                           lim[L_MAX_STEER_RATE], dt)
    return steer


@njit(cache=True, inline="always")
def _near_intent(intent: np.ndarray, j: int, state: np.ndarray, table: np.ndarray,
                 n: int) -> bool:
    """Close to the intent's previous frame, on its run, where the reference is (within
    SHADOW_OFFSET) the intent itself: the car then shadows the intent's feasible steering."""
    i = j - 1
    if (intent[I_RUN, i] != state[ZS_RUN] or intent[I_DIRECTION, i] != state[ZS_DIRECTION]
            or intent[I_RUN, j] != state[ZS_RUN]):
        return False
    if math.hypot(state[ZS_X] - intent[I_X, i], state[ZS_Y] - intent[I_Y, i]) > SHADOW_DISTANCE:
        return False
    if abs(wrap_angle(state[ZS_HEADING] - intent[I_HEADING, i])) > SHADOW_HEADING:
        return False
    _, _, _, _, offset, _, _ = _lookup(table, n, intent[I_DISTANCE, j], state)
    return abs(offset) <= SHADOW_OFFSET


@njit(cache=True, inline="always")
def _shadow_steering(intent: np.ndarray, j: int, state: np.ndarray, speed: float,
                     lim: np.ndarray, feasible: np.ndarray, marginal: np.ndarray,
                     dt: float) -> float:
    """Steering while shadowing the intent: its feasible steering at frame j, plus
    critically damped feedback on the lateral and heading error from the intent's path
    (softer inside a ramp, which leaves the path on purpose)."""
    wb = lim[L_WHEELBASE]
    cdir = state[ZS_DIRECTION]
    ph = state[ZS_REF_HEADING]
    ey = (-(state[ZS_X] - state[ZS_REF_X]) * math.cos(ph)
          - (state[ZS_Y] - state[ZS_REF_Y]) * math.sin(ph))
    epsi = wrap_angle(state[ZS_HEADING] - ph)
    reach = max(SHADOW_REACH * wb, SHADOW_TIME * speed)  # tight: the errors are small
    if marginal[j] == RAMP:
        reach *= RAMP_REACH
    kcmd = math.tan(feasible[j]) / wb - ey / (reach * reach) - 2.0 * cdir * epsi / reach
    steer, _ = clamp_steer(math.atan(wb * kcmd), state[ZS_STEER], lim[L_MAX_STEER],
                           lim[L_MAX_STEER_RATE], dt)
    return steer


@njit(cache=True, inline="always")
def _rejoins(intent: np.ndarray, j: int, state: np.ndarray, sp0: float, steer0: float,
             lim: np.ndarray, table: np.ndarray, n: int, feasible: np.ndarray,
             dt: float) -> bool:
    """Within a fraction of a millimetre of a feasible intent at frame j (and the
    reference is on it), and taking on its motion there from frame j - 1's speed ``sp0``
    and steering ``steer0`` keeps every limit."""
    if not (
        math.hypot(state[ZS_X] - intent[I_X, j], state[ZS_Y] - intent[I_Y, j]) < REJOIN_DISTANCE
        and abs(wrap_angle(state[ZS_HEADING] - intent[I_HEADING, j])) < REJOIN_HEADING
        and abs(state[ZS_SPEED] - intent[I_SPEED, j]) < REJOIN_SPEED
        and intent[I_DIRECTION, j] == state[ZS_DIRECTION]
    ):
        return False  # (checked first: the lookup below is only near the car)
    dref = math.atan(lim[L_WHEELBASE] * intent[I_CURVATURE, j])
    if abs(dref) > lim[L_MAX_STEER] or abs(dref - steer0) > lim[L_MAX_STEER_RATE] * dt:
        return False
    change = abs(intent[I_SPEED, j]) - abs(sp0)
    if change > lim[L_MAX_ACCEL] * dt or -change > lim[L_MAX_BRAKE] * dt:
        return False
    if abs(feasible[j] - dref) > EPS:
        return False  # inside a ramp the feasible steering is not the intent's
    _, _, _, _, offset, _, _ = _lookup(table, n, intent[I_DISTANCE, j], state)
    return abs(offset) <= OFFSET_EPS


@njit(cache=True, inline="always")
def _parked(intent: np.ndarray, state: np.ndarray, hi: float) -> bool:
    """Arrived at the end of the last run: the path has nothing after it."""
    return (int(state[ZS_RUN]) >= int(intent[I_RUN, intent.shape[1] - 1])
            and state[ZS_PROGRESS] >= hi - AT_STOP)


@njit(cache=True, inline="always")
def _drive_step(intent: np.ndarray, j: int, state: np.ndarray, lim: np.ndarray,
                table: np.ndarray, n: int, stops: np.ndarray, run_dir: np.ndarray,
                run_rests: np.ndarray, feasible: np.ndarray, marginal: np.ndarray,
                dt: float) -> None:
    """One frame off the intent: run, progress, timing, steering, arc step."""
    _next_run(intent, j, state, stops, run_dir)
    run = int(state[ZS_RUN])
    lo, hi = stops[run], stops[run + 1]
    _project(state, table, n, lo, hi, dt)
    sp0, steer0 = abs(state[ZS_SPEED]), state[ZS_STEER]
    sp1 = _timing(intent, j, state, lim, table, n, hi, run_rests[run] > 0, dt)
    if not marginal[j]:  # far off the limits: follow the reference until it rejoins
        state[ZS_SHADOW] = 0.0
    if sp0 == 0.0 and sp1 == 0.0 and _parked(intent, state, hi):
        steer1 = steer0  # nothing left to steer for
    elif state[ZS_SHADOW] > 0.0 and _near_intent(intent, j, state, table, n):
        steer1 = _shadow_steering(intent, j, state, sp1, lim, feasible, marginal, dt)
    else:
        steer1 = _steering(state, sp1, lim, table, n, hi, run_rests[run] > 0, dt)
    cdir = state[ZS_DIRECTION]
    x, y, psi, _, _ = advance(state[ZS_X], state[ZS_Y], state[ZS_HEADING], cdir * sp0, cdir * sp1,
                              steer0, steer1, lim[L_WHEELBASE], dt)
    state[ZS_X], state[ZS_Y], state[ZS_HEADING] = x, y, intent[I_HEADING, j] + wrap_angle(
        psi - intent[I_HEADING, j])
    state[ZS_SPEED], state[ZS_STEER] = cdir * sp1, steer1
    state[ZS_PROGRESS] = min(hi, state[ZS_PROGRESS] + 0.5 * (sp0 + sp1) * dt
                            / state[ZS_REF_STRETCH])


@njit(cache=True, inline="always")
def _write(out: np.ndarray, j: int, state: np.ndarray) -> None:
    out[Z_X, j], out[Z_Y, j], out[Z_HEADING, j] = state[ZS_X], state[ZS_Y], state[ZS_HEADING]
    out[Z_SPEED, j], out[Z_STEER, j] = state[ZS_SPEED], state[ZS_STEER]
    out[Z_PROGRESS, j] = state[ZS_PROGRESS]


@njit(cache=True)
def _track(frm: np.ndarray, j_from: int, state: np.ndarray, locked: bool, lim: np.ndarray,
           table: np.ndarray, n: int, stops: np.ndarray, run_dir: np.ndarray,
           run_rests: np.ndarray, feasible: np.ndarray, marginal: np.ndarray, dt: float,
           out: np.ndarray, flags: np.ndarray, on: np.ndarray, snap: np.ndarray) -> None:
    """The tracker from frame j_from to the end, ``state`` (and ``locked``: on the
    intent) being frame j_from - 1's: copies the intent while it is feasible, drives after
    it where not. Writes each frame's output, flags, whether it is on the intent (``on``)
    and the whole state (``snap``, (F, ZS_SLOTS))."""
    wb = lim[L_WHEELBASE]
    for j in range(j_from, frm.shape[1]):
        sp0, steer0 = state[ZS_SPEED], state[ZS_STEER]
        if locked:
            why = _intent_breaks(frm, j, state, lim, table, n, stops, run_rests, feasible,
                                 marginal, dt)
            if why:
                locked = False
                state[ZS_SHADOW] = 1.0 if why == 1 else 0.0
        if locked:
            _close_gap(state, sp0, frm[I_SPEED, j], dt)
            _copy_intent(frm, j, state, wb)
        else:
            _drive_step(frm, j, state, lim, table, n, stops, run_dir, run_rests, feasible,
                        marginal, dt)
            if _rejoins(frm, j, state, sp0, steer0, lim, table, n, feasible, dt):
                locked = True
                state[ZS_GAP_X] = state[ZS_X] - frm[I_X, j]
                state[ZS_GAP_Y] = state[ZS_Y] - frm[I_Y, j]
                _copy_intent(frm, j, state, wb)
        _write(out, j, state)
        flags[j] = _state_bits(sp0, state[ZS_SPEED], steer0, state[ZS_STEER], lim, dt)
        on[j] = locked
        snap[j, :] = state


@njit(cache=True, inline="always")
def _moving(out: np.ndarray, j: int) -> bool:
    return abs(out[Z_SPEED, j]) >= 1e-9


@njit(cache=True, inline="always")
def _window_start(out: np.ndarray, on: np.ndarray, j0: int, floor: int, lead: int) -> int:
    """The refinement window's first frame for a stretch off the intent from j0: up to
    ``lead`` frames earlier along the intent (the car may prepare for what comes), never
    back past ``floor`` (the last window's end), a rest or a change of gear."""
    a = j0 - 1
    if not on[a]:
        return a
    gear = out[Z_SPEED, j0]
    steps = 0
    while (a > floor and steps < lead and on[a - 1] and _moving(out, a - 1)
           and out[Z_SPEED, a - 1] * gear > 0.0):
        a -= 1
        steps += 1
    return a


@njit(cache=True, inline="always")
def _cusp_start(out: np.ndarray, a: int, floor: int, lead: int) -> tuple:
    """A window from a rest at a cusp (a: its last frame) may start up to ``lead`` frames
    before the car comes to rest there (never back past ``floor``, the last kept window's
    end), so that the way in prepares the way out: (that first frame, the first frame at
    rest), or (a, -1) where the window cannot span the cusp."""
    if _moving(out, a) or a <= floor or a + 1 >= out.shape[1]:
        return a, -1
    c = a
    while c - 1 > floor and not _moving(out, c - 1):
        c -= 1
    if c - 1 <= floor:
        return a, -1
    gear = out[Z_SPEED, c - 1]
    if gear * out[Z_SPEED, a + 1] >= 0.0:
        return a, -1  # (a hold: the same gear on both sides)
    s = c - 1
    steps = 0
    while (s > floor and steps < lead and _moving(out, s - 1)
           and out[Z_SPEED, s - 1] * gear > 0.0):
        s -= 1
        steps += 1
    if c - s < 2 * COARSE_STRIDE:
        return a, -1
    return s, c


@njit(cache=True, inline="always")
def _on_grid(out: np.ndarray, cusp: int, b: int, gear: float) -> int:
    """The window end nearest b that puts the cusp's rest on the coarse grid, which
    counts its frames back from the end in COARSE_STRIDE: earlier (the tracker then
    lands what is left, as it does after a part window), or later where that leaves no
    room and the motion goes on in ``gear``; -1 where neither does."""
    frames = out.shape[1]
    r = (b - cusp) % COARSE_STRIDE
    if r == 0:
        return b
    earlier = b - r
    if earlier >= cusp + 2 * COARSE_STRIDE:
        return earlier
    later = b + COARSE_STRIDE - r
    if later > frames - 1:
        return -1
    for f in range(b + 1, later + 1):
        if out[Z_SPEED, f] * gear < 0.0:
            return -1
    return later


@njit(cache=True, inline="always")
def _intent_breaks_limits(frm: np.ndarray, j: int, lim: np.ndarray, dt: float) -> bool:
    """The intent itself, from frame j - 1 to j, goes past a limit (steering angle or
    rate, speed, acceleration or braking)."""
    wb = lim[L_WHEELBASE]
    s0, s1 = math.atan(wb * frm[I_CURVATURE, j - 1]), math.atan(wb * frm[I_CURVATURE, j])
    if abs(s1) > lim[L_MAX_STEER] + EPS or abs(s1 - s0) > lim[L_MAX_STEER_RATE] * dt + EPS:
        return True
    v0, v1 = abs(frm[I_SPEED, j - 1]), abs(frm[I_SPEED, j])
    return (v1 > lim[L_MAX_SPEED] + EPS or v1 - v0 > lim[L_MAX_ACCEL] * dt + EPS
            or v0 - v1 > lim[L_MAX_BRAKE] * dt + EPS)


@njit(cache=True, inline="always")
def _quiet_end(frm: np.ndarray, lim: np.ndarray, j0: int, tail: int, lead: int,
               dt: float) -> int:
    """The first frame from j0 that is ``tail`` frames past the intent's last break of a
    limit and ``lead`` frames before its next (from there the intent is feasible, so a
    refined motion can hand back to the tracker on it, and the next window has room to
    prepare for what comes), or the last frame."""
    frames = frm.shape[1]
    b, bad = j0, j0
    while b < frames - 1:
        if _intent_breaks_limits(frm, b, lim, dt):
            bad = b
        if b > bad + tail + lead:
            return b - lead
        b += 1
    return b


@njit(cache=True, inline="always")
def _stretch_end(out: np.ndarray, on: np.ndarray, j0: int, frames: int) -> int:
    """The stretch off the intent from j0 ends where the tracker is back on the intent or
    at rest (the frame before a change of gear between frames), or at the last frame."""
    gear = out[Z_SPEED, j0]
    b = j0
    while b < frames - 1:
        b += 1
        if on[b] or not _moving(out, b):
            return b
        if out[Z_SPEED, b] * gear < 0.0:
            return b - 1
    return b


@njit(cache=True, inline="always")
def _load_window(frm: np.ndarray, out: np.ndarray, snap: np.ndarray, a: int, b: int,
                 cusp: int, lim: np.ndarray, table: np.ndarray, n: int, stops: np.ndarray,
                 dt: float, state: np.ndarray, zs: np.ndarray, us: np.ndarray,
                 q: np.ndarray) -> None:
    """The tracker's frames a..b as the refinement's states and controls, and its frames:
    the intent at matched time, each step's gear and each frame's speed cap. Where the
    window spans a cusp (``cusp``: the first frame the tracker rests there, else -1) the
    car rests on the frames the tracker rests, brakes within the limit on the way in and
    pays for resting off the cusp's key (beyond refine.FREE_MISS and FREE_TURN)."""
    steps = b - a
    gear = 1.0 if out[Z_SPEED, a + 1] >= 0.0 else -1.0
    for k in range(steps + 1):
        j = a + k
        zs[k, Q_X], zs[k, Q_Y], zs[k, Q_HEADING] = out[Z_X, j], out[Z_Y, j], out[Z_HEADING, j]
        zs[k, Q_SPEED], zs[k, Q_STEER] = abs(out[Z_SPEED, j]), out[Z_STEER, j]
        q[k, W_X], q[k, W_Y], q[k, W_HEADING] = frm[I_X, j], frm[I_Y, j], frm[I_HEADING, j]
        if k < steps and out[Z_SPEED, j + 1] != 0.0:
            gear = 1.0 if out[Z_SPEED, j + 1] > 0.0 else -1.0
        q[k, W_GEAR] = gear
        q[k, W_TOP] = lim[L_MAX_SPEED]
        q[k, W_LAND_WEIGHT] = 0.0
        if k > 0:
            us[k - 1, U_ACCEL] = zs[k, Q_SPEED] - zs[k - 1, Q_SPEED]
            us[k - 1, U_RATE] = zs[k, Q_STEER] - zs[k - 1, Q_STEER]
    if cusp < 0:
        return
    c = cusp - a
    k = c
    while k < steps and not _moving(out, a + k):
        q[k, W_TOP] = 0.0
        k += 1
    for k in range(c):  # the braking envelope into the rest
        q[k, W_TOP] = min(lim[L_MAX_SPEED], (c - k) * lim[L_MAX_BRAKE] * dt)
    run = int(snap[cusp - 1, ZS_RUN])
    px, py, ph, _, _, _, _ = _lookup(table, n, stops[run + 1], state)
    q[c, W_LAND_X], q[c, W_LAND_Y] = px, py
    q[c, W_LAND_HEADING] = frm[I_HEADING, cusp] + wrap_angle(ph - frm[I_HEADING, cusp])
    q[c, W_LAND_WEIGHT] = STOP_WEIGHT


@njit(cache=True, inline="always")
def _window_target(frm: np.ndarray, out: np.ndarray, snap: np.ndarray, b: int,
                   wb: float, table: np.ndarray, n: int, stops: np.ndarray,
                   state: np.ndarray, target: np.ndarray) -> bool:
    """Where the car must be at the window's end b: at rest on its run's stop where the
    tracker rests there (returns True; also where it rests there on the intent, so the
    refined motion too must come to rest, not crawl the last millimetres), else the
    intent's state at b."""
    if not _moving(out, b):
        run = int(snap[b, ZS_RUN])
        px, py, ph, _, _, _, _ = _lookup(table, n, stops[run + 1], state)
        target[Q_X], target[Q_Y] = px, py
        target[Q_HEADING] = ph
        target[Q_SPEED], target[Q_STEER] = 0.0, math.nan  # (any steering at rest)
        return True
    target[Q_X], target[Q_Y], target[Q_HEADING] = frm[I_X, b], frm[I_Y, b], frm[I_HEADING, b]
    target[Q_SPEED] = abs(frm[I_SPEED, b])
    target[Q_STEER] = math.atan(wb * frm[I_CURVATURE, b])
    return False


@njit(cache=True, inline="always")
def _lands(zs: np.ndarray, n: int, target: np.ndarray, out: np.ndarray, b: int) -> bool:
    """The refined window lands on its stop no worse than the tracker did (or within the
    tolerance of a landing: 5 cm, 1 degree)."""
    miss = math.hypot(zs[n, Q_X] - target[Q_X], zs[n, Q_Y] - target[Q_Y])
    was = math.hypot(out[Z_X, b] - target[Q_X], out[Z_Y, b] - target[Q_Y])
    turn = abs(wrap_angle(zs[n, Q_HEADING] - target[Q_HEADING]))
    turned = abs(wrap_angle(out[Z_HEADING, b] - target[Q_HEADING]))
    return miss <= max(was, LAND_MISS) and turn <= max(turned, LAND_HEADING)


@njit(cache=True, inline="always")
def _come_to_rest(zs: np.ndarray, us: np.ndarray, n: int, lim: np.ndarray, dt: float,
                  q: np.ndarray, target: np.ndarray, weight: float) -> float:
    """A window that stops ends at rest exactly: its last step brakes the last crawl (below
    LAND_SPEED) away where the braking limit allows. Returns the window's new cost (inf
    where it cannot)."""
    if zs[n, Q_SPEED] >= LAND_SPEED or zs[n - 1, Q_SPEED] > lim[L_MAX_BRAKE] * dt:
        return math.inf
    us[n - 1, U_ACCEL] = -zs[n - 1, Q_SPEED]
    step_state(zs[n - 1], us[n - 1, U_ACCEL], us[n - 1, U_RATE], q[n - 1, W_GEAR],
               lim[L_WHEELBASE], dt, zs[n])
    zs[n, Q_SPEED] = 0.0
    return window_cost(zs, us, n, q, target, weight, lim, dt)


@njit(cache=True, inline="always")
def _store_window(frm: np.ndarray, zs: np.ndarray, q: np.ndarray, a: int, b: int,
                  stop: bool, lim: np.ndarray, table: np.ndarray, n: int, stops: np.ndarray,
                  run_dir: np.ndarray, dt: float,
                  state: np.ndarray, out: np.ndarray, flags: np.ndarray, on: np.ndarray,
                  snap: np.ndarray) -> None:
    """The refined frames a + 1..b into the output, with their flags, progress (projected
    onto the reference, as the tracker does; at rest at a cusp, arrived at its stop, and
    on along the next run once the intent has taken it) and whole state."""
    state[:] = snap[a]
    state[ZS_GAP_X], state[ZS_GAP_Y] = 0.0, 0.0
    for k in range(1, b - a + 1):
        j = a + k
        _next_run(frm, j, state, stops, run_dir)  # (pulling away from a stop)
        run = int(state[ZS_RUN])
        lo, hi = stops[run], stops[run + 1]
        gear = q[k - 1, W_GEAR]
        v0 = state[ZS_SPEED]
        sp0 = abs(v0)
        steer0 = state[ZS_STEER]
        state[ZS_X], state[ZS_Y] = zs[k, Q_X], zs[k, Q_Y]
        state[ZS_HEADING] = frm[I_HEADING, j] + wrap_angle(zs[k, Q_HEADING] - frm[I_HEADING, j])
        sp1 = zs[k, Q_SPEED]
        state[ZS_PROGRESS] = min(hi, state[ZS_PROGRESS] + 0.5 * (sp0 + sp1) * dt
                                 / state[ZS_REF_STRETCH])
        _project(state, table, n, lo, hi, dt)
        state[ZS_SPEED], state[ZS_STEER] = gear * sp1, zs[k, Q_STEER]
        if (stop and k == b - a) or (k < b - a and q[k, W_TOP] == 0.0):
            state[ZS_PROGRESS] = hi  # landed: arrived at the stop
        _write(out, j, state)
        flags[j] = _state_bits(v0, state[ZS_SPEED], steer0, state[ZS_STEER], lim, dt)
        on[j] = False
        snap[j, :] = state


@njit(cache=True, inline="always")
def _largest_error(zs: np.ndarray, q: np.ndarray, n: int) -> float:
    worst = 0.0
    for k in range(n + 1):
        worst = max(worst, math.hypot(zs[k, Q_X] - q[k, W_X], zs[k, Q_Y] - q[k, W_Y]))
    return worst


@njit(cache=True, inline="always")
def _rests_on_cusp(zs: np.ndarray, q: np.ndarray, c: int) -> bool:
    """At rest at window frame c, within LAND_MISS and LAND_HEADING of the cusp's key."""
    miss = math.hypot(zs[c, Q_X] - q[c, W_LAND_X], zs[c, Q_Y] - q[c, W_LAND_Y])
    turn = abs(wrap_angle(zs[c, Q_HEADING] - q[c, W_LAND_HEADING]))
    return zs[c, Q_SPEED] <= 1e-9 and miss <= LAND_MISS and turn <= LAND_HEADING


@njit(cache=True, inline="always")
def _try_window(frm: np.ndarray, a: int, b: int, cusp: int, lim: np.ndarray,
                table: np.ndarray, n: int, stops: np.ndarray, run_dir: np.ndarray,
                run_rests: np.ndarray, feasible: np.ndarray, marginal: np.ndarray, dt: float,
                out: np.ndarray, flags: np.ndarray, on: np.ndarray, snap: np.ndarray,
                window: tuple, scratch: tuple, state: np.ndarray, iterations: int) -> bool:
    """Re-plan frames a..b (``window``: the refinement's states, controls, frames and
    target; ``scratch``: :func:`~realtime.solver.refine.optimise`'s work arrays; ``cusp``:
    the first frame the tracker rests at a cusp inside the window, else -1); keep the
    result (and track on from b) where it costs less than the tracker's motion and, where
    the window ends at a stop or spans a cusp, lands there no worse."""
    zs, us, q, target = window
    steps = b - a
    state[ZS_HINT] = 0
    _load_window(frm, out, snap, a, b, cusp, lim, table, n, stops, dt, state, zs, us, q)
    stop = _window_target(frm, out, snap, b, lim[L_WHEELBASE], table, n, stops, state,
                          target)
    weight = STOP_WEIGHT if stop else REJOIN_WEIGHT
    if _largest_error(zs, q, steps) <= SKIP_ERROR:
        return False  # as close as a capture's tolerance already: left as it is
    before, after, _ = refine_window(zs, us, steps, q, target, weight, lim, dt, scratch,
                                     iterations)
    if stop and after < before:
        after = _come_to_rest(zs, us, steps, lim, dt, q, target, weight)
    if not (after < before and (not stop or _lands(zs, steps, target, out, b))):
        return False
    if cusp >= 0 and not _rests_on_cusp(zs, q, cusp - a):
        return False
    _store_window(frm, zs, q, a, b, stop, lim, table, n, stops, run_dir, dt, state, out,
                  flags, on, snap)
    if b + 1 < frm.shape[1]:
        state[:] = snap[b]
        _track(frm, b + 1, state, False, lim, table, n, stops, run_dir, run_rests, feasible,
               marginal, dt, out, flags, on, snap)
    return True


@njit(cache=True, inline="always")
def _error_from(frm: np.ndarray, out: np.ndarray, a: int, h: int) -> float:
    """Sum of squared distances from the intent at matched time, frames a..h - 1."""
    total = 0.0
    for j in range(a, h):
        dx, dy = out[Z_X, j] - frm[I_X, j], out[Z_Y, j] - frm[I_Y, j]
        total += dx * dx + dy * dy
    return total


@njit(cache=True, inline="always")
def _within_limits(out: np.ndarray, a: int, lim: np.ndarray, dt: float) -> bool:
    """Every frame from a on keeps every limit (a last guard on what a window leaves)."""
    tol = 1e-9
    for j in range(max(a, 1), out.shape[1]):
        v0, v1 = out[Z_SPEED, j - 1], out[Z_SPEED, j]
        s0, s1 = out[Z_STEER, j - 1], out[Z_STEER, j]
        if abs(s1) > lim[L_MAX_STEER] + tol or abs(s1 - s0) > lim[L_MAX_STEER_RATE] * dt + tol:
            return False
        if abs(v1) > lim[L_MAX_SPEED] + tol:
            return False
        if v0 * v1 >= 0.0:
            change = abs(v1) - abs(v0)
            if change > lim[L_MAX_ACCEL] * dt + tol or -change > lim[L_MAX_BRAKE] * dt + tol:
                return False
    return True


@njit(cache=True, inline="always")
def _attempt(frm: np.ndarray, a: int, b: int, cusp: int, lim: np.ndarray, table: np.ndarray,
             n: int, stops: np.ndarray, run_dir: np.ndarray, run_rests: np.ndarray,
             feasible: np.ndarray, marginal: np.ndarray, dt: float, out: np.ndarray,
             flags: np.ndarray, on: np.ndarray, snap: np.ndarray, window: tuple,
             scratch: tuple, keep: tuple, state: np.ndarray, iterations: int,
             still: int) -> bool:
    """:func:`_try_window`, undone where the motion it leaves (the tracker going on from the
    window's end) is not closer to the intent from the window on, breaks a limit, or does
    not come to rest at the path's end as well as before."""
    keep_out, keep_flags, keep_on, keep_snap = keep
    keep_out[:, :] = out
    keep_flags[:] = flags
    keep_on[:] = on
    keep_snap[:, :] = snap
    if not _try_window(frm, a, b, cusp, lim, table, n, stops, run_dir, run_rests, feasible,
                       marginal, dt, out, flags, on, snap, window, scratch, state, iterations):
        return False
    last_run = int(frm[I_RUN, frm.shape[1] - 1])
    end = stops[last_run + 1]
    state[ZS_HINT] = 0
    settled, was = _settled(out, snap, last_run, end), _settled(keep_out, keep_snap, last_run, end)
    # (from the frame both cars and the intent rest on, nothing changes: the sums stop
    # there, so the choice is the same over any range that long)
    h = min(frm.shape[1], max(settled, was, still) + 1)
    if (_error_from(frm, out, a, h) < _error_from(frm, keep_out, a, h)
            and _within_limits(out, a, lim, dt)
            and _ends_as_well(out, keep_out, settled, was, table, n, end, state)):
        return True
    out[:, :] = keep_out
    flags[:] = keep_flags
    on[:] = keep_on
    snap[:, :] = keep_snap
    return False


@njit(cache=True, inline="always")
def _lead_tail(dt: float) -> tuple:
    return int(LEAD_TIME / dt), int(TAIL_TIME / dt)


def range_margin(fps: float) -> int:
    """Frames the zero rig needs past the last key for its answer not to depend on where
    the range ends (a window may reach TAIL_TIME past the intent's last limit bite, and
    only ends there if LEAD_TIME more is quiet)."""
    lead, tail = _lead_tail(1.0 / fps)
    return lead + tail + 3


@njit(cache=True, inline="always")
def _intent_still_from(frm: np.ndarray) -> int:
    """The first frame from which the intent holds its last pose."""
    f = frm.shape[1] - 1
    j = f
    while (j > 0 and frm[I_SPEED, j - 1] == 0.0 and frm[I_X, j - 1] == frm[I_X, f]
           and frm[I_Y, j - 1] == frm[I_Y, f] and frm[I_HEADING, j - 1] == frm[I_HEADING, f]):
        j -= 1
    return j


@njit(cache=True)
def _refine(frm: np.ndarray, lim: np.ndarray, table: np.ndarray, n: int, stops: np.ndarray,
            run_dir: np.ndarray, run_rests: np.ndarray, feasible: np.ndarray,
            marginal: np.ndarray, dt: float, out: np.ndarray, flags: np.ndarray,
            on: np.ndarray, snap: np.ndarray, window: tuple, scratch: tuple, keep: tuple,
            state: np.ndarray, iterations: int) -> None:
    """Every stretch off the intent, in order, re-planned (:mod:`realtime.solver.refine`)
    where that brings the car closer to the intent (and lands it on a stop no worse): the
    part of the stretch up to TAIL_TIME after the intent last breaks a limit first (so an
    edit far along the take leaves the motion before it alone), and where that does not
    pay, the whole stretch; the tracker then goes on from the new window's end. A stretch
    that pulls away from a cusp is first tried with the way into the cusp
    (:func:`_cusp_start`)."""
    frames = frm.shape[1]
    lead, tail = _lead_tail(dt)
    still = _intent_still_from(frm)
    floor, landed, j = 0, 0, 1  # (the last window's end, the last kept one's)
    while j < frames and iterations > 0:
        if on[j] or not _moving(out, j):
            j += 1
            continue
        a = _window_start(out, on, j, floor, lead)
        whole = _stretch_end(out, on, j, frames)
        part = min(_quiet_end(frm, lim, j, tail, lead, dt), whole)
        b = part
        kept = False
        s, cusp = _cusp_start(out, a, landed, lead)
        if cusp >= 0:
            for end in (part, whole):
                e = _on_grid(out, cusp, end, out[Z_SPEED, j])
                if not kept and e > 0 and (end == part or part < whole):
                    kept = _attempt(frm, s, e, cusp, lim, table, n, stops, run_dir, run_rests,
                                    feasible, marginal, dt, out, flags, on, snap, window,
                                    scratch, keep, state, iterations, still)
                    b = e if kept else b
        if not kept:
            kept = _attempt(frm, a, part, -1, lim, table, n, stops, run_dir, run_rests,
                            feasible, marginal, dt, out, flags, on, snap, window, scratch,
                            keep, state, iterations, still)
        if not kept and part < whole:
            kept = _attempt(frm, a, whole, -1, lim, table, n, stops, run_dir, run_rests,
                            feasible, marginal, dt, out, flags, on, snap, window, scratch,
                            keep, state, iterations, still)
            b = whole if kept else b
        floor, j = b, b + 1
        landed = b if kept else landed


@njit(cache=True, inline="always")
def _settled(out: np.ndarray, snap: np.ndarray, last_run: int, end: float) -> int:
    """The first frame from which the vehicle rests at its path's end (F: never)."""
    frames = out.shape[1]
    if frames == 1:
        return 0
    first = frames
    for j in range(frames - 1, -1, -1):
        if (abs(out[Z_SPEED, j]) < 1e-9 and int(snap[j, ZS_RUN]) >= last_run
                and snap[j, ZS_PROGRESS] >= end - AT_STOP):
            first = j
        else:
            break
    return first


@njit(cache=True, inline="always")
def _ends_as_well(out: np.ndarray, seed: np.ndarray, settled: int, seed_settled: int,
                  table: np.ndarray, n: int, end: float, state: np.ndarray) -> bool:
    """The refined motion comes to rest at the path's end as the tracker's did: no later
    (if that did) and no further off it (or within a landing's tolerance)."""
    frames = out.shape[1]
    if seed_settled < frames and settled >= frames:
        return False
    px, py, ph, _, _, _, _ = _lookup(table, n, end, state)
    f = frames - 1
    miss = math.hypot(out[Z_X, f] - px, out[Z_Y, f] - py)
    was = math.hypot(seed[Z_X, f] - px, seed[Z_Y, f] - py)
    turn = abs(wrap_angle(out[Z_HEADING, f] - ph))
    turned = abs(wrap_angle(seed[Z_HEADING, f] - ph))
    return miss <= max(was, LAND_MISS) and turn <= max(turned, LAND_HEADING)


@njit(cache=True, nogil=True)
def integrate_zero_rig(
    dt: float,
    intent: np.ndarray,  # (V, FRAME_ROWS, F): the intent block's frames (I_* rows)
    reference: np.ndarray,  # (V, REF_ROWS, N): the path the car follows when off the intent
    table_n: np.ndarray,  # (V,)
    stops: np.ndarray,  # (V, R + 1) distance where each run starts (and the last ends)
    run_dir: np.ndarray,  # (V, R) direction of each run (runs are split at stops)
    run_rests: np.ndarray,  # (V, R) 1 where the run ends at rest, 0 where the path ends moving
    limits: np.ndarray,  # (V, LIMIT_COLUMNS)
    out: np.ndarray,  # (V, ZERO_ROWS, F)
    flags: np.ndarray,  # (V, F) int: LIMIT_* bits of the state on each frame
    settled: np.ndarray,  # (V,) int: first frame from which the vehicle rests at its end
    iterations: int = ITERATIONS,  # of each refinement window (0: the tracker alone)
) -> None:
    n_vehicles = intent.shape[0]
    frames = intent.shape[2]
    state = np.empty(ZS_SLOTS)
    feasible = np.empty(frames)
    marginal = np.empty(frames, dtype=np.int8)
    on = np.zeros(frames, dtype=np.bool_)
    snap = np.zeros((frames, ZS_SLOTS))
    window = (np.zeros((frames + 1, Q_SLOTS)), np.zeros((frames, U_SLOTS)),
              np.zeros((frames + 1, W_SLOTS)), np.zeros(Q_SLOTS))
    coarse = frames // COARSE_STRIDE + 1
    scratch = ((np.zeros((frames + 1, Q_SLOTS)), np.zeros((frames, U_SLOTS)),
                np.zeros((frames, U_SLOTS)), np.zeros((frames, U_SLOTS, Q_SLOTS)),
                np.zeros((frames + 1, Q_SLOTS)), np.zeros((frames, U_SLOTS))),
               (np.zeros((coarse + 1, Q_SLOTS)), np.zeros((coarse, U_SLOTS)),
                np.zeros((coarse + 1, W_SLOTS)), np.zeros((frames, U_SLOTS))))
    keep = (np.zeros((ZERO_ROWS, frames)), np.zeros(frames, np.int64),
            np.zeros(frames, dtype=np.bool_), np.zeros((frames, ZS_SLOTS)))
    refine_state = np.empty(ZS_SLOTS)
    for v in range(n_vehicles):
        state[:] = 0.0
        state[ZS_REF_STRETCH], state[ZS_REF_TOP] = 1.0, NO_LIMIT
        lim, frm, table, n = limits[v], intent[v], reference[v], table_n[v]
        feasible_steer(frm, lim, dt, feasible, marginal)
        state[ZS_SHADOW] = 0.0
        _copy_intent(frm, 0, state, lim[L_WHEELBASE])
        # The first key may already ask too much: start at the limit.
        state[ZS_STEER] = max(-lim[L_MAX_STEER], min(lim[L_MAX_STEER], state[ZS_STEER]))
        sp = min(abs(state[ZS_SPEED]), lim[L_MAX_SPEED])
        state[ZS_SPEED] = sp if state[ZS_SPEED] >= 0 else -sp
        locked = (state[ZS_STEER] == math.atan(lim[L_WHEELBASE] * frm[I_CURVATURE, 0])
                  and state[ZS_SPEED] == frm[I_SPEED, 0])
        _write(out[v], 0, state)
        flags[v, 0] = _state_bits(state[ZS_SPEED], state[ZS_SPEED], state[ZS_STEER],
                                  state[ZS_STEER], lim, dt)
        on[0] = locked
        snap[0, :] = state
        _track(frm, 1, state, locked, lim, table, n, stops[v], run_dir[v], run_rests[v],
               feasible, marginal, dt, out[v], flags[v], on, snap)
        last_run = int(frm[I_RUN, frames - 1])
        end = stops[v, last_run + 1]
        settled[v] = _settled(out[v], snap, last_run, end)
        if iterations > 0:  # (_refine walks the stretches off the intent, if any)
            # (every window _refine keeps lands no worse than the motion before it, so the
            # whole lands no worse than the tracker's)
            _refine(frm, lim, table, n, stops[v], run_dir[v], run_rests[v], feasible,
                    marginal, dt, out[v], flags[v], on, snap, window, scratch, keep,
                    refine_state, iterations)
            settled[v] = _settled(out[v], snap, last_run, end)


def limit_rows(wheelbase: np.ndarray, max_speed: np.ndarray, max_steer: np.ndarray,
               steer_rate: np.ndarray, accel: np.ndarray, brake: np.ndarray) -> np.ndarray:
    """The (V, LIMIT_COLUMNS) limits array from per-vehicle values (NO_LIMIT where none)."""
    rows = np.empty((len(wheelbase), LIMIT_COLUMNS))
    rows[:, L_WHEELBASE], rows[:, L_MAX_SPEED], rows[:, L_MAX_STEER] = (
        wheelbase, max_speed, max_steer)
    rows[:, L_MAX_STEER_RATE], rows[:, L_MAX_ACCEL], rows[:, L_MAX_BRAKE] = steer_rate, accel, brake
    return rows
