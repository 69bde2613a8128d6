"""Exact wheel contact on triangle terrain: compiled kernels for the ground stage.

A wheel is a disc of radius ``r`` standing in the vertical plane of its rolling direction
``(fx, fy)``, swept ``hw`` to either side across the tyre width (a cylinder). Over its
footprint rectangle (``|d| <= r`` along, ``|u| <= hw`` across) the centre must sit at
``max h(d, u) + sqrt(r^2 - d^2)`` to just touch the terrain. On a triangle that function
is linear in ``u`` plus a concave term in ``d``, so its maximum over the part of the
triangle inside the footprint lies on the clipped polygon's edges, where it has a closed
form. Evaluating every triangle under the footprint this way is exact: no sample spacing,
no sinking into kerbs or sharp bumps.

The triangles under a footprint come from a heightfield's cells (:func:`grid_wheel`), a
walk across shared edges from seed triangles that Embree hit (:func:`walk_wheel`), or a list
an earlier walk made (:func:`listed_wheel`). Each becomes a *candidate* with an upper bound:
its plane over its bounding box clipped to the footprint, where the function separates
into a concave part in ``d`` and a linear one in ``u`` and so has a closed-form maximum.
Candidates are then settled branch-and-bound, highest bound first: when the point where a
bound is reached lies inside its triangle the bound is the triangle's exact maximum (no
clipping); otherwise the triangle is clipped and its edges evaluated. Settling stops at the
first bound that cannot beat the best so far, so on smooth ground one or two of the
triangles under a wheel are evaluated and the rest cost a bound each; the answer is the
same as evaluating every one.

Results go into ``best = (f, d, u, h)``: centre height, and the contact point in the wheel's
frame (``d`` along, ``u`` across, ``h`` world height); ``f = -inf`` where nothing is under it.
Scratch for one wheel is :func:`workspace`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

MISS = -np.inf
CANDIDATES = 64  # candidates held per wheel before they are settled (then more are taken)


def workspace() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Scratch for one wheel: candidate triangles in the wheel frame, their bounds, and two
    polygon buffers for clipping."""
    return (np.empty((CANDIDATES, 3, 3)), np.empty((CANDIDATES, 4)), np.empty((12, 3)),
            np.empty((12, 3)))


@njit(cache=True)
def _clip(src, n, dst, axis, sign, limit):
    """Keep the part of polygon ``src[:n]`` with ``sign * p[axis] <= limit``; return count."""
    m = 0
    for k in range(n):
        k2 = k + 1 if k + 1 < n else 0
        vp = limit - sign * src[k, axis]
        vq = limit - sign * src[k2, axis]
        if vp >= 0.0:
            dst[m, 0] = src[k, 0]
            dst[m, 1] = src[k, 1]
            dst[m, 2] = src[k, 2]
            m += 1
        if (vp >= 0.0) != (vq >= 0.0):
            t = vp / (vp - vq)
            for c in range(3):
                dst[m, c] = src[k, c] + t * (src[k2, c] - src[k, c])
            m += 1
    return m


@njit(cache=True)
def _edge_max(d0, u0, h0, d1, u1, h1, r, best):
    """Max of ``h + sqrt(r^2 - d^2)`` on the segment; keep it in ``best`` if higher."""
    # Bound first (no square roots): the segment is no higher than its higher end and
    # comes no nearer d = 0 than ``near``; skip it when that cannot beat the best so far.
    gap = best[0] - max(h0, h1)
    if gap >= 0.0:
        near2 = 0.0 if d0 * d1 <= 0.0 else min(d0 * d0, d1 * d1)
        if gap * gap >= r * r - near2:
            return
    dd = d1 - d0
    dh = h1 - h0
    if abs(dd) < 1e-12:
        s = 1.0 if h1 > h0 else 0.0
    else:
        # Where the slope dh/dd of the segment meets the circle's: d* = r sin(atan(dh/dd)).
        d_star = r * dh / math.sqrt(dd * dd + dh * dh)
        if dd < 0.0:
            d_star = -d_star
        s = min(max((d_star - d0) / dd, 0.0), 1.0)
    d = d0 + s * dd
    h = h0 + s * dh
    f = h + math.sqrt(max(r * r - d * d, 0.0))
    if f > best[0]:
        best[0] = f
        best[1] = d
        best[2] = u0 + s * (u1 - u0)
        best[3] = h


@njit(cache=True, inline="always")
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


