"""Exact wheel contact on triangle terrain: compiled kernels for the ground stage.

A wheel is a disc of radius ``r`` standing in the vertical plane of its rolling direction
``(fx, fy)``, swept ``hw`` to either side across the tyre width (a cylinder). Over its
footprint rectangle (``|d| <= r`` along, ``|u| <= hw`` across) the centre must sit at
``max h(d, u) + sqrt(r^2 - d^2)`` to just touch the terrain. On a triangle that function
is linear in ``u`` plus a concave term in ``d``, so its maximum over the part of the
triangle inside the footprint lies on the clipped polygon's edges, where it has a closed
form. Evaluating every triangle under the footprint this way is exact: no sample spacing,
no sinking into kerbs or sharp bumps.

The triangles under a footprint come from a heightfield's cells (:func:`grid_gather`,
:func:`grid_wheel`) or a walk across shared edges from seed triangles that Embree hit
(:func:`walk_wheel`; a list of triangle ids: :func:`listed_wheel`); the ground stage asks
for them through :func:`gather_wheel` and :func:`finish_wheel`, which pick the kind of
terrain data at compile time, and seeds the walk with :func:`seed_points`' rays. Each
triangle becomes a *candidate*, and :func:`settle` gives each an upper bound:
its plane over its bounding box clipped to the footprint, where the function separates
into a concave part in ``d`` and a linear one in ``u`` and so has a closed-form maximum.
Candidates are then settled branch-and-bound, highest bound first: when the point where a
bound is reached lies inside its triangle the bound is the triangle's exact maximum;
otherwise :func:`_exact` evaluates the polygon's edges: the triangle's edges inside the
footprint and the footprint's rising side inside the triangle. Settling stops at the
first bound that cannot beat the best so far, so on smooth ground one or two of the
triangles under a wheel are evaluated and the rest cost a bound each; the answer is the
same as evaluating every one.

Results go into ``best = (f, d, u, h)``: centre height, and the contact point in the wheel's
frame (``d`` along, ``u`` across, ``h`` world height); ``f = -inf`` where nothing is under it.
Scratch for one wheel is :func:`workspace`'s ``verts, cand``, passed as two arrays: numba
counts a reference for every array taken out of a tuple or sliced out of another, and doing
that per wheel made the whole kernel a third slower. For the same reason the gathering
loops, which the ground stage inlines, call nothing, and :func:`settle`, which it calls,
inlines everything it uses. The kernels use numpy's error model:
every division here is guarded, and Python's would check each one for zero on the hot path.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.extending import overload

from realtime.terrain.core import TRI_SLOPE_X, TRI_SLOPE_Y

MISS = -np.inf
CANDIDATES = 64  # candidates one wheel's scratch holds (more: settled in parts)

# One wheel's contact, ``best`` (BEST_SLOTS,): the centre height (MISS: nothing under the
# wheel) and where it touches: along and across in the wheel's frame, and its world height.
B_HEIGHT, B_ALONG, B_ACROSS, B_CONTACT_Z = range(4)
BEST_SLOTS = 4
# One candidate triangle, a row of ``cand`` (CANDIDATES, CAND_COLUMNS): its upper bound,
# where it is reached (along, across, height), the footprint side its plane rises towards,
# and the plane's slopes along and across.
C_BOUND, C_ALONG, C_ACROSS, C_HEIGHT, C_SIDE, C_SLOPE_ALONG, C_SLOPE_ACROSS = range(7)
CAND_COLUMNS = 7


@njit(cache=True, error_model="numpy")
def workspace(room: int = CANDIDATES) -> tuple[np.ndarray, np.ndarray]:
    """Scratch for one wheel: ``room`` candidate triangles in the wheel frame (``verts``)
    and their bounds (``cand``: bound, d, u, h, side, then the plane's slopes along and
    across, see :func:`_bound`)."""
    return np.empty((room, 3, 3)), np.empty((room, CAND_COLUMNS))


@njit(cache=True, error_model="numpy", inline="always")
def _load(verts, m, x0, y0, z0, x1, y1, z1, x2, y2, z2, wx, wy, fx, fy):
    """A world triangle into ``verts[m]`` (3, 3), rows (d, u, h) in the wheel's frame at
    (wx, wy) rolling along (fx, fy); returns its bounding box (dmin, dmax, umin, umax)."""
    px, py = x0 - wx, y0 - wy
    d0, u0 = px * fx + py * fy, px * fy - py * fx
    px, py = x1 - wx, y1 - wy
    d1, u1 = px * fx + py * fy, px * fy - py * fx
    px, py = x2 - wx, y2 - wy
    d2, u2 = px * fx + py * fy, px * fy - py * fx
    verts[m, 0, 0], verts[m, 0, 1], verts[m, 0, 2] = d0, u0, z0
    verts[m, 1, 0], verts[m, 1, 1], verts[m, 1, 2] = d1, u1, z1
    verts[m, 2, 0], verts[m, 2, 1], verts[m, 2, 2] = d2, u2, z2
    return min(d0, min(d1, d2)), max(d0, max(d1, d2)), min(u0, min(u1, u2)), max(u0, max(u1, u2))


@njit(cache=True, error_model="numpy", inline="always")
def _bound(verts, cand, m, r, hw):
    """``cand[m]``'s bound, d, u, h and side: the upper bound of ``h + sqrt(r^2 - d^2)``
    over triangle ``verts[m]`` inside the footprint (its plane over its bounding box
    clipped to the footprint), where it is reached, and the side of the footprint its
    plane rises towards (+1 or -1). The plane's slopes along and across are already there;
    a triangle seen edge-on from above (a wall, NaN slopes) gets bound +inf, side 0.
    """
    b, c = cand[m, C_SLOPE_ALONG], cand[m, C_SLOPE_ACROSS]
    d0, u0, h0 = verts[m, 0, 0], verts[m, 0, 1], verts[m, 0, 2]
    d1, u1 = verts[m, 1, 0], verts[m, 1, 1]
    d2, u2 = verts[m, 2, 0], verts[m, 2, 1]
    dmin, dmax = min(d0, min(d1, d2)), max(d0, max(d1, d2))
    umin, umax = min(u0, min(u1, u2)), max(u0, max(u1, u2))
    if math.isnan(b):
        cand[m, C_BOUND] = np.inf
        cand[m, C_SIDE] = 0.0
        return
    d = min(max(b * r / math.sqrt(1.0 + b * b), max(dmin, -r)), min(dmax, r))
    u = min(umax, hw) if c > 0.0 else max(umin, -hw)
    h = h0 + b * (d - d0) + c * (u - u0)
    cand[m, C_BOUND] = h + math.sqrt(max(r * r - d * d, 0.0))
    cand[m, C_ALONG] = d
    cand[m, C_ACROSS] = u
    cand[m, C_HEIGHT] = h
    cand[m, C_SIDE] = 1.0 if c >= 0.0 else -1.0


@njit(cache=True, error_model="numpy", inline="always")
def _inside(verts, k, d, u):
    """Whether (d, u) lies in triangle ``verts[k]`` (either winding, edges included)."""
    d0, u0 = verts[k, 0, 0], verts[k, 0, 1]
    d1, u1 = verts[k, 1, 0], verts[k, 1, 1]
    d2, u2 = verts[k, 2, 0], verts[k, 2, 1]
    s0 = (d1 - d0) * (u - u0) - (u1 - u0) * (d - d0)
    s1 = (d2 - d1) * (u - u1) - (u2 - u1) * (d - d1)
    s2 = (d0 - d2) * (u - u2) - (u0 - u2) * (d - d2)
    return (s0 >= 0.0 and s1 >= 0.0 and s2 >= 0.0) or (s0 <= 0.0 and s1 <= 0.0 and s2 <= 0.0)


@njit(cache=True, error_model="numpy", inline="always")
def _exact(d0, u0, h0, d1, u1, h1, d2, u2, h2, r, hw, side, best):
    """The exact maximum over a triangle inside the footprint as ``(f, d, u, h)`` if it
    beats ``best``, else ``f = -inf``.

    It lies on the boundary of that polygon: on the triangle's edges inside the footprint,
    or on the footprint's long side ``u = side * hw`` inside the triangle (the function is
    linear across the width, rising towards ``side``; both sides when ``side`` is 0). The
    footprint's ends, at ``d = +-r``, are no higher than their corners. Each piece is a
    segment, and on a segment the maximum has a closed form. Scalars only and no calls,
    so that :func:`settle` inlines it: numba counts references to the arrays of a function
    that makes a call, on every call of that function."""
    top_f, top_d, top_u, top_h = MISS, 0.0, 0.0, 0.0
    for piece in range(5):
        floor = max(best, top_f)
        if piece < 3:  # a triangle edge, clipped to the footprint (Liang-Barsky)
            if piece == 0:
                ad, au, ah, bd, bu, bh = d0, u0, h0, d1, u1, h1
            elif piece == 1:
                ad, au, ah, bd, bu, bh = d1, u1, h1, d2, u2, h2
            else:
                ad, au, ah, bd, bu, bh = d2, u2, h2, d0, u0, h0
            if max(ah, bh) + r <= floor:
                continue  # cannot beat the best so far wherever it is
            t0, t1 = 0.0, 1.0
            for a, b, limit in ((ad, bd, r), (-ad, -bd, r), (au, bu, hw), (-au, -bu, hw)):
                if a > limit:
                    t0 = 2.0 if b > limit else max(t0, (a - limit) / (a - b))
                elif b > limit:
                    t1 = min(t1, (limit - a) / (b - a))
            if t0 > t1:
                continue
            ed, eu, eh = bd - ad, bu - au, bh - ah
            sd0, su0, sh0 = ad + t0 * ed, au + t0 * eu, ah + t0 * eh
            sd1, su1, sh1 = ad + t1 * ed, au + t1 * eu, ah + t1 * eh
        else:  # the footprint's side u = s inside the triangle and |d| <= r
            if (piece == 3 and side < 0.0) or (piece == 4 and side > 0.0):
                continue
            s = hw if piece == 3 else -hw
            lo_d, lo_h, hi_d, hi_h = np.inf, 0.0, -np.inf, 0.0
            for da, ua, ha, db, ub, hb in ((d0, u0, h0, d1, u1, h1), (d1, u1, h1, d2, u2, h2),
                                           (d2, u2, h2, d0, u0, h0)):
                if ua == ub or (ua - s) * (ub - s) > 0.0:
                    continue
                t = (s - ua) / (ub - ua)
                d = da + t * (db - da)
                h = ha + t * (hb - ha)
                if d < lo_d:
                    lo_d, lo_h = d, h
                if d > hi_d:
                    hi_d, hi_h = d, h
            if lo_d > hi_d or hi_d < -r or lo_d > r:
                continue
            if lo_d < -r:  # clip to the footprint's length
                lo_h += (hi_h - lo_h) * (-r - lo_d) / (hi_d - lo_d)
                lo_d = -r
            if hi_d > r:
                hi_h = lo_h + (hi_h - lo_h) * (r - lo_d) / (hi_d - lo_d)
                hi_d = r
            sd0, su0, sh0, sd1, su1, sh1 = lo_d, s, lo_h, hi_d, s, hi_h
        # The segment's maximum. A bound first (no square roots): it is no higher than its
        # higher end and comes no nearer d = 0 than ``near``.
        gap = floor - max(sh0, sh1)
        if gap >= 0.0:
            near2 = 0.0 if sd0 * sd1 <= 0.0 else min(sd0 * sd0, sd1 * sd1)
            if gap * gap >= r * r - near2:
                continue
        dd = sd1 - sd0
        dh = sh1 - sh0
        if abs(dd) < 1e-12:
            t = 1.0 if sh1 > sh0 else 0.0
        else:
            # Where the segment's slope dh/dd meets the circle's: d* = r sin(atan(dh/dd)).
            d_star = r * dh / math.sqrt(dd * dd + dh * dh)
            if dd < 0.0:
                d_star = -d_star
            t = min(max((d_star - sd0) / dd, 0.0), 1.0)
        d = sd0 + t * dd
        h = sh0 + t * dh
        f = h + math.sqrt(max(r * r - d * d, 0.0))
        if f > floor:
            top_f, top_d, top_u, top_h = f, d, su0 + t * (su1 - su0), h
    return top_f, top_d, top_u, top_h


@njit(cache=True, error_model="numpy")
def settle(verts, cand, m, r, hw, best):
    """Branch and bound over the first ``m`` candidates, into ``best``.

    Their bounds (:func:`_bound`) are computed first, here: gathering only records each
    triangle's slopes. Never inlined, and it calls nothing (:func:`_exact` is inlined):
    numba then counts no references to the arrays on each call."""
    for k in range(m):
        _bound(verts, cand, k, r, hw)
    while True:
        k = -1
        top = best[B_HEIGHT]
        for i in range(m):
            if cand[i, C_BOUND] > top:
                top = cand[i, C_BOUND]
                k = i
        if k < 0:
            return
        cand[k, C_BOUND] = MISS  # settled
        if top < np.inf and _inside(verts, k, cand[k, C_ALONG], cand[k, C_ACROSS]):
            best[B_HEIGHT], best[B_ALONG] = top, cand[k, C_ALONG]
            best[B_ACROSS], best[B_CONTACT_Z] = cand[k, C_ACROSS], cand[k, C_HEIGHT]
        else:
            got = _exact(verts[k, 0, 0], verts[k, 0, 1], verts[k, 0, 2], verts[k, 1, 0],
                         verts[k, 1, 1], verts[k, 1, 2], verts[k, 2, 0], verts[k, 2, 1],
                         verts[k, 2, 2], r, hw, cand[k, C_SIDE], best[B_HEIGHT])
            if got[0] > best[B_HEIGHT]:
                best[B_HEIGHT], best[B_ALONG], best[B_ACROSS], best[B_CONTACT_Z] = got


@njit(cache=True, error_model="numpy", inline="always")
def _gather(verts, cand, m, sx, sy, fx, fy, dmin, dmax, umin, umax, r, hw):
    """Make the triangle loaded at ``verts[m]`` (world slopes ``sx, sy``) candidate ``m``
    if it reaches into the footprint; returns the candidate count."""
    if dmax < -r or dmin > r or umax < -hw or umin > hw:
        return m
    cand[m, C_SLOPE_ALONG] = sx * fx + sy * fy
    cand[m, C_SLOPE_ACROSS] = sx * fy - sy * fx
    return m + 1


# The inlined loops below that load and gather candidates call nothing: a call inside
# them, even one never taken, costs numba reference counting on every pass and makes
# them several times slower. Their callers settle the candidates afterwards.


@njit(cache=True, error_model="numpy", inline="always")
def walk_wheel(tri, nbr3, nbr_ptr, nbr_idx, nbr_edge, seeds, row, wx, wy, fx, fy, r, hw,
               reach, stamp, stack, reached, mark, verts, cand):
    """One wheel: flood-fill from ``seeds[row]`` (triangle ids, -1 = none) through every
    triangle whose outline overlaps the footprint grown by ``reach``, listing them in
    ``reached`` and gathering the candidates among them. Returns how many it reached and
    how many candidates are ready for :func:`settle`; -1 when they did not all fit in the
    scratch: settle the ``reached`` list with :func:`listed_wheel` then.

    The fill crosses only shared edges that reach into the grown footprint (their bounding
    box does): the triangles overlapping a convex region are connected through such
    edges, so the ring of triangles just outside is mostly never loaded. ``nbr3`` (M, 3)
    names the triangle across each edge (-1: none; -2: several, listed in the CSR arrays
    ``nbr_ptr, nbr_idx, nbr_edge``). A triangle is
    visited when ``stamp == mark`` (a fresh mark per call); ``stack`` and ``reached`` are
    scratch as long as the mesh."""
    top = 0
    count = 0
    for k in range(seeds.shape[1]):
        t = seeds[row, k]
        if t >= 0 and stamp[t] != mark:
            stamp[t] = mark
            stack[top] = t
            top += 1
    grown_r = r + reach
    grown_w = hw + reach
    room = verts.shape[0]
    m = 0
    while top > 0:
        top -= 1
        t = stack[top]
        dmin, dmax, umin, umax = _load(verts, m, tri[t, 0], tri[t, 1], tri[t, 2], tri[t, 3],
                                       tri[t, 4], tri[t, 5], tri[t, 6], tri[t, 7], tri[t, 8],
                                       wx, wy, fx, fy)
        if dmax < -grown_r or dmin > grown_r or umax < -grown_w or umin > grown_w:
            continue
        reached[count] = t
        count += 1
        slot = m
        if m < room - 1:  # the last slot is where the next triangle loads
            m = _gather(verts, cand, m, tri[t, TRI_SLOPE_X], tri[t, TRI_SLOPE_Y], fx, fy, dmin,
                        dmax, umin, umax, r, hw)
        for e in range(3):
            nb = nbr3[t, e]
            if nb == -1:
                continue
            e2 = e + 1 if e < 2 else 0
            da, ua = verts[slot, e, 0], verts[slot, e, 1]
            db, ub = verts[slot, e2, 0], verts[slot, e2, 1]
            if max(da, db) < -grown_r or min(da, db) > grown_r or max(ua, ub) < -grown_w \
                    or min(ua, ub) > grown_w:
                continue
            if nb >= 0:
                if stamp[nb] != mark:
                    stamp[nb] = mark
                    stack[top] = nb
                    top += 1
                continue
            for q in range(nbr_ptr[t], nbr_ptr[t + 1]):  # an edge of three or more
                nb = nbr_idx[q]
                if nbr_edge[q] == e and stamp[nb] != mark:
                    stamp[nb] = mark
                    stack[top] = nb
                    top += 1
    return count, (m if m < room - 1 else -1)


@njit(cache=True, error_model="numpy")
def listed_wheel(tri, ids, count, wx, wy, fx, fy, r, hw, verts, cand, best):
    """One wheel: settle the triangles ``ids[:count]`` into ``best``, as many at a time as
    the scratch holds (how a wheel finishes when :func:`walk_wheel` overflowed)."""
    room = verts.shape[0]
    for start in range(0, count, room):
        m = 0
        for k in range(start, min(start + room, count)):
            t = ids[k]
            dmin, dmax, umin, umax = _load(verts, m, tri[t, 0], tri[t, 1], tri[t, 2],
                                           tri[t, 3], tri[t, 4], tri[t, 5], tri[t, 6],
                                           tri[t, 7], tri[t, 8], wx, wy, fx, fy)
            m = _gather(verts, cand, m, tri[t, TRI_SLOPE_X], tri[t, TRI_SLOPE_Y], fx, fy, dmin,
                        dmax, umin, umax, r, hw)
        settle(verts, cand, m, r, hw, best)


@njit(cache=True, error_model="numpy", inline="always")
def grid_gather(heights, x0, y0, dx, dy, wx, wy, fx, fy, r, hw, verts, cand, start):
    """One wheel: gather the heightfield triangles under the footprint (the mesh's split)
    from its ``start``-th cell on, as many as the scratch holds. Returns the candidate
    count for :func:`settle` and the next cell to start from (-1: none left)."""
    ny, nx = heights.shape
    ex = abs(r * fx) + abs(hw * fy)
    ey = abs(r * fy) + abs(hw * fx)
    j0 = max(int(math.floor((wx - ex - x0) / dx)), 0)
    j1 = min(int(math.floor((wx + ex - x0) / dx)), nx - 2)
    i0 = max(int(math.floor((wy - ey - y0) / dy)), 0)
    i1 = min(int(math.floor((wy + ey - y0) / dy)), ny - 2)
    if i1 < i0 or j1 < j0:
        return 0, -1
    cols = j1 - j0 + 1
    cells = (i1 - i0 + 1) * cols
    stop = min(start + verts.shape[0] // 2, cells)
    ix, iy = 1.0 / dx, 1.0 / dy
    m = 0
    for c in range(start, stop):
        i = i0 + c // cols
        j = j0 + c % cols
        xa = x0 + j * dx
        xb = xa + dx
        ya = y0 + i * dy
        yb = ya + dy
        z00, z10 = heights[i, j], heights[i, j + 1]
        z11, z01 = heights[i + 1, j + 1], heights[i + 1, j]
        # (00, 10, 11) then (00, 11, 01): the split HeightField.mesh_arrays uses.
        dmin, dmax, umin, umax = _load(verts, m, xa, ya, z00, xb, ya, z10, xb, yb, z11,
                                       wx, wy, fx, fy)
        m = _gather(verts, cand, m, (z10 - z00) * ix, (z11 - z10) * iy, fx, fy, dmin, dmax,
                    umin, umax, r, hw)
        dmin, dmax, umin, umax = _load(verts, m, xa, ya, z00, xb, yb, z11, xa, yb, z01,
                                       wx, wy, fx, fy)
        m = _gather(verts, cand, m, (z11 - z01) * ix, (z01 - z00) * iy, fx, fy, dmin, dmax,
                    umin, umax, r, hw)
    return m, (stop if stop < cells else -1)


@njit(cache=True, error_model="numpy")
def grid_wheel(heights, x0, y0, dx, dy, wx, wy, fx, fy, r, hw, verts, cand, best, start=0):
    """One wheel: every heightfield triangle under the footprint from its ``start``-th
    cell on, settled into ``best`` in as many parts as the scratch needs."""
    while start >= 0:
        m, start = grid_gather(heights, x0, y0, dx, dy, wx, wy, fx, fy, r, hw, verts, cand,
                               start)
        settle(verts, cand, m, r, hw, best)


# --- what the ground stage calls: one wheel's contact on either kind of terrain data ----


def gather_wheel(data, n, w, x, y, fx, fy, r, hw, x0, y0, mark, verts, cand):
    """Gather the candidates under wheel ``w`` of frame ``n`` at (x, y) for :func:`settle`.
    Returns ``(mark, ready, left)``: the last walk mark used (``mark`` is the one before),
    how many candidates are ready (-1: none, all is left to :func:`finish_wheel`) and what
    :func:`finish_wheel` must settle after them (-1: nothing, which is all but always the
    case). Compiled per kind of ``data``:

    - heightfield ``(heights, x0, y0, dx, dy)``: the cells under the footprint (``left``:
      the first cell that did not fit in the scratch);
    - mesh ``(triangles, nbr3, nbr_ptr, nbr_idx, nbr_edge, seeds, stamp, stack, reached)``: a
      walk from the wheel's seeds (``seeds[4 * n + w]``), cast at (x0, y0), reaching as far
      as the wheel has moved since (``left``: how many triangles it listed in ``reached``
      when they did not fit).

    Inlined, and it calls nothing: the settling is left to the caller, as a call from
    inlined code that takes arrays makes numba count references to them on every wheel.
    """
    raise NotImplementedError("compiled only")


@overload(gather_wheel, jit_options={"cache": True, "error_model": "numpy"}, inline="always")
def _gather_wheel_compiled(data, n, w, x, y, fx, fy, r, hw, x0, y0, mark, verts, cand):
    if len(data) == 5:
        def grid(data, n, w, x, y, fx, fy, r, hw, x0, y0, mark, verts, cand):
            heights, gx, gy, dx, dy = data
            m, left = grid_gather(heights, gx, gy, dx, dy, x, y, fx, fy, r, hw, verts, cand, 0)
            return mark, m, left
        return grid

    def mesh(data, n, w, x, y, fx, fy, r, hw, x0, y0, mark, verts, cand):
        tri, nbr3, nbr_ptr, nbr_idx, nbr_edge, seeds, stamp, stack, reached = data
        reach = math.sqrt((x - x0) * (x - x0) + (y - y0) * (y - y0)) + 1e-3
        count, m = walk_wheel(tri, nbr3, nbr_ptr, nbr_idx, nbr_edge, seeds, 4 * n + w, x, y,
                              fx, fy, r, hw, reach, stamp, stack, reached, mark + 1, verts,
                              cand)
        return mark + 1, m, (count if m < 0 else -1)
    return mesh


def finish_wheel(data, left, x, y, fx, fy, r, hw, verts, cand, best):
    """Settle what :func:`gather_wheel` left over into ``best`` (its scratch overflowed):
    heightfield cells from the ``left``-th on, or the first ``left`` triangles the mesh
    walk listed in ``reached``. Not inlined: it is rare, and it takes arrays."""
    raise NotImplementedError("compiled only")


@overload(finish_wheel, jit_options={"cache": True, "error_model": "numpy"})
def _finish_wheel_compiled(data, left, x, y, fx, fy, r, hw, verts, cand, best):
    if len(data) == 5:
        def grid(data, left, x, y, fx, fy, r, hw, verts, cand, best):
            heights, gx, gy, dx, dy = data
            grid_wheel(heights, gx, gy, dx, dy, x, y, fx, fy, r, hw, verts, cand, best, left)
        return grid

    def mesh(data, left, x, y, fx, fy, r, hw, verts, cand, best):
        listed_wheel(data[0], data[8], left, x, y, fx, fy, r, hw, verts, cand, best)
    return mesh


@njit(cache=True, error_model="numpy")
def seed_points(wx, wy, fx, fy, per_vehicle, radius, half_width, along, across, span, ox, oy,
                out):
    """The mesh walk's seed rays: per wheel (N, 4) an ``along`` x ``across`` grid over its
    footprint (``span`` of the radius along, the tyre width across; (V, 4) per vehicle),
    written as (x - ox, y - oy) into ``out[:, :2]`` (N * 4 * along * across, 3) float32,
    Embree's frame."""
    a = np.zeros(along)
    c = np.zeros(across)
    for i in range(along if along > 1 else 0):
        a[i] = span * (2.0 * i / (along - 1) - 1.0)
    for j in range(across if across > 1 else 0):
        c[j] = 2.0 * j / (across - 1) - 1.0
    k = 0
    for n in range(wx.shape[0]):
        veh = n // per_vehicle  # once per frame: an integer division is slow
        for w in range(4):
            r, hw = radius[veh, w], half_width[veh, w]
            ax, ay = fx[n, w], fy[n, w]
            x0, y0 = wx[n, w] - ox, wy[n, w] - oy
            for i in range(along):
                d = r * a[i]
                for j in range(across):
                    u = hw * c[j]
                    out[k, 0] = x0 + d * ax + u * ay
                    out[k, 1] = y0 + d * ay - u * ax
                    k += 1
