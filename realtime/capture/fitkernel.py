"""Compiled core of key fitting: fit one Bezier segment to a stretch of samples and
measure it exactly as the solver will evaluate it.

A segment runs from sample ``a`` to sample ``b`` in one direction. Its end keys take the
samples' positions, headings and speeds (pinned), so only the two handle lengths are
free. They are fitted by linear least squares on the Bezier's Bernstein form (the
position is linear in the handle lengths for fixed parameters), alternating with
re-parametrisation: first Newton projection of each sample onto the curve (shape), then
the parameter the solver's timing curve reaches at the sample's time (synchronized
distance). The result is checked with the solver's own kernels (``build_segments``,
``build_slopes``, ``hermite``, ``pose_on_segment``), so a segment accepted here is
reproduced by the solver to the same error. A segment is also accepted only if the
intent it describes is feasible for the rig (steering angle and rate, speed,
acceleration and braking), so that the zero rig follows it exactly.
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
from realtime.solver.layout import (
    K_HEADING,
    K_REVERSE,
    K_SPEED,
    K_T,
    K_TAN_IN,
    K_TAN_OUT,
    K_X,
    K_Y,
    KEY_COLUMNS,
    L_MAX_ACCEL,
    L_MAX_BRAKE,
    L_MAX_SPEED,
    L_MAX_STEER,
    L_MAX_STEER_RATE,
    L_WHEELBASE,
)
from realtime.solver.path import TABLE_SAMPLES, build_segments, evaluate, param_at, pose_on_segment
from realtime.solver.timing import build_slopes, hermite

# The limits array handed to the kernel has the zero rig's layout (inf = no limit).
# Slots of a segment's result.
(R_OK, R_TAN_OUT, R_TAN_IN, R_POSITION, R_HEADING, R_WORST, R_STEER_START, R_STEER_END,
 R_RATE_START, R_RATE_END, R_REASON) = range(11)
RESULT_SLOTS = 11
# Why a segment failed (R_REASON); the first check that failed is kept.
(FAIL_NONE, FAIL_POSITION, FAIL_HEADING, FAIL_STEER, FAIL_SPEED, FAIL_ACCEL, FAIL_BRAKE,
 FAIL_STEER_RATE, FAIL_JUNCTION, FAIL_PINNED, FAIL_HANDLES, FAIL_END_STEER) = range(12)
MIN_HANDLE = 1e-3  # m: handle lengths must be positive
FEASIBLE_MARGIN = 1.0 - 1e-6  # fitted rates stay this fraction inside each limit
# Where the drive itself was at a limit, the fitted intent may ask this much more (the
# zero rig then clips it, as it clipped the drive): a cubic cannot hold a limit exactly.
AT_LIMIT_SLACK = np.array([1.002, 1.002, 1.6, 1.1, 1.1])  # speed, steer, rate, accel, brake
REFINE_ROUNDS = 4
# rad: where the drive is at its steering lock or rate, a segment ends this close to the
# drive's steering (a lag or lead there cannot be made up by the next segment).
END_STEER_MATCH = 0.01


@njit(cache=True)
def _allow(bits: int, bit: int, slot: int) -> float:
    return AT_LIMIT_SLACK[slot] if bits & bit else FEASIBLE_MARGIN


@njit(cache=True)
def _solve_handles(px: np.ndarray, py: np.ndarray, u: np.ndarray, a: int, b: int,
                   p0x: float, p0y: float, p3x: float, p3y: float,
                   f0x: float, f0y: float, f3x: float, f3y: float,
                   lo: float, hi: float) -> tuple:
    """Handle lengths minimising the squared distance of samples a..b to the curve at
    parameters u (least squares, 2x2 normal equations), clamped to [lo, hi]."""
    s11 = s12 = s22 = r1 = r2 = 0.0
    dot = f0x * f3x + f0y * f3y
    for k in range(a, b + 1):
        t = u[k - a]
        w = 1.0 - t
        c0, c1, c2, c3 = w * w * w, 3.0 * w * w * t, 3.0 * w * t * t, t * t * t
        rx = px[k] - (c0 + c1) * p0x - (c2 + c3) * p3x
        ry = py[k] - (c0 + c1) * p0y - (c2 + c3) * p3y
        s11 += c1 * c1
        s12 -= c1 * c2 * dot
        s22 += c2 * c2
        r1 += c1 * (f0x * rx + f0y * ry)
        r2 -= c2 * (f3x * rx + f3y * ry)
    det = s11 * s22 - s12 * s12
    if abs(det) < 1e-18:
        return (lo + hi) / 2.0, (lo + hi) / 2.0
    alpha = (r1 * s22 - r2 * s12) / det
    beta = (s11 * r2 - s12 * r1) / det
    return min(max(alpha, lo), hi), min(max(beta, lo), hi)


@njit(cache=True)
def _solve_handles_g2(px: np.ndarray, py: np.ndarray, u: np.ndarray, a: int, b: int,
                      p0x: float, p0y: float, p3x: float, p3y: float,
                      f0x: float, f0y: float, f3x: float, f3y: float,
                      lo: float, hi: float, kappa: float) -> tuple:
    """Handle lengths as :func:`_solve_handles`, with the curvature at the start fixed to
    ``kappa`` (geometric, signed), so the path is curvature-continuous at the key and the
    steering does not step there.

    The start curvature is (2/3)(c - beta s) / alpha^2 with c = f0 x (P3 - P0) and
    s = f0 x f3, so beta follows from alpha, and the squared error is a quartic in alpha
    whose five sums are gathered in one pass; its minimum over [lo, hi] is found on a
    grid and polished by Newton steps.
    """
    c = f0x * (p3y - p0y) - f0y * (p3x - p0x)
    sn = f0x * f3y - f0y * f3x
    if abs(sn) < 1e-3:  # end headings (nearly) parallel: beta cannot set the curvature
        return _solve_handles(px, py, u, a, b, p0x, p0y, p3x, p3y, f0x, f0y, f3x, f3y, lo, hi)
    beta0, beta2 = c / sn, -1.5 * kappa / sn
    sww = swa = saa = swb = sab = sbb = 0.0
    for k in range(a, b + 1):
        t = u[k - a]
        w = 1.0 - t
        c0, c1, c2, c3 = w * w * w, 3.0 * w * w * t, 3.0 * w * t * t, t * t * t
        # residual with beta = beta0 (the alpha-free part), then the alpha terms
        wx = px[k] - (c0 + c1) * p0x - (c2 + c3) * p3x + beta0 * c2 * f3x
        wy = py[k] - (c0 + c1) * p0y - (c2 + c3) * p3y + beta0 * c2 * f3y
        ax, ay = c1 * f0x, c1 * f0y
        bx, by = beta2 * c2 * f3x, beta2 * c2 * f3y
        sww += wx * wx + wy * wy
        swa += wx * ax + wy * ay
        saa += ax * ax + ay * ay
        swb += wx * bx + wy * by
        sab += ax * bx + ay * by
        sbb += bx * bx + by * by
    best, best_alpha = np.inf, -1.0
    steps = 48
    for i in range(steps + 1):
        alpha = lo * (hi / lo) ** (i / steps)
        beta = beta0 + beta2 * alpha * alpha
        if beta < lo or beta > hi:
            continue
        a2 = alpha * alpha
        r = sww - 2.0 * alpha * swa + a2 * (saa + 2.0 * swb) - 2.0 * a2 * alpha * sab \
            + a2 * a2 * sbb
        if r < best:
            best, best_alpha = r, alpha
    if best_alpha < 0:
        return -1.0, -1.0  # no handles give this curvature
    alpha = best_alpha
    for _ in range(4):
        d1 = -2.0 * swa + 2.0 * alpha * (saa + 2.0 * swb) - 6.0 * alpha * alpha * sab \
            + 4.0 * alpha ** 3 * sbb
        d2 = 2.0 * (saa + 2.0 * swb) - 12.0 * alpha * sab + 12.0 * alpha * alpha * sbb
        if d2 <= 0:
            break
        nxt = alpha - d1 / d2
        beta = beta0 + beta2 * nxt * nxt
        if not (lo <= nxt <= hi and lo <= beta <= hi):
            break
        alpha = nxt
    return alpha, beta0 + beta2 * alpha * alpha


@njit(cache=True)
def _segment_keys(keys: np.ndarray, t: np.ndarray, x: np.ndarray, y: np.ndarray,
                  psi: np.ndarray, speed: np.ndarray, a: int, b: int, direction: float,
                  alpha: float, beta: float) -> None:
    """The two keys of segment a..b, packed as the solver packs them."""
    for row, k in ((0, a), (1, b)):
        keys[row, :] = np.nan
        keys[row, K_T], keys[row, K_X], keys[row, K_Y] = t[k], x[k], y[k]
        keys[row, K_HEADING] = psi[k]
        keys[row, K_SPEED] = abs(speed[k])
    keys[0, K_TAN_OUT] = alpha
    keys[1, K_TAN_IN] = beta
    keys[0, K_REVERSE] = 0.0
    keys[1, K_REVERSE] = 1.0 if direction < 0 else 0.0


@njit(cache=True)
def _g2_roots(p0x: float, p0y: float, p3x: float, p3y: float, f0x: float, f0y: float,
              f3x: float, f3y: float, k0: float, k3: float, lo: float, hi: float,
              roots: np.ndarray) -> int:
    """Handle lengths of the cubics that interpolate both ends' position, tangent and
    curvature (geometric Hermite interpolation, de Boor, Hoellig and Sabin 1987: sixth
    order accurate). With A = 2/3 f0 x d, B = 2/3 d x f3, S = 2/3 f0 x f3 the end
    curvatures give k0 alpha^2 = A - S beta and k3 beta^2 = B - S alpha; eliminating beta
    leaves a quartic in alpha, whose roots in [lo, hi] are bracketed on a grid and
    bisected. Writes up to 4 (alpha, beta) rows into ``roots``; returns how many."""
    dx, dy = p3x - p0x, p3y - p0y
    A = 2.0 / 3.0 * (f0x * dy - f0y * dx)
    B = 2.0 / 3.0 * (dx * f3y - dy * f3x)
    S = 2.0 / 3.0 * (f0x * f3y - f0y * f3x)
    found = 0
    if abs(S) < 1e-9:
        if abs(k0) < 1e-12 or abs(k3) < 1e-12 or A / k0 <= 0 or B / k3 <= 0:
            return 0
        alpha, beta = math.sqrt(A / k0), math.sqrt(B / k3)
        if lo <= alpha <= hi and lo <= beta <= hi:
            roots[0, 0], roots[0, 1] = alpha, beta
            return 1
        return 0
    steps = 64
    prev_a = lo
    prev_g = k3 * (A - k0 * lo * lo) ** 2 - S * S * (B - S * lo)
    for i in range(1, steps + 1):
        a = lo * (hi / lo) ** (i / steps)
        g = k3 * (A - k0 * a * a) ** 2 - S * S * (B - S * a)
        if prev_g == 0.0 or prev_g * g < 0.0:
            left, right, gl = prev_a, a, prev_g
            for _ in range(40):
                mid = 0.5 * (left + right)
                gm = k3 * (A - k0 * mid * mid) ** 2 - S * S * (B - S * mid)
                if gl * gm <= 0.0:
                    right = mid
                else:
                    left, gl = mid, gm
            alpha = 0.5 * (left + right)
            beta = (A - k0 * alpha * alpha) / S
            if lo <= beta <= hi and found < roots.shape[0]:
                roots[found, 0], roots[found, 1] = alpha, beta
                found += 1
        prev_a, prev_g = a, g
    return found


@njit(cache=True)
def _handles(px, py, u, a, b, p0x, p0y, p3x, p3y, f0x, f0y, f3x, f3y, lo, hi, kappa) -> tuple:
    if math.isnan(kappa):
        return _solve_handles(px, py, u, a, b, p0x, p0y, p3x, p3y, f0x, f0y, f3x, f3y, lo, hi)
    return _solve_handles_g2(px, py, u, a, b, p0x, p0y, p3x, p3y, f0x, f0y, f3x, f3y, lo, hi,
                             kappa)


@njit(cache=True)
def fit_segment(t: np.ndarray, x: np.ndarray, y: np.ndarray, psi: np.ndarray,
                speed: np.ndarray, curvature: np.ndarray, at_limit: np.ndarray, a: int,
                b: int, direction: float,
                limits: np.ndarray,
                tolerance: float, heading_tolerance: float, moving: float,
                steer_before: float, rate_before: float, junction_time: float,
                hold: bool, result: np.ndarray) -> None:
    """Fit and check segment a..b (inclusive sample indices), writing ``result``.

    ``steer_before`` and ``rate_before`` are the steering angle and rate at the end of
    the previous segment (NaN: none to match). At the key between them the steering may
    step only as far as the rate limit allows within ``junction_time`` (one frame, or a
    whole stop when ``hold``: the wheels turn while the vehicle stands). ``at_limit``
    (N,) holds the LIMIT_* bits the drive was at near each sample, ``curvature`` (N,) the
    drive's vehicle curvature (NaN where unknown). Where both ends' curvatures are known
    (the start's from the previous segment's end, the end's from the drive), the cubic
    that interpolates them is tried first; otherwise, or when it does not fit, the
    handles are fitted by least squares. Where the drive is at its steering lock or rate
    at ``b``, the segment must end on the drive's steering (within ``END_STEER_MATCH``):
    the next segment could not make up a lag or lead there within the limits.
    Result slots: R_OK (1 when within tolerance and feasible), the handle lengths, the
    largest position (m) and heading (rad) errors, the worst sample, and the steering
    angle and rate at both ends.
    """
    n = b - a + 1
    p0x, p0y, p3x, p3y = x[a], y[a], x[b], y[b]
    f0x, f0y = -math.sin(psi[a]) * direction, math.cos(psi[a]) * direction
    f3x, f3y = -math.sin(psi[b]) * direction, math.cos(psi[b]) * direction
    arc = np.empty(n)
    arc[0] = 0.0
    for k in range(1, n):
        arc[k] = arc[k - 1] + math.hypot(x[a + k] - x[a + k - 1], y[a + k] - y[a + k - 1])
    total = arc[n - 1]
    result[:] = 0.0
    result[R_POSITION] = result[R_HEADING] = np.inf
    if total <= 1e-9:
        return
    lo, hi = MIN_HANDLE, total
    u = np.empty(n)
    for k in range(n):
        u[k] = arc[k] / total
    keys = np.empty((2, KEY_COLUMNS))
    control = np.empty((1, 4, 2))
    seg_dir = np.empty(1)
    length = np.empty(1)
    table_s = np.empty((1, TABLE_SAMPLES))
    dist = np.empty(2)
    slope = np.empty(2)
    # The curvature the segment starts with: the previous segment's end (so the steering
    # is continuous at the key), else the drive's; after a stop the drive's as it moves
    # off (the wheels may still have been turning on the last standing sample).
    k_start = curvature[a + 1] if hold and not math.isnan(curvature[a + 1]) else curvature[a]
    if not hold and not math.isnan(steer_before):
        k_start = math.tan(steer_before) / limits[L_WHEELBASE]
    if not math.isnan(k_start) and not math.isnan(curvature[b]):
        roots = np.empty((4, 2))
        count = _g2_roots(p0x, p0y, p3x, p3y, f0x, f0y, f3x, f3y, k_start * direction,
                          curvature[b] * direction, lo, hi, roots)
        best = np.zeros(RESULT_SLOTS)
        best[R_POSITION] = np.inf
        for i in range(count):
            _check(t, x, y, psi, speed, curvature, at_limit, a, b, direction, roots[i, 0],
                   roots[i, 1], limits, tolerance, heading_tolerance, moving, steer_before,
                   rate_before, junction_time, hold, keys, control, seg_dir, length, table_s,
                   dist, slope, result)
            if result[R_OK] > best[R_OK] or (result[R_OK] == best[R_OK]
                                             and result[R_POSITION] < best[R_POSITION]):
                best[:] = result
        if count and best[R_OK] > 0:
            result[:] = best
            return
    # Match the steering where the previous segment ended (not after a stop: the wheels
    # turn while the vehicle stands).
    kappa = math.nan
    if not hold and not math.isnan(steer_before):
        kappa = math.tan(steer_before) / limits[L_WHEELBASE] * direction
    alpha, beta = _handles(x, y, u, a, b, p0x, p0y, p3x, p3y, f0x, f0y, f3x, f3y, lo, hi, kappa)
    if alpha < 0:
        result[R_REASON] = FAIL_HANDLES
        return
    for rnd in range(REFINE_ROUNDS):
        if rnd < REFINE_ROUNDS // 2:
            # Shape: project each sample onto the curve (one Newton step per round).
            c = np.empty((4, 2))
            c[0, 0], c[0, 1] = p0x, p0y
            c[1, 0], c[1, 1] = p0x + alpha * f0x, p0y + alpha * f0y
            c[2, 0], c[2, 1] = p3x - beta * f3x, p3y - beta * f3y
            c[3, 0], c[3, 1] = p3x, p3y
            for k in range(1, n - 1):
                bx, by, dx, dy, ddx, ddy = evaluate(c, u[k])
                ex, ey = bx - x[a + k], by - y[a + k]
                den = dx * dx + dy * dy + ex * ddx + ey * ddy
                if den > 1e-12:
                    u[k] = min(max(u[k] - (ex * dx + ey * dy) / den, 0.0), 1.0)
        else:
            # Timing: the parameter the solver's timing curve reaches at each sample time.
            _segment_keys(keys, t, x, y, psi, speed, a, b, direction, alpha, beta)
            build_segments(keys, 2, control, seg_dir, length, table_s)
            dist[0], dist[1] = 0.0, length[0]
            build_slopes(keys[:, K_T], dist, seg_dir, keys[:, K_SPEED], 2, slope)
            for k in range(n):
                s = hermite(t[a + k], keys[:, K_T], dist, slope, 2)[0]
                u[k] = param_at(table_s[0], s)
        alpha, beta = _handles(x, y, u, a, b, p0x, p0y, p3x, p3y, f0x, f0y, f3x, f3y, lo, hi,
                               kappa)
        if alpha < 0:
            result[R_REASON] = FAIL_HANDLES
            return
    _check(t, x, y, psi, speed, curvature, at_limit, a, b, direction, alpha, beta, limits,
           tolerance, heading_tolerance, moving, steer_before, rate_before, junction_time, hold,
           keys, control, seg_dir, length, table_s, dist, slope, result)


@njit(cache=True)
def _check(t, x, y, psi, speed, drive_curvature, at_limit, a, b, direction, alpha, beta,
           limits, tolerance, heading_tolerance, moving, steer_before, rate_before,
           junction_time, hold, keys, control, seg_dir, length, table_s, dist, slope,
           result) -> None:
    """Evaluate the segment exactly as the solver will, and check error and feasibility."""
    _segment_keys(keys, t, x, y, psi, speed, a, b, direction, alpha, beta)
    build_segments(keys, 2, control, seg_dir, length, table_s)
    dist[0], dist[1] = 0.0, length[0]
    h = t[b] - t[a]
    # A pinned speed above three times the mean speed would be clipped by the timing's
    # monotonicity cap, and then the solve would differ from this evaluation.
    mean = length[0] / h
    reason = FAIL_NONE
    if not (abs(speed[a]) <= 3.0 * mean and abs(speed[b]) <= 3.0 * mean):
        reason = FAIL_PINNED
    build_slopes(keys[:, K_T], dist, seg_dir, keys[:, K_SPEED], 2, slope)
    wb = limits[L_WHEELBASE]
    worst_pos, worst_head, worst = 0.0, 0.0, a
    prev_steer, prev_t, rate_now = 0.0, 0.0, 0.0
    first_steer = first_rate = 0.0
    for k in range(a, b + 1):
        s, v, acc, _ = hermite(t[k], keys[:, K_T], dist, slope, 2)
        u = param_at(table_s[0], s)
        px, py, heading, curvature = pose_on_segment(control[0], seg_dir[0], False,
                                                     psi[a], u)
        err = math.hypot(px - x[k], py - y[k])
        if err > worst_pos:
            worst_pos, worst = err, k
        if abs(speed[k]) > moving:
            herr = abs(wrap_angle(heading - psi[k]))
            if herr > worst_head:
                worst_head = herr
                if herr > heading_tolerance and err <= tolerance:
                    worst = k
        steer = math.atan(wb * curvature)
        bits = at_limit[k]
        if abs(steer) > limits[L_MAX_STEER] * _allow(bits, LIMIT_STEER, 1):
            reason = reason or FAIL_STEER
        if v > limits[L_MAX_SPEED] * _allow(bits, LIMIT_SPEED, 0):
            reason = reason or FAIL_SPEED
        if acc > limits[L_MAX_ACCEL] * _allow(bits, LIMIT_ACCEL, 3):
            reason = reason or FAIL_ACCEL
        if -acc > limits[L_MAX_BRAKE] * _allow(bits, LIMIT_BRAKE, 4):
            reason = reason or FAIL_BRAKE
        if k == a:
            first_steer = steer
        else:
            rate_now = (steer - prev_steer) / (t[k] - prev_t)
            if k == a + 1:
                first_rate = rate_now
            if abs(rate_now) > limits[L_MAX_STEER_RATE] * _allow(bits, LIMIT_STEER_RATE, 2):
                reason = reason or FAIL_STEER_RATE
        prev_steer, prev_t = steer, t[k]
    if not math.isnan(steer_before):
        step = abs(first_steer - steer_before)
        budget = limits[L_MAX_STEER_RATE] * _allow(at_limit[a], LIMIT_STEER_RATE, 2) * junction_time
        if not hold:  # the frame across the key also turns at the rates either side
            budget -= max(abs(rate_before), abs(first_rate)) * junction_time
        if step > budget:
            reason = reason or FAIL_JUNCTION
    # Where the drive is at its steering limits, the next segment cannot catch up with a
    # steering that lags or leads the drive's: end on the drive's steering.
    if at_limit[b] & (LIMIT_STEER | LIMIT_STEER_RATE) and not math.isnan(drive_curvature[b]):
        if abs(prev_steer - math.atan(wb * drive_curvature[b])) > END_STEER_MATCH:
            reason = reason or FAIL_END_STEER
    if worst_pos > tolerance:
        reason = reason or FAIL_POSITION
    if worst_head > heading_tolerance:
        reason = reason or FAIL_HEADING
    result[R_OK] = 1.0 if reason == FAIL_NONE else 0.0
    result[R_REASON] = reason
    result[R_TAN_OUT], result[R_TAN_IN] = alpha, beta
    result[R_POSITION], result[R_HEADING] = worst_pos, worst_head
    result[R_WORST] = worst
    result[R_STEER_START], result[R_STEER_END] = first_steer, prev_steer
    result[R_RATE_START], result[R_RATE_END] = first_rate, rate_now