@njit(cache=True, inline="always")
def _bound(verts, cand, m, dmin, dmax, umin, umax, r, hw):
    """``cand[m] = (bound, d, u, h)``: the upper bound of ``h + sqrt(r^2 - d^2)`` over
    triangle ``verts[m]`` inside the footprint (its plane over its clipped bounding box) and
    where it is reached. A triangle seen edge-on from above (a wall) has no plane: +inf."""
    d0, u0, h0 = verts[m, 0, 0], verts[m, 0, 1], verts[m, 0, 2]
    e1d, e1u, e1h = verts[m, 1, 0] - d0, verts[m, 1, 1] - u0, verts[m, 1, 2] - h0
    e2d, e2u, e2h = verts[m, 2, 0] - d0, verts[m, 2, 1] - u0, verts[m, 2, 2] - h0
    det = e1d * e2u - e1u * e2d
    if abs(det) < 1e-12:
        cand[m, 0] = np.inf
        return
    b = (e1h * e2u - e2h * e1u) / det
    c = (e1d * e2h - e2d * e1h) / det
    d = min(max(b * r / math.sqrt(1.0 + b * b), max(dmin, -r)), min(dmax, r))
    u = min(umax, hw) if c > 0.0 else max(umin, -hw)
    h = h0 + b * (d - d0) + c * (u - u0)
    cand[m, 0] = h + math.sqrt(max(r * r - d * d, 0.0))
    cand[m, 1] = d
    cand[m, 2] = u
    cand[m, 3] = h


@njit(cache=True, inline="always")
def _inside(verts, k, d, u):
    """Whether (d, u) lies in triangle ``verts[k]`` (either winding, edges included)."""
    d0, u0 = verts[k, 0, 0], verts[k, 0, 1]
    d1, u1 = verts[k, 1, 0], verts[k, 1, 1]
    d2, u2 = verts[k, 2, 0], verts[k, 2, 1]
    s0 = (d1 - d0) * (u - u0) - (u1 - u0) * (d - d0)
    s1 = (d2 - d1) * (u - u1) - (u2 - u1) * (d - d1)
    s2 = (d0 - d2) * (u - u2) - (u0 - u2) * (d - d2)
    return (s0 >= 0.0 and s1 >= 0.0 and s2 >= 0.0) or (s0 <= 0.0 and s1 <= 0.0 and s2 <= 0.0)


@njit(cache=True)
def _exact(verts, k, r, hw, buf_a, buf_b, best):
    """The exact maximum over triangle ``verts[k]`` clipped to the footprint, into ``best``."""
    for i in range(3):
        buf_a[i, 0] = verts[k, i, 0]
        buf_a[i, 1] = verts[k, i, 1]
        buf_a[i, 2] = verts[k, i, 2]
    n = _clip(buf_a, 3, buf_b, 0, 1.0, r)
    n = _clip(buf_b, n, buf_a, 0, -1.0, r)
    n = _clip(buf_a, n, buf_b, 1, 1.0, hw)
    n = _clip(buf_b, n, buf_a, 1, -1.0, hw)
    for i in range(n):
        i2 = i + 1 if i + 1 < n else 0
        _edge_max(buf_a[i, 0], buf_a[i, 1], buf_a[i, 2], buf_a[i2, 0], buf_a[i2, 1],
                  buf_a[i2, 2], r, best)


@njit(cache=True, inline="always")
def _settle(verts, cand, m, r, hw, buf_a, buf_b, best):
    """Branch and bound over the first ``m`` candidates, into ``best``."""
    while True:
        k = -1
        top = best[0]
        for i in range(m):
            if cand[i, 0] > top:
                top = cand[i, 0]
                k = i
        if k < 0:
            return
        cand[k, 0] = MISS  # settled
        if top < np.inf and _inside(verts, k, cand[k, 1], cand[k, 2]):
            best[0], best[1], best[2], best[3] = top, cand[k, 1], cand[k, 2], cand[k, 3]
        else:
            _exact(verts, k, r, hw, buf_a, buf_b, best)


@njit(cache=True, inline="always")
def _gather(verts, cand, m, dmin, dmax, umin, umax, r, hw):
    """Make the triangle loaded at ``verts[m]`` candidate ``m`` if it reaches into the
    footprint; returns the candidate count."""
    if dmax < -r or dmin > r or umax < -hw or umin > hw:
        return m
    _bound(verts, cand, m, dmin, dmax, umin, umax, r, hw)
    return m + 1


# The loops below that load and gather candidates call nothing that takes the scratch
# arrays except leaf functions: a call to ``_settle`` inside them, even one never taken,
# costs numba reference counting on every pass and makes them several times slower.


