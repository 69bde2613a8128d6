"""Compiled per-frame kernels of the ground stage: missing wheels, the ground net, the fit.

:func:`ground_frames` runs the fixed-point loop of :mod:`realtime.solver.ground` for every
vehicle and frame in one call. The wheel contacts it asks for are the terrain's kernels
(:mod:`realtime.terrain.footprint`: ``gather_wheel``, ``settle``, ``finish_wheel``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from realtime.solver.layout import (
    B_ACROSS,
    B_ALONG,
    B_CONTACT_Z,
    B_HEIGHT,
    BEST_SLOTS,
    S_BEST,
    S_CENTRE,
    S_FILL,
    S_FIT,
    S_POSITION,
    S_REST,
    S_ROTATION,
    S_SUSPENSION,
    S_WANT,
    S_WHEEL_X,
    S_WHEEL_Y,
    SCRATCH_FLOATS,
)
from realtime.terrain.footprint import MISS, finish_wheel, gather_wheel, settle, workspace


@njit(cache=True, error_model="numpy")
def ground_frames(frames, per_vehicle, geometry, rig, data, mark, fallback, rounds, tolerance,
                  out):
    """The fixed point for each frame in ``frames``: contacts (see ``gather_wheel``; the
    mesh walk starts from seeds cast at the wheels' rest positions), ground net, chassis
    fit, until no wheel moves more than ``tolerance``. Returns the last walk mark used.

    ``geometry``: :func:`wheel_frames`' ten arrays, flattened to N frames. ``rig``:
    ``(radius, half_width (V, 4), rest (V, 4, 3), travel (V,))``; frame n is vehicle
    ``n // per_vehicle``'s. ``out``: ``(position (N, 3), rotation (N, 3, 3), centre,
    (N, 4, 3), suspension (N, 4), contact (N, 4, 3), found (N, 4), used (N,), mean0
    (N,))``, written for those frames: a wheel with nothing under it gets the contact
    point right below its centre, ``used`` the rounds taken and ``mean0`` the first-round
    mean rear-centre height (NaN when no wheel touched). A frame with no wheel on terrain
    in its first round needs a ``fallback`` from other frames: where that is NaN the frame
    is left with ``used == 0``. A ``held`` frame (posed exactly as frame n - 1, which comes
    first in ``frames``) copies that frame's answer. Where frame n ``follows`` frame n - 1
    of the same vehicle and that one is solved, the first round starts from the wheels'
    offsets off the zero rig predicted from the frames before (see :func:`_predict`), so
    most frames need one round.
    """
    px, py, hx, hy, wx0, wy0, fx, fy, follows, held = geometry
    radius, half_width, rest, travel = rig
    position, rotation, centre, suspension, contact, found, used, mean0 = out
    # The frame's small scratch in one allocation, in named slots (solver/layout.py).
    # ``rest_v`` is the vehicle's rest, copied per frame: a view of ``rest`` would count
    # references on every use.
    verts, cand = workspace()
    block = np.empty(SCRATCH_FLOATS)
    best = block[S_BEST:S_BEST + BEST_SLOTS]
    wx = block[S_WHEEL_X:S_WHEEL_X + 4]
    wy = block[S_WHEEL_Y:S_WHEEL_Y + 4]
    susp = block[S_SUSPENSION:S_SUSPENSION + 4]
    q = block[S_FILL:S_FILL + 4]
    pos = block[S_POSITION:S_POSITION + 3]
    rot = block[S_ROTATION:S_ROTATION + 9].reshape(3, 3)
    want = block[S_WANT:S_WANT + 12].reshape(4, 3)
    wheel = block[S_CENTRE:S_CENTRE + 12].reshape(4, 3)
    scratch = block[S_FIT:S_FIT + 12].reshape(4, 3)
    rest_v = block[S_REST:S_REST + 12].reshape(4, 3)
    tolerance2 = tolerance * tolerance  # shifts are compared squared: libm's hypot is slow
    # The steps below that read or write the outputs per frame or per wheel are written out
    # here, not as inlined helpers: a helper taking those arrays made the kernel 3-15%
    # slower (numba counts references to its array arguments on every call); the ones
    # that remain (_predict, _fit_frame, _move_wheels, _store_frame) measured free.
    for n in frames:
        veh = n // per_vehicle
        # A held frame: frame n - 1's answer (nothing when that one is not solved yet).
        if held[n] and (fallback[n] == fallback[n - 1]
                        or (math.isnan(fallback[n]) and math.isnan(fallback[n - 1]))):
            used[n] = used[n - 1]
            mean0[n] = mean0[n - 1]
            if used[n] > 0:
                for i in range(3):
                    position[n, i] = position[n - 1, i]
                    for j in range(3):
                        rotation[n, i, j] = rotation[n - 1, i, j]
                for w in range(4):
                    suspension[n, w] = suspension[n - 1, w]
                    found[n, w] = found[n - 1, w]
                    for i in range(3):
                        centre[n, w, i] = centre[n - 1, w, i]
                        contact[n, w, i] = contact[n - 1, w, i]
            continue
        # The first guess: the wheels at rest on the zero rig, or where _predict puts them.
        for w in range(4):
            wx[w] = wx0[n, w]
            wy[w] = wy0[n, w]
            for i in range(3):
                rest_v[w, i] = rest[veh, w, i]
        if follows[n] and used[n - 1] > 0:
            _predict(n, follows[n - 1] and used[n - 2] > 0, wx0, wy0, hx, hy, centre, wx, wy)
        fb = fallback[n]
        used[n] = 0
        for rnd in range(rounds):
            # Contacts: each wheel where it stands this round.
            count = 0
            qsum = 0.0
            for w in range(4):
                best[B_HEIGHT] = MISS
                best[B_ALONG] = 0.0
                best[B_ACROSS] = 0.0
                best[B_CONTACT_Z] = 0.0
                ax, ay = fx[n, w], fy[n, w]
                r, hw = radius[veh, w], half_width[veh, w]
                mark, m, left = gather_wheel(data, n, w, wx[w], wy[w], ax, ay, r, hw,
                                             wx0[n, w], wy0[n, w], mark, verts, cand)
                if m >= 0:
                    settle(verts, cand, m, r, hw, best)
                if left >= 0:
                    finish_wheel(data, left, wx[w], wy[w], ax, ay, r, hw, verts, cand, best)
                # The contact in world space, and the centre height this wheel asks for.
                hit = math.isfinite(best[B_HEIGHT])
                found[n, w] = hit
                d, u = best[B_ALONG], best[B_ACROSS]
                contact[n, w, 0] = wx[w] + d * ax + u * ay
                contact[n, w, 1] = wy[w] + d * ay - u * ax
                contact[n, w, 2] = best[B_CONTACT_Z]
                want[w, 0] = wx[w]
                want[w, 1] = wy[w]
                want[w, 2] = best[B_HEIGHT] if hit else 0.0
                if hit:
                    count += 1
                    qsum += want[w, 2] - rest_v[w, 2]
            if rnd == 0:
                mean0[n] = qsum / count if count > 0 else np.nan
                if math.isnan(fb):
                    fb = mean0[n]
                if math.isnan(fb):
                    break  # needs the nearest frame's height: solved in a second pass
            # The ground net and the chassis on it; the wheels move with the chassis.
            if count < 4:
                _fill_frame(want, found, n, count, qsum, rest_v, fb, q)
            _fit_frame(want, px[n], py[n], hx[n], hy[n], rest_v, travel[veh], pos, rot,
                       susp, wheel, scratch)
            used[n] = rnd + 1
            if _move_wheels(wheel, wx, wy) <= tolerance2:
                break
        if used[n] > 0:
            _store_frame(n, veh, pos, rot, susp, wheel, radius, position, rotation, centre,
                         suspension, contact, found)
    return mark


@njit(cache=True, error_model="numpy", inline="always")
def _move_wheels(wheel, wx, wy):
    """The wheels to where the fitted chassis holds them; returns the largest squared
    horizontal shift."""
    shift2 = 0.0
    for w in range(4):
        ex, ey = wheel[w, 0] - wx[w], wheel[w, 1] - wy[w]
        shift2 = max(shift2, ex * ex + ey * ey)
        wx[w] = wheel[w, 0]
        wy[w] = wheel[w, 1]
    return shift2


@njit(cache=True, error_model="numpy", inline="always")
def _store_frame(n, veh, pos, rot, susp, wheel, radius, position, rotation, centre,
                 suspension, contact, found):
    """Frame n's fitted chassis into the outputs; a wheel with nothing under it gets the
    contact point right below its centre."""
    for i in range(3):
        position[n, i] = pos[i]
        for j in range(3):
            rotation[n, i, j] = rot[i, j]
    for w in range(4):
        suspension[n, w] = susp[w]
        for i in range(3):
            centre[n, w, i] = wheel[w, i]
        if not found[n, w]:
            contact[n, w, 0] = wheel[w, 0]
            contact[n, w, 1] = wheel[w, 1]
            contact[n, w, 2] = wheel[w, 2] - radius[veh, w]


@njit(cache=True, error_model="numpy")
def wheel_frames(x, y, psi, wheel_yaw, steered, rest):
    """Every frame n = v * F + k of the (V, F) zero-rig poses, flattened: position
    ``px, py``, heading ``hx, hy`` (N,), each wheel's position at rest ``wx, wy`` and its
    rolling direction ``fx, fy`` (N, 4; turned by ``wheel_yaw`` (V, F, 4) when ``steered``),
    whether frame n ``follows`` frame n - 1 of the same vehicle, and whether it is ``held``
    (posed exactly as that one)."""
    n_v, n_f = x.shape
    n = n_v * n_f
    px, py, hx, hy = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    wx, wy, fx, fy = np.empty((n, 4)), np.empty((n, 4)), np.empty((n, 4)), np.empty((n, 4))
    follows = np.zeros(n, dtype=np.bool_)
    held = np.zeros(n, dtype=np.bool_)
    for v in range(n_v):
        for k in range(n_f):
            i = v * n_f + k
            px[i], py[i] = x[v, k], y[v, k]
            hx[i], hy[i] = -math.sin(psi[v, k]), math.cos(psi[v, k])
            for w in range(4):
                wx[i, w] = px[i] + rest[v, w, 0] * hy[i] + rest[v, w, 1] * hx[i]
                wy[i, w] = py[i] - rest[v, w, 0] * hx[i] + rest[v, w, 1] * hy[i]
                if steered:
                    yaw = psi[v, k] + wheel_yaw[v, k, w]
                    fx[i, w], fy[i, w] = -math.sin(yaw), math.cos(yaw)
                else:
                    fx[i, w], fy[i, w] = hx[i], hy[i]
            if k > 0:
                follows[i] = True
                same = px[i] == px[i - 1] and py[i] == py[i - 1]
                for w in range(4):
                    same = same and fx[i, w] == fx[i - 1, w] and fy[i, w] == fy[i - 1, w]
                held[i] = same
    return px, py, hx, hy, wx, wy, fx, fy, follows, held


@njit(cache=True, error_model="numpy", inline="always")
def _predict(n, linear, wx0, wy0, hx, hy, centre, wx, wy):
    """First guess of frame n's wheel positions: each wheel's offset off its zero-rig
    position (in the heading's frame, which turns with the vehicle) as in frame n - 1, or
    extrapolated from frames n - 2 and n - 1 when ``linear``."""
    for w in range(4):
        ox, oy = centre[n - 1, w, 0] - wx0[n - 1, w], centre[n - 1, w, 1] - wy0[n - 1, w]
        a = ox * hy[n - 1] - oy * hx[n - 1]  # along the right axis
        b = ox * hx[n - 1] + oy * hy[n - 1]  # along the heading
        if linear:
            ox, oy = centre[n - 2, w, 0] - wx0[n - 2, w], centre[n - 2, w, 1] - wy0[n - 2, w]
            a = 2.0 * a - (ox * hy[n - 2] - oy * hx[n - 2])
            b = 2.0 * b - (ox * hx[n - 2] + oy * hy[n - 2])
        wx[w] = wx0[n, w] + a * hy[n] + b * hx[n]
        wy[w] = wy0[n, w] - a * hx[n] + b * hy[n]


@njit(cache=True, error_model="numpy")
def _fill_frame(want, found, n, count, qsum, rest, fallback, q):
    """Heights for frame ``n``'s wheels with no terrain under them, from the others
    (``found[n]``: those with terrain, ``count`` of them, ``qsum`` the sum of their heights
    off rest): three left, the plane through them; fewer, their mean; none, ``fallback``.
    ``q`` (4,) scratch."""
    for w in range(4):
        q[w] = want[w, 2] - rest[w, 2]
    for w in range(4):
        if not found[n, w]:
            if count == 3:  # the plane: both neighbours less the diagonal wheel (FL-RR, FR-RL)
                fill = qsum - 2.0 * q[3 - w]
            elif count > 0:
                fill = qsum / count
            else:
                fill = fallback
            want[w, 2] = fill + rest[w, 2]


MIN_UP = math.cos(math.radians(80.0))  # the chassis tilts at most 80 degrees


@njit(cache=True, error_model="numpy", inline="always")
def _tilt_limited(nx, ny, nz):
    """The ground net's normal as a unit vector at most 80 degrees from vertical.

    Wheel heights tens of metres apart (a ridged or noisy heightfield) or a tiny
    wheelbase under a wide track can make the net's diagonals near parallel or tip the
    normal past horizontal; every later step divides by its vertical part, so it is kept
    upright (its horizontal direction kept) rather than let a frame turn NaN."""
    length = math.sqrt(nx * nx + ny * ny + nz * nz)
    if not length > 1e-12:  # degenerate net (coincident wheels): level
        return 0.0, 0.0, 1.0
    nx, ny, nz = nx / length, ny / length, nz / length
    if nz >= MIN_UP:
        return nx, ny, nz
    side = math.sqrt(nx * nx + ny * ny)
    if not side > 1e-12:
        return 0.0, 0.0, 1.0
    scale = math.sqrt(1.0 - MIN_UP * MIN_UP) / side
    return nx * scale, ny * scale, MIN_UP


@njit(cache=True, error_model="numpy", inline="always")
def _fit_frame(want, x, y, hx, hy, rest, travel, position, rotation, suspension, wheel, q):
    """The chassis fit for one frame (``q`` (4, 3) scratch): the ground net's normal is the
    up axis, forward is the heading projected onto it, the origin sits where the
    suspension offsets average zero, clamped to ``travel`` (reference: ``fit_chassis`` in
    solver/reference_ground.py)."""
    for w in range(4):
        q[w, 0] = want[w, 0]
        q[w, 1] = want[w, 1]
        q[w, 2] = want[w, 2] - rest[w, 2]
    # The net's diagonals (wheel order FL, FR, RL, RR): RL to FR and RR to FL.
    a0, a1, a2 = q[1, 0] - q[2, 0], q[1, 1] - q[2, 1], q[1, 2] - q[2, 2]
    b0, b1, b2 = q[0, 0] - q[3, 0], q[0, 1] - q[3, 1], q[0, 2] - q[3, 2]
    nx, ny, nz = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    nx, ny, nz = _tilt_limited(nx, ny, nz)
    f0, f1, f2 = hx, hy, -(nx * hx + ny * hy) / nz
    length = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    f0, f1, f2 = f0 / length, f1 / length, f2 / length
    r0, r1, r2 = f1 * nz - f2 * ny, f2 * nx - f0 * nz, f0 * ny - f1 * nx
    rotation[0, 0], rotation[1, 0], rotation[2, 0] = r0, r1, r2
    rotation[0, 1], rotation[1, 1], rotation[2, 1] = f0, f1, f2
    rotation[0, 2], rotation[1, 2], rotation[2, 2] = nx, ny, nz
    along_sum = 0.0
    for w in range(4):
        for i in range(3):
            wheel[w, i] = rotation[i, 0] * rest[w, 0] + rotation[i, 1] * rest[w, 1] \
                + rotation[i, 2] * rest[w, 2]  # placed, for now
        suspension[w] = (want[w, 0] - wheel[w, 0]) * nx + (want[w, 1] - wheel[w, 1]) * ny \
            + (want[w, 2] - wheel[w, 2]) * nz  # along the normal, for now
        along_sum += suspension[w]
    z = (along_sum / 4.0 - x * nx - y * ny) / nz
    level = x * nx + y * ny + z * nz
    top = -math.inf
    for w in range(4):
        suspension[w] -= level
        top = max(top, suspension[w])
    excess = max(top - travel, 0.0)
    z += excess / nz
    position[0], position[1], position[2] = x, y, z
    for w in range(4):
        s = max(suspension[w] - excess, -travel)
        suspension[w] = s
        wheel[w, 0] += x + s * nx
        wheel[w, 1] += y + s * ny
        wheel[w, 2] += z + s * nz
