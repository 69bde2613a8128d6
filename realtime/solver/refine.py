"""Refinement: a stretch where the zero rig leaves the intent, re-planned as the feasible
motion closest to it.

The tracker (:mod:`realtime.solver.limits`) steps frame by frame and cannot see what its
choices cost later, so off the intent it swings wide and runs late. Each such stretch (a
*window* of frames, from a little before the car leaves the intent until it is back on it
or at rest at a stop) is re-planned here by a short trajectory optimisation that starts
from the tracker's motion:

    minimise  sum_k dt (|p_k - q_k|^2 + HEADING_WEIGHT wb^2 (psi_k - theta_k)^2)
              + controls' small cost + weight |z_n - target|^2

over the window's frames, ``q, theta`` the intent at matched time, ``z_n`` the whole state at
the window's last frame and ``target`` where the car must be there (the intent's state
where it rejoins, at rest on the stop key with any steering where it stops). The state is
``(x, y, psi, speed, steer)`` (slots ``Q_*``, speed as a magnitude along each step's gear,
``W_GEAR``) and the controls are the speed's and the steering's change per frame (``U_*``),
so every limit is a bound on a control: ``-brake dt <= du_speed <= accel dt`` and
``0 <= speed <= top``, ``|du_steer| <= rate dt`` and ``|steer| <= max_steer``, where the
frame's ``top`` (``W_TOP``) is the top speed, or less on the way into a rest inside the
window (a cusp: the braking envelope, then 0 there). The steps are the rig's own exact
arcs (:func:`realtime.solver.kinematics.advance`), so the result is a motion the rig can
make, with no lateral slip. A window that spans a cusp also pays for resting more than
``FREE_MISS`` and ``FREE_TURN`` off its key (``W_LAND_*``): within that it may rest where
the reverse that follows is best prepared.

The method is iterative LQR (Gauss-Newton differential dynamic programming) with box
constraints on the controls solved exactly per step (a 2-D box QP), as in Tassa, Mansard
and Todorov, "Control-limited differential dynamic programming" (ICRA 2014): a backward
pass of local quadratic models, then a forward pass along the exact dynamics that tries
every step of a short line search and keeps the best, only where the cost falls. The rate
limits are penalties in the first passes, growing stiffer in turn (``PENALTIES``: the
active set then moves freely, so the steps are long, and the last solution is so near the
limits that clamping it to them changes little), and hard bounds in the last. So the
result is never worse than the tracker's motion it starts from.

A window is solved from coarse to fine (:func:`refine_window`): first on every
``COARSE_STRIDE``-th frame, where a pass costs that much less, so the many passes a motion
far from the tracker's needs are cheap; then that solution, spread over the frames, takes
a few passes on every frame, which remove the small drift between one arc per coarse step
and one per frame.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from realtime.solver.kinematics import advance
from realtime.solver.layout import (
    L_MAX_ACCEL,
    L_MAX_BRAKE,
    L_MAX_STEER,
    L_MAX_STEER_RATE,
    L_WHEELBASE,
    Q_HEADING,
    Q_SLOTS,
    Q_SPEED,
    Q_STEER,
    Q_X,
    Q_Y,
    U_ACCEL,
    U_RATE,
    U_SLOTS,
    W_GEAR,
    W_HEADING,
    W_LAND_HEADING,
    W_LAND_WEIGHT,
    W_LAND_X,
    W_LAND_Y,
    W_TOP,
    W_X,
    W_Y,
)

POSE_ROWS = 3  # Q_X, Q_Y, Q_HEADING: the state rows the arc couples (the first three)
HEADING_WEIGHT = 0.05  # heading error, per wheelbase of lateral error
CONTROL_WEIGHT = 1e-4  # s^4: cost of accelerating 1 m/s^2 (or turning 1 wheelbase rad/s)
SPEED_SCALE = 1.0  # s: speed error at the end, per metre of position error
STEPS = (1.0, 0.5, 0.2, 0.05)  # line search
PENALTIES = (10.0, 1000.0)  # m^2 s per squared relative excess over a rate limit,
# in turn, while the limits are soft (each solution nearer the limits, the last so near that
# clamping it to them changes little)
HARD = math.inf  # the penalty that stands for hard limits (bounds on the controls)
RETRY_MU = 1e-4  # relative regularisation, at least, after a pass that gained nothing
MIN_GAIN = 1e-4  # relative: an iteration that gains less than this ends the search
COARSE_STRIDE = 4  # frames per step of the coarse grid
COARSE_MIN_STEPS = 8  # a window shorter than this many coarse steps is solved on frames
COARSE_HARD_ITERATIONS = 40  # passes on the coarse grid with the rate limits hard
FINE_ITERATIONS = 15  # passes on every frame (hard), after the coarse grid
FREE_MISS = 0.04  # m: a landing pose (W_LAND_*) costs nothing this close
FREE_TURN = math.radians(0.8)  # rad: nor this close in heading


@njit(cache=True, inline="always")
def step_state(z: np.ndarray, ua: float, ur: float, gear: float, wb: float, dt: float,
          out: np.ndarray) -> None:
    """The state a frame on from z under controls (ua, ur), along the exact arc."""
    m1 = z[Q_SPEED] + ua
    s1 = z[Q_STEER] + ur
    x, y, psi, _, _ = advance(z[Q_X], z[Q_Y], z[Q_HEADING], gear * z[Q_SPEED], gear * m1,
                              z[Q_STEER], s1, wb, dt)
    out[Q_X], out[Q_Y], out[Q_HEADING], out[Q_SPEED], out[Q_STEER] = x, y, psi, m1, s1


@njit(cache=True, inline="always")
def _box(z: np.ndarray, top: float, lim: np.ndarray, dt: float, penalty: float) -> tuple:
    """The controls' bounds at state z, the next frame's speed at most ``top``:
    (ua_lo, ua_hi, ur_lo, ur_hi); the rate limits (acceleration, braking, steering rate)
    only where they are HARD (else penalised)."""
    m, s = z[Q_SPEED], z[Q_STEER]
    brake, accel = lim[L_MAX_BRAKE] * dt, lim[L_MAX_ACCEL] * dt
    lock, rate = lim[L_MAX_STEER], lim[L_MAX_STEER_RATE] * dt
    if penalty != HARD:
        brake, accel, rate = math.inf, math.inf, math.inf
    ua_lo = max(-brake, -m)
    ua_hi = max(min(accel, top - m), ua_lo)
    ur_lo = max(-rate, -lock - s)
    ur_hi = max(min(rate, lock - s), ur_lo)
    return ua_lo, ua_hi, ur_lo, ur_hi


@njit(cache=True, inline="always")
def _penalty(ua: float, ur: float, lim: np.ndarray, dt: float, penalty: float) -> tuple:
    """The soft rate limits' cost at controls (ua, ur), with its gradient and (Gauss-Newton)
    Hessian diagonal: ``penalty`` per squared relative excess over each limit (none where
    they are HARD: the controls are then within them)."""
    cost, g0, g1, h0, h1 = 0.0, 0.0, 0.0, 0.0, 0.0
    if penalty == HARD:
        return cost, g0, g1, h0, h1
    rate = lim[L_MAX_STEER_RATE] * dt
    over = abs(ur) - rate
    if over > 0.0:
        w = penalty / (rate * rate)
        cost += w * over * over
        g1 = 2.0 * w * over * (1.0 if ur > 0.0 else -1.0)
        h1 = 2.0 * w
    accel, brake = lim[L_MAX_ACCEL] * dt, lim[L_MAX_BRAKE] * dt
    if ua > accel:
        w = penalty / (accel * accel)
        cost += w * (ua - accel) ** 2
        g0, h0 = 2.0 * w * (ua - accel), 2.0 * w
    elif ua < -brake:
        w = penalty / (brake * brake)
        cost += w * (ua + brake) ** 2
        g0, h0 = 2.0 * w * (ua + brake), 2.0 * w
    return cost, g0, g1, h0, h1


@njit(cache=True, inline="always")
def _jacobians(z: np.ndarray, ua: float, ur: float, gear: float, wb: float, top: float,
               dt: float, a: np.ndarray, b: np.ndarray) -> None:
    """A = df/dz (Q_SLOTS, Q_SLOTS) and B = df/du (Q_SLOTS, U_SLOTS) of the step, from the
    midpoint form of the arc (the chord's second-order shortening left out)."""
    gdt = gear * dt
    dist = 0.5 * gdt * (2.0 * z[Q_SPEED] + ua)
    t = math.tan(z[Q_STEER] + 0.5 * ur)
    kap = t / wb
    kap_s = (1.0 + t * t) / wb  # d kappa / d steer
    mid = z[Q_HEADING] + 0.5 * dist * kap
    sn, cs = math.sin(mid), math.cos(mid)
    a[:, :] = 0.0
    b[:, :] = 0.0
    for i in range(Q_SLOTS):
        a[i, i] = 1.0
    # d(dist) and d(dpsi) per variable: speed (both ends move), steer, ua, ur. Where the
    # step ends on a state bound (at rest, at full lock) the new value is that bound,
    # whatever the old one was: only the old end moves, and the control does nothing.
    m_end = 0.5 if z[Q_SPEED] + ua <= 1e-12 else 1.0
    s_end = 0.5 if abs(z[Q_STEER] + ur) >= top - 1e-12 else 1.0
    dd_m, dd_ua = m_end * gdt, (m_end - 0.5) * gdt
    dp_m, dp_ua = dd_m * kap, dd_ua * kap
    dp_s, dp_ur = s_end * dist * kap_s, (s_end - 0.5) * dist * kap_s
    a[Q_X, Q_HEADING] = -cs * dist
    a[Q_Y, Q_HEADING] = -sn * dist
    a[Q_X, Q_SPEED] = -cs * dist * 0.5 * dp_m - sn * dd_m
    a[Q_Y, Q_SPEED] = -sn * dist * 0.5 * dp_m + cs * dd_m
    a[Q_X, Q_STEER] = -cs * dist * 0.5 * dp_s
    a[Q_Y, Q_STEER] = -sn * dist * 0.5 * dp_s
    a[Q_HEADING, Q_SPEED] = dp_m
    a[Q_HEADING, Q_STEER] = dp_s
    b[Q_X, U_ACCEL] = -cs * dist * 0.5 * dp_ua - sn * dd_ua
    b[Q_Y, U_ACCEL] = -sn * dist * 0.5 * dp_ua + cs * dd_ua
    b[Q_X, U_RATE] = -cs * dist * 0.5 * dp_ur
    b[Q_Y, U_RATE] = -sn * dist * 0.5 * dp_ur
    b[Q_HEADING, U_ACCEL] = dp_ua
    b[Q_HEADING, U_RATE] = dp_ur
    if m_end == 1.0:
        b[Q_SPEED, U_ACCEL] = 1.0
    else:
        a[Q_SPEED, Q_SPEED] = 0.0
    if s_end == 1.0:
        b[Q_STEER, U_RATE] = 1.0
    else:
        a[Q_STEER, Q_STEER] = 0.0


@njit(cache=True, inline="always")
def _box_qp(h00: float, h01: float, h11: float, g0: float, g1: float, lo0: float,
            hi0: float, lo1: float, hi1: float) -> tuple:
    """argmin 0.5 u'Hu + g'u over lo <= u <= hi for a positive definite 2 x 2 H: the free
    minimum if inside, else the best of the four edges' clamped minima. Returns (u0, u1,
    free0, free1), free where the bound is not active."""
    det = h00 * h11 - h01 * h01
    u0 = (-h11 * g0 + h01 * g1) / det
    u1 = (h01 * g0 - h00 * g1) / det
    if lo0 <= u0 <= hi0 and lo1 <= u1 <= hi1:
        return u0, u1, True, True
    best, b0, b1 = math.inf, 0.0, 0.0
    for edge in range(4):
        if edge < 2:
            e0 = lo0 if edge == 0 else hi0
            e1 = min(max(-(g1 + h01 * e0) / h11, lo1), hi1)
        else:
            e1 = lo1 if edge == 2 else hi1
            e0 = min(max(-(g0 + h01 * e1) / h00, lo0), hi0)
        if not (math.isfinite(e0) and math.isfinite(e1)):
            continue
        val = 0.5 * (h00 * e0 * e0 + 2.0 * h01 * e0 * e1 + h11 * e1 * e1) + g0 * e0 + g1 * e1
        if val < best:
            best, b0, b1 = val, e0, e1
    tol0 = 1e-12 * max(1.0, abs(b0))
    tol1 = 1e-12 * max(1.0, abs(b1))
    return (b0, b1, lo0 + tol0 < b0 < hi0 - tol0, lo1 + tol1 < b1 < hi1 - tol1)


@njit(cache=True, inline="always")
def _state_cost(z: np.ndarray, qx: float, qy: float, qh: float, wh: float, dt: float) -> float:
    dx, dy, dh = z[Q_X] - qx, z[Q_Y] - qy, z[Q_HEADING] - qh  # (unwrapped: no loops)
    return dt * (dx * dx + dy * dy + wh * dh * dh)


@njit(cache=True, inline="always")
def _terminal_cost(z: np.ndarray, target: np.ndarray, weight: float, wb: float) -> float:
    dx, dy = z[Q_X] - target[Q_X], z[Q_Y] - target[Q_Y]
    dh = z[Q_HEADING] - target[Q_HEADING]
    dm = SPEED_SCALE * (z[Q_SPEED] - target[Q_SPEED])
    ds = 0.0 if math.isnan(target[Q_STEER]) else z[Q_STEER] - target[Q_STEER]
    return weight * (dx * dx + dy * dy + wb * wb * (dh * dh + ds * ds) + dm * dm)


@njit(cache=True, inline="always")
def _land_cost(z: np.ndarray, row: np.ndarray, wb: float) -> float:
    """The landing pose's cost at a frame: nothing within FREE_MISS and FREE_TURN of it,
    then the square of the excess (heading per wheelbase), by its weight."""
    d = math.hypot(z[Q_X] - row[W_LAND_X], z[Q_Y] - row[W_LAND_Y])
    e = max(d - FREE_MISS, 0.0)
    h = max(abs(z[Q_HEADING] - row[W_LAND_HEADING]) - FREE_TURN, 0.0)
    return row[W_LAND_WEIGHT] * (e * e + wb * wb * h * h)


@njit(cache=True, inline="always")
def _land_terms(z: np.ndarray, row: np.ndarray, wb: float, vx: np.ndarray,
                vxx: np.ndarray) -> None:
    """The landing cost's gradient and (Gauss-Newton) Hessian into vx, vxx."""
    w = row[W_LAND_WEIGHT]
    dx, dy = z[Q_X] - row[W_LAND_X], z[Q_Y] - row[W_LAND_Y]
    d = math.hypot(dx, dy)
    if d > FREE_MISS:
        e = d - FREE_MISS
        ux, uy = dx / d, dy / d
        vx[Q_X] += 2.0 * w * e * ux
        vx[Q_Y] += 2.0 * w * e * uy
        bend = e / d  # across the radius the excess grows as e / d per unit
        vxx[Q_X, Q_X] += 2.0 * w * (ux * ux + bend * (1.0 - ux * ux))
        vxx[Q_Y, Q_Y] += 2.0 * w * (uy * uy + bend * (1.0 - uy * uy))
        vxx[Q_X, Q_Y] += 2.0 * w * (1.0 - bend) * ux * uy
        vxx[Q_Y, Q_X] += 2.0 * w * (1.0 - bend) * ux * uy
    dh = z[Q_HEADING] - row[W_LAND_HEADING]
    if abs(dh) > FREE_TURN:
        e = abs(dh) - FREE_TURN
        vx[Q_HEADING] += 2.0 * w * wb * wb * e * (1.0 if dh > 0.0 else -1.0)
        vxx[Q_HEADING, Q_HEADING] += 2.0 * w * wb * wb


@njit(cache=True)
def window_cost(zs: np.ndarray, us: np.ndarray, n: int, q: np.ndarray, target: np.ndarray,
                weight: float, lim: np.ndarray, dt: float, penalty: float = HARD) -> float:
    """The cost of states zs (n + 1, Q_SLOTS) under controls us (n, U_SLOTS) against the
    window's frames q (n + 1, W_SLOTS: the intent, landings) and the end target
    (Q_SLOTS,)."""
    wb = lim[L_WHEELBASE]
    wh = HEADING_WEIGHT * wb * wb
    ca, cr = CONTROL_WEIGHT / dt, CONTROL_WEIGHT * wb * wb / dt
    total = 0.0
    for k in range(1, n + 1):
        total += _state_cost(zs[k], q[k, W_X], q[k, W_Y], q[k, W_HEADING], wh, dt)
        if q[k, W_LAND_WEIGHT] > 0.0:
            total += _land_cost(zs[k], q[k], wb)
        ua, ur = us[k - 1, U_ACCEL], us[k - 1, U_RATE]
        total += ca * ua * ua + cr * ur * ur + _penalty(ua, ur, lim, dt, penalty)[0]
    return total + _terminal_cost(zs[n], target, weight, wb)


@njit(cache=True)
def _rollout(zs: np.ndarray, us: np.ndarray, n: int, q: np.ndarray, lim: np.ndarray,
             dt: float) -> None:
    """States from zs[0] under the controls, each clamped to its bounds on the way."""
    wb = lim[L_WHEELBASE]
    for k in range(n):
        ua_lo, ua_hi, ur_lo, ur_hi = _box(zs[k], q[k + 1, W_TOP], lim, dt, HARD)
        us[k, U_ACCEL] = min(max(us[k, U_ACCEL], ua_lo), ua_hi)
        us[k, U_RATE] = min(max(us[k, U_RATE], ur_lo), ur_hi)
        step_state(zs[k], us[k, U_ACCEL], us[k, U_RATE], q[k, W_GEAR], wb, dt, zs[k + 1])


@njit(cache=True)
def _backward(zs: np.ndarray, us: np.ndarray, n: int, q: np.ndarray, target: np.ndarray,
              weight: float, lim: np.ndarray, dt: float, mu: float, penalty: float,
              gains: np.ndarray, feedback: np.ndarray) -> bool:
    """The backward pass: per step the feed-forward gains (n, U_SLOTS) and feedback
    (n, U_SLOTS, Q_SLOTS) of the local quadratic model; False where it is not convex."""
    wb = lim[L_WHEELBASE]
    wh = HEADING_WEIGHT * wb * wb
    ca, cr = CONTROL_WEIGHT / dt, CONTROL_WEIGHT * wb * wb / dt
    vx = np.zeros(Q_SLOTS)
    vxx = np.zeros((Q_SLOTS, Q_SLOTS))
    a = np.empty((Q_SLOTS, Q_SLOTS))
    b = np.empty((Q_SLOTS, U_SLOTS))
    va = np.empty((Q_SLOTS, Q_SLOTS))  # Vxx A
    vb = np.empty((Q_SLOTS, U_SLOTS))  # Vxx B
    qxx = np.empty((Q_SLOTS, Q_SLOTS))
    qux = np.empty((U_SLOTS, Q_SLOTS))
    qx = np.empty(Q_SLOTS)
    # terminal and last state's cost
    z = zs[n]
    tw = 2.0 * weight
    vx[Q_X] = tw * (z[Q_X] - target[Q_X])
    vx[Q_Y] = tw * (z[Q_Y] - target[Q_Y])
    vx[Q_HEADING] = tw * wb * wb * (z[Q_HEADING] - target[Q_HEADING])
    vx[Q_SPEED] = tw * SPEED_SCALE * SPEED_SCALE * (z[Q_SPEED] - target[Q_SPEED])
    vxx[Q_X, Q_X] = vxx[Q_Y, Q_Y] = tw
    vxx[Q_HEADING, Q_HEADING] = tw * wb * wb
    if not math.isnan(target[Q_STEER]):  # (NaN: any steering will do there)
        vx[Q_STEER] = tw * wb * wb * (z[Q_STEER] - target[Q_STEER])
        vxx[Q_STEER, Q_STEER] = tw * wb * wb
    vxx[Q_SPEED, Q_SPEED] = tw * SPEED_SCALE * SPEED_SCALE
    for k in range(n, 0, -1):
        # the state cost at frame k joins V_k
        z = zs[k]
        vx[Q_X] += 2.0 * dt * (z[Q_X] - q[k, W_X])
        vx[Q_Y] += 2.0 * dt * (z[Q_Y] - q[k, W_Y])
        vx[Q_HEADING] += 2.0 * dt * wh * (z[Q_HEADING] - q[k, W_HEADING])
        vxx[Q_X, Q_X] += 2.0 * dt
        vxx[Q_Y, Q_Y] += 2.0 * dt
        vxx[Q_HEADING, Q_HEADING] += 2.0 * dt * wh
        if q[k, W_LAND_WEIGHT] > 0.0:
            _land_terms(z, q[k], wb, vx, vxx)
        j = k - 1
        ua, ur = us[j, U_ACCEL], us[j, U_RATE]
        _jacobians(zs[j], ua, ur, q[j, W_GEAR], wb, lim[L_MAX_STEER], dt, a, b)
        # A and B differ from the identity only in the pose rows (x, y, heading) and on
        # the diagonal, so every product below sums over those rows and the diagonal.
        for r in range(Q_SLOTS):
            for c in range(Q_SLOTS):
                acc = vxx[r, c] * a[c, c]
                for m in range(POSE_ROWS):
                    if m != c:
                        acc += vxx[r, m] * a[m, c]
                va[r, c] = acc
            for c in range(U_SLOTS):
                acc = vxx[r, Q_SPEED + c] * b[Q_SPEED + c, c]
                for m in range(POSE_ROWS):
                    acc += vxx[r, m] * b[m, c]
                vb[r, c] = acc
        for r in range(Q_SLOTS):
            acc = a[r, r] * vx[r]
            for m in range(POSE_ROWS):
                if m != r:
                    acc += a[m, r] * vx[m]
            qx[r] = acc
            for c in range(r, Q_SLOTS):
                acc = a[r, r] * va[r, c]
                for m in range(POSE_ROWS):
                    if m != r:
                        acc += a[m, r] * va[m, c]
                qxx[r, c] = acc
                qxx[c, r] = acc
        for r in range(U_SLOTS):
            for c in range(Q_SLOTS):
                acc = b[Q_SPEED + r, r] * va[Q_SPEED + r, c]
                for m in range(POSE_ROWS):
                    acc += b[m, r] * va[m, c]
                qux[r, c] = acc
        _, p0, p1, ph0, ph1 = _penalty(ua, ur, lim, dt, penalty)
        qu0 = 2.0 * ca * ua + p0
        qu1 = 2.0 * cr * ur + p1
        h00, h01, h11 = 2.0 * ca + ph0, 0.0, 2.0 * cr + ph1
        qu0 += b[Q_SPEED, 0] * vx[Q_SPEED]
        qu1 += b[Q_STEER, 1] * vx[Q_STEER]
        h00 += b[Q_SPEED, 0] * vb[Q_SPEED, 0]
        h01 += b[Q_SPEED, 0] * vb[Q_SPEED, 1]
        h11 += b[Q_STEER, 1] * vb[Q_STEER, 1]
        for m in range(POSE_ROWS):
            qu0 += b[m, 0] * vx[m]
            qu1 += b[m, 1] * vx[m]
            h00 += b[m, 0] * vb[m, 0]
            h01 += b[m, 0] * vb[m, 1]
            h11 += b[m, 1] * vb[m, 1]
        h00 += mu * (h00 + 1e-9)
        h11 += mu * (h11 + 1e-9)
        if h00 <= 0.0 or h00 * h11 - h01 * h01 <= 0.0:
            return False
        ua_lo, ua_hi, ur_lo, ur_hi = _box(zs[j], q[k, W_TOP], lim, dt, penalty)
        k0, k1, free0, free1 = _box_qp(h00, h01, h11, qu0, qu1, ua_lo - ua, ua_hi - ua,
                                       ur_lo - ur, ur_hi - ur)
        gains[j, 0], gains[j, 1] = k0, k1
        # feedback on the free controls only (a control on its bound stays there)
        for c in range(Q_SLOTS):
            f0, f1 = 0.0, 0.0
            if free0 and free1:
                det = h00 * h11 - h01 * h01
                f0 = -(h11 * qux[0, c] - h01 * qux[1, c]) / det
                f1 = -(-h01 * qux[0, c] + h00 * qux[1, c]) / det
            elif free0:
                f0 = -qux[0, c] / h00
            elif free1:
                f1 = -qux[1, c] / h11
            feedback[j, 0, c], feedback[j, 1, c] = f0, f1
        # V_j = Q with the policy put in
        for r in range(Q_SLOTS):
            fr0, fr1 = feedback[j, 0, r], feedback[j, 1, r]
            vx[r] = (qx[r] + fr0 * (h00 * k0 + h01 * k1) + fr1 * (h01 * k0 + h11 * k1)
                     + fr0 * qu0 + fr1 * qu1 + qux[0, r] * k0 + qux[1, r] * k1)
        for r in range(Q_SLOTS):
            fr0, fr1 = feedback[j, 0, r], feedback[j, 1, r]
            for c in range(r, Q_SLOTS):
                fc0, fc1 = feedback[j, 0, c], feedback[j, 1, c]
                val = (qxx[r, c]
                       + fr0 * (h00 * fc0 + h01 * fc1) + fr1 * (h01 * fc0 + h11 * fc1)
                       + fr0 * qux[0, c] + fr1 * qux[1, c]
                       + qux[0, r] * fc0 + qux[1, r] * fc1)
                vxx[r, c] = val
                vxx[c, r] = val
    return True


@njit(cache=True)
def _forward(zs: np.ndarray, us: np.ndarray, n: int, gains: np.ndarray, feedback: np.ndarray,
             step: float, q: np.ndarray, lim: np.ndarray, dt: float, penalty: float,
             znew: np.ndarray, unew: np.ndarray) -> None:
    """The forward pass: the policy's controls along the exact dynamics, within bounds."""
    wb = lim[L_WHEELBASE]
    znew[0, :] = zs[0]
    for k in range(n):
        ua = us[k, U_ACCEL] + step * gains[k, 0]
        ur = us[k, U_RATE] + step * gains[k, 1]
        for c in range(Q_SLOTS):
            dz = znew[k, c] - zs[k, c]
            ua += feedback[k, 0, c] * dz
            ur += feedback[k, 1, c] * dz
        ua_lo, ua_hi, ur_lo, ur_hi = _box(znew[k], q[k + 1, W_TOP], lim, dt, penalty)
        unew[k, U_ACCEL] = min(max(ua, ua_lo), ua_hi)
        unew[k, U_RATE] = min(max(ur, ur_lo), ur_hi)
        step_state(znew[k], unew[k, U_ACCEL], unew[k, U_RATE], q[k, W_GEAR], wb, dt,
                   znew[k + 1])


@njit(cache=True)
def _iterate(zs: np.ndarray, us: np.ndarray, n: int, q: np.ndarray, target: np.ndarray,
             weight: float, lim: np.ndarray, dt: float, penalty: float,
             work_z: np.ndarray, work_u: np.ndarray, gains: np.ndarray, feedback: np.ndarray,
             iterations: int) -> tuple:
    """Up to ``iterations`` passes from the motion (zs, us), improved in place; the rate
    limits HARD (bounds) or soft (that penalty). Returns (cost, passes made)."""
    cost = window_cost(zs, us, n, q, target, weight, lim, dt, penalty)
    mu = 1e-6
    it = 0
    while it < iterations:
        it += 1
        if not _backward(zs, us, n, q, target, weight, lim, dt, mu, penalty, gains, feedback):
            mu = max(mu * 10.0, RETRY_MU)
            if mu > 1e6:
                break
            continue
        best = cost
        for step in STEPS:  # the longest step that lowers the cost
            _forward(zs, us, n, gains, feedback, step, q, lim, dt, penalty, work_z, work_u)
            trial = window_cost(work_z, work_u, n, q, target, weight, lim, dt, penalty)
            if trial < cost:
                best = trial
                break
        if best < cost:
            gain = (cost - best) / max(cost, 1e-12)
            zs[: n + 1] = work_z[: n + 1]
            us[:n] = work_u[:n]
            cost = best
            mu = max(mu / 4.0, 1e-9)
            if gain < MIN_GAIN:
                break
        else:
            mu = max(mu * 10.0, RETRY_MU)
            if mu > 1e6:
                break
    return cost, it


@njit(cache=True)
def optimise(zs: np.ndarray, us: np.ndarray, n: int, q: np.ndarray, target: np.ndarray,
             weight: float, lim: np.ndarray, dt: float, work: tuple,
             soft_iterations: int, hard_iterations: int) -> tuple:
    """Improve the window's controls us (n, U_SLOTS) from the start state zs[0] in place;
    zs (n + 1, Q_SLOTS) is rolled out from them first and holds the result's states.
    First with the rate limits soft (each of PENALTIES in turn, up to ``soft_iterations``
    passes each: the active set moves freely, so the passes take long steps), then back
    within them (the last policy's feedback keeps the clamped motion on the soft motion's
    track) and on with them HARD, from that or from the start motion, whichever costs
    less. Returns (cost before, cost after, passes)."""
    work_z, work_u, gains, feedback, seed_z, seed_u = work
    _rollout(zs, us, n, q, lim, dt)
    first = window_cost(zs, us, n, q, target, weight, lim, dt)
    seed_z[: n + 1] = zs[: n + 1]
    seed_u[:n] = us[:n]
    passes = 0
    if soft_iterations > 0:
        for penalty in PENALTIES:
            _, made = _iterate(zs, us, n, q, target, weight, lim, dt, penalty, work_z, work_u,
                               gains, feedback, soft_iterations)
            passes += made
        if _backward(zs, us, n, q, target, weight, lim, dt, 1e-9, PENALTIES[-1], gains,
                     feedback):
            gains[:n] = 0.0
            _forward(zs, us, n, gains, feedback, 0.0, q, lim, dt, HARD, work_z, work_u)
        else:
            work_z[: n + 1] = zs[: n + 1]
            work_u[:n] = us[:n]
            _rollout(work_z, work_u, n, q, lim, dt)
        if window_cost(work_z, work_u, n, q, target, weight, lim, dt) < first:
            zs[: n + 1] = work_z[: n + 1]
            us[:n] = work_u[:n]
        else:
            zs[: n + 1] = seed_z[: n + 1]
            us[:n] = seed_u[:n]
    cost, made = _iterate(zs, us, n, q, target, weight, lim, dt, HARD, work_z, work_u, gains,
                          feedback, hard_iterations)
    return first, cost, passes + made


@njit(cache=True, inline="always")
def _coarsen(zs: np.ndarray, q: np.ndarray, first: int, nc: int, stride: int, zc: np.ndarray,
             uc: np.ndarray, qc: np.ndarray) -> None:
    """Every ``stride``-th frame from ``first`` as the coarse grid's states, frames (the
    intent, gears and speed caps there; a landing only where it falls on the grid) and
    controls (the speed's and steering's change over ``stride`` frames)."""
    for k in range(nc + 1):
        j = first + k * stride
        zc[k, :] = zs[j]
        qc[k, :] = q[j]
        if k < nc:
            uc[k, U_ACCEL] = zs[j + stride, Q_SPEED] - zs[j, Q_SPEED]
            uc[k, U_RATE] = zs[j + stride, Q_STEER] - zs[j, Q_STEER]


@njit(cache=True, inline="always")
def _spread(zs: np.ndarray, us: np.ndarray, uc: np.ndarray, first: int, nc: int, stride: int,
            q: np.ndarray, lim: np.ndarray, dt: float) -> None:
    """The coarse controls spread evenly over their frames and rolled out on every frame
    (the frames before ``first`` keep theirs). Speed and steering then change linearly
    over each coarse step as they did in it, so every frame keeps the limits the coarse
    step kept; the pose drifts a little from the coarse one (a coarse step is one arc, its
    frames several), which the passes on every frame then take out."""
    for k in range(nc):
        for i in range(stride):
            us[first + k * stride + i, U_ACCEL] = uc[k, U_ACCEL] / stride
            us[first + k * stride + i, U_RATE] = uc[k, U_RATE] / stride
    _rollout(zs, us, first + nc * stride, q, lim, dt)


@njit(cache=True)
def refine_window(zs: np.ndarray, us: np.ndarray, n: int, q: np.ndarray, target: np.ndarray,
                  weight: float, lim: np.ndarray, dt: float, scratch: tuple,
                  iterations: int) -> tuple:
    """:func:`optimise` from coarse to fine: first on every ``COARSE_STRIDE``-th frame (a
    pass there costs that much less, so it can take the many passes a motion far from
    its seed needs), then a few passes on every frame from that solution spread over the
    frames (:func:`_spread`), or from the seed where that ends no better than the seed.
    ``iterations`` is the coarse grid's soft passes per penalty (the fine grid's where the
    window is too short to coarsen). Returns (cost before, cost after, fine-frame passes'
    worth of work)."""
    work, coarse = scratch
    zc, uc, qc, seed_u = coarse
    nc = n // COARSE_STRIDE
    if nc < COARSE_MIN_STEPS:
        return optimise(zs, us, n, q, target, weight, lim, dt, work, iterations,
                        FINE_ITERATIONS)
    first = n - nc * COARSE_STRIDE  # (the frames before it keep the seed's controls)
    _rollout(zs, us, n, q, lim, dt)
    before = window_cost(zs, us, n, q, target, weight, lim, dt)
    seed_u[:n] = us[:n]
    _coarsen(zs, q, first, nc, COARSE_STRIDE, zc, uc, qc)
    _, _, coarse_passes = optimise(zc, uc, nc, qc, target, weight, lim, COARSE_STRIDE * dt,
                                   work, iterations, COARSE_HARD_ITERATIONS)
    _spread(zs, us, uc, first, nc, COARSE_STRIDE, q, lim, dt)
    _, after, passes = optimise(zs, us, n, q, target, weight, lim, dt, work, 0,
                                FINE_ITERATIONS)
    if after >= before:
        us[:n] = seed_u[:n]
        _, after, more = optimise(zs, us, n, q, target, weight, lim, dt, work, 0,
                                  FINE_ITERATIONS)
        passes += more
    return before, after, passes + coarse_passes / COARSE_STRIDE