@njit(cache=True)
def walk_wheel(tri, nbr_ptr, nbr_idx, seeds, wx, wy, fx, fy, r, hw, reach, stamp, stack,
               reached, mark, work, best):
    """One wheel: flood-fill from ``seeds`` (triangle ids, -1 = none) across shared edges
    through every triangle whose outline overlaps the footprint grown by ``reach``, listing
    them in ``reached`` (returns their count), and settle them into ``best``. A triangle is
    visited when ``stamp == mark`` (a fresh mark per call); ``stack`` and ``reached`` are
    scratch as long as the mesh."""
    top = 0
    count = 0
    for k in range(seeds.shape[0]):
        t = seeds[k]
        if t >= 0 and stamp[t] != mark:
            stamp[t] = mark
            stack[top] = t
            top += 1
    grown_r = r + reach
    grown_w = hw + reach
    verts, cand, buf_a, buf_b = work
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
        if m < room - 1:  # the last slot is where the next triangle loads
            m = _gather(verts, cand, m, dmin, dmax, umin, umax, r, hw)
        for q in range(nbr_ptr[t], nbr_ptr[t + 1]):
            nb = nbr_idx[q]
            if stamp[nb] != mark:
                stamp[nb] = mark
                stack[top] = nb
                top += 1
    if m < room - 1:
        _settle(verts, cand, m, r, hw, buf_a, buf_b, best)
    else:  # more candidates than the scratch holds: settle the whole list in parts
        listed_wheel(tri, reached, count, wx, wy, fx, fy, r, hw, work, best)
    return count


@njit(cache=True)
def listed_wheel(tri, ids, count, wx, wy, fx, fy, r, hw, work, best):
    """One wheel: settle the triangles ``ids[:count]`` into ``best`` (a list made by
    :func:`walk_wheel` for a footprint within its ``reach`` of this one)."""
    verts, cand, buf_a, buf_b = work
    room = verts.shape[0]
    for start in range(0, count, room):
        m = 0
        for k in range(start, min(start + room, count)):
            t = ids[k]
            dmin, dmax, umin, umax = _load(verts, m, tri[t, 0], tri[t, 1], tri[t, 2],
                                           tri[t, 3], tri[t, 4], tri[t, 5], tri[t, 6],
                                           tri[t, 7], tri[t, 8], wx, wy, fx, fy)
            m = _gather(verts, cand, m, dmin, dmax, umin, umax, r, hw)
        _settle(verts, cand, m, r, hw, buf_a, buf_b, best)


@njit(cache=True)
def grid_wheel(heights, x0, y0, dx, dy, wx, wy, fx, fy, r, hw, work, best):
    """One wheel: every heightfield triangle under the footprint (the mesh's split)."""
    ny, nx = heights.shape
    ex = abs(r * fx) + abs(hw * fy)
    ey = abs(r * fy) + abs(hw * fx)
    j0 = max(int(math.floor((wx - ex - x0) / dx)), 0)
    j1 = min(int(math.floor((wx + ex - x0) / dx)), nx - 2)
    i0 = max(int(math.floor((wy - ey - y0) / dy)), 0)
    i1 = min(int(math.floor((wy + ey - y0) / dy)), ny - 2)
    if i1 < i0 or j1 < j0:
        return
    verts, cand, buf_a, buf_b = work
    cols = j1 - j0 + 1
    cells = (i1 - i0 + 1) * cols
    room = verts.shape[0] // 2
    for start in range(0, cells, room):
        m = 0
        for c in range(start, min(start + room, cells)):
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
            m = _gather(verts, cand, m, dmin, dmax, umin, umax, r, hw)
            dmin, dmax, umin, umax = _load(verts, m, xa, ya, z00, xb, yb, z11, xa, yb, z01,
                                           wx, wy, fx, fy)
            m = _gather(verts, cand, m, dmin, dmax, umin, umax, r, hw)
        _settle(verts, cand, m, r, hw, buf_a, buf_b, best)


@njit(cache=True)
def grid_contacts(heights, x0, y0, dx, dy, wx, wy, fx, fy, r, hw, out):
    """Per wheel n: :func:`grid_wheel` into ``out[n] = (f, d, u, h)``; arrays (N,)."""
    work = (np.empty((CANDIDATES, 3, 3)), np.empty((CANDIDATES, 4)), np.empty((12, 3)),
            np.empty((12, 3)))
    best = np.empty(4)
    for n in range(wx.shape[0]):
        best[0] = MISS
        best[1] = 0.0
        best[2] = 0.0
        best[3] = 0.0
        grid_wheel(heights, x0, y0, dx, dy, wx[n], wy[n], fx[n], fy[n], r[n], hw[n], work,
                   best)
        for c in range(4):
            out[n, c] = best[c]
