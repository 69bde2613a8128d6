"""Exact wheel contact on triangle terrain: compiled kernels for the ground stage.

A wheel is a disc of radius ``r`` standing in the vertical plane of its rolling direction
``(fx, fy)``, swept ``hw`` to either side across the tyre width (a cylinder). Over its
footprint rectangle (``|d| <= r`` along, ``|u| <= hw`` across) the centre must sit at
``max h(d, u) + sqrt(r^2 - d^2)`` to just touch the terrain. On a triangle that function
is linear in ``u`` plus a concave term in ``d``, so its maximum over the part of the
triangle inside the footprint lies on the clipped polygon's edges, where it has a closed
form. Evaluating every triangle under the footprint this way is exact: no sample spacing,
no sinking into kerbs or sharp bumps.

Two ways to find those triangles:

- :func:`mesh_contacts`: walk from seed triangles (Embree hits) across shared edges to
  every triangle whose outline overlaps the footprint (grown by ``reach`` so a footprint
  that moved since the seeds were cast is still reached).
- :func:`grid_contacts`: a heightfield enumerates the cells under the footprint directly.

A triangle that cannot beat the best value found so far (its plane over its bounding box,
clipped to the footprint, bounds it) is skipped unclipped, as is a clipped edge that cannot
(its higher end plus the circle at its nearest point to the centre): the answer is the same.

Both write ``out[n] = (f, d, u, h)``: centre height, and the contact point in the wheel's
frame (``d`` along, ``u`` across, ``h`` world height); ``f = -inf`` where nothing is under it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

MISS = -np.inf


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


@njit(cache=True)
def _bound(v, dmin, dmax, umin, umax, r, hw):
    """Upper bound of ``h + sqrt(r^2 - d^2)`` over a triangle ``v`` (rows d, u, h) inside
    the footprint: its plane over its bounding box clipped to the footprint, where the
    function separates into a linear part in ``u`` and a concave one in ``d``."""
    e1d, e1u, e1h = v[1, 0] - v[0, 0], v[1, 1] - v[0, 1], v[1, 2] - v[0, 2]
    e2d, e2u, e2h = v[2, 0] - v[0, 0], v[2, 1] - v[0, 1], v[2, 2] - v[0, 2]
    det = e1d * e2u - e1u * e2d
    if abs(det) < 1e-12:  # seen edge-on from above (a wall): no plane to bound with
        return np.inf
    b = (e1h * e2u - e2h * e1u) / det
    c = (e1d * e2h - e2d * e1h) / det
    lo = max(dmin, -r)
    hi = min(dmax, r)
    d = min(max(b * r / math.sqrt(1.0 + b * b), lo), hi)
    u = min(umax, hw) if c > 0.0 else max(umin, -hw)
    top = v[0, 2] + b * (d - v[0, 0]) + c * (u - v[0, 1]) + math.sqrt(max(r * r - d * d, 0.0))
    return top + 1e-9 * (1.0 + abs(top))  # rounding: never below the true maximum


@njit(cache=True)
def _triangle(tri, t, wx, wy, fx, fy, r, hw, reach, buf_a, buf_b, best):
    """Evaluate triangle ``tri[t]`` (9 floats) against a footprint; True if its outline
    overlaps the footprint grown by ``reach`` (the walk continues through it)."""
    dmin = 1e300
    dmax = -1e300
    umin = 1e300
    umax = -1e300
    for k in range(3):
        px = tri[t, 3 * k] - wx
        py = tri[t, 3 * k + 1] - wy
        d = px * fx + py * fy
        u = px * fy - py * fx
        buf_a[k, 0] = d
        buf_a[k, 1] = u
        buf_a[k, 2] = tri[t, 3 * k + 2]
        dmin = min(dmin, d)
        dmax = max(dmax, d)
        umin = min(umin, u)
        umax = max(umax, u)
    grown_r = r + reach
    grown_w = hw + reach
    if dmax < -grown_r or dmin > grown_r or umax < -grown_w or umin > grown_w:
        return False
    if dmax < -r or dmin > r or umax < -hw or umin > hw:
        return True
    # Bound: h <= the highest vertex, and |d| >= the nearest the triangle comes to d = 0,
    # so a triangle that cannot beat the best so far needs no clipping (same answer).
    if best[0] > MISS and _bound(buf_a, dmin, dmax, umin, umax, r, hw) <= best[0]:
        return True
    n = _clip(buf_a, 3, buf_b, 0, 1.0, r)
    n = _clip(buf_b, n, buf_a, 0, -1.0, r)
    n = _clip(buf_a, n, buf_b, 1, 1.0, hw)
    n = _clip(buf_b, n, buf_a, 1, -1.0, hw)
    src = buf_a
    for k in range(n):
        k2 = k + 1 if k + 1 < n else 0
        _edge_max(src[k, 0], src[k, 1], src[k, 2], src[k2, 0], src[k2, 1], src[k2, 2], r, best)
    return True


@njit(cache=True)
def walk_wheel(tri, nbr_ptr, nbr_idx, seeds, wx, wy, fx, fy, r, hw, reach, stamp, stack,
               mark, buf_a, buf_b, best, keep):
    """One wheel: flood-fill from ``seeds`` (triangle ids, -1 = none) across shared edges
    through every triangle whose outline overlaps the footprint grown by ``reach``,
    evaluating each into ``best``. Those triangles are listed in ``keep``: returns their
    count, or -1 when ``keep`` was too small (the evaluation is complete either way).
    A triangle is visited when ``stamp == mark`` (a fresh mark per call)."""
    top = 0
    count = 0
    lead = 0
    room = keep.shape[0]
    for k in range(seeds.shape[0]):
        t = seeds[k]
        if t >= 0 and stamp[t] != mark:
            stamp[t] = mark
            stack[top] = t
            top += 1
    while top > 0:
        top -= 1
        t = stack[top]
        before = best[0]
        if _triangle(tri, t, wx, wy, fx, fy, r, hw, reach, buf_a, buf_b, best):
            if count >= 0:
                if count < room:
                    if best[0] > before:
                        lead = count
                    keep[count] = t
                    count += 1
                else:
                    count = -1
            for q in range(nbr_ptr[t], nbr_ptr[t + 1]):
                nb = nbr_idx[q]
                if stamp[nb] != mark:
                    stamp[nb] = mark
                    stack[top] = nb
                    top += 1
    if count > 0:  # the best triangle first next time: it bounds the others soonest
        keep[0], keep[lead] = keep[lead], keep[0]
    return count


@njit(cache=True)
def listed_wheel(tri, keep, count, wx, wy, fx, fy, r, hw, buf_a, buf_b, best):
    """One wheel: evaluate the triangles ``keep[:count]`` (found by :func:`walk_wheel` for a
    footprint within its ``reach`` of this one) into ``best``; the best one moves first."""
    lead = 0
    for k in range(count):
        before = best[0]
        _triangle(tri, keep[k], wx, wy, fx, fy, r, hw, 0.0, buf_a, buf_b, best)
        if best[0] > before:
            lead = k
    if count > 0:
        keep[0], keep[lead] = keep[lead], keep[0]


@njit(cache=True)
def grid_wheel(heights, x0, y0, dx, dy, wx, wy, fx, fy, r, hw, buf_a, buf_b, tri, best):
    """One wheel: every heightfield triangle under the footprint (the mesh's split)."""
    ny, nx = heights.shape
    ex = abs(r * fx) + abs(hw * fy)
    ey = abs(r * fy) + abs(hw * fx)
    j0 = max(int(math.floor((wx - ex - x0) / dx)), 0)
    j1 = min(int(math.floor((wx + ex - x0) / dx)), nx - 2)
    i0 = max(int(math.floor((wy - ey - y0) / dy)), 0)
    i1 = min(int(math.floor((wy + ey - y0) / dy)), ny - 2)
    for i in range(i0, i1 + 1):
        ya = y0 + i * dy
        yb = y0 + (i + 1) * dy
        for j in range(j0, j1 + 1):
            xa = x0 + j * dx
            xb = x0 + (j + 1) * dx
            # (00, 10, 11) then (00, 11, 01): the split HeightField.mesh_arrays uses.
            tri[0, 0], tri[0, 1], tri[0, 2] = xa, ya, heights[i, j]
            tri[0, 3], tri[0, 4], tri[0, 5] = xb, ya, heights[i, j + 1]
            tri[0, 6], tri[0, 7], tri[0, 8] = xb, yb, heights[i + 1, j + 1]
            _triangle(tri, 0, wx, wy, fx, fy, r, hw, 0.0, buf_a, buf_b, best)
            tri[0, 3], tri[0, 4], tri[0, 5] = xb, yb, heights[i + 1, j + 1]
            tri[0, 6], tri[0, 7], tri[0, 8] = xa, yb, heights[i + 1, j]
            _triangle(tri, 0, wx, wy, fx, fy, r, hw, 0.0, buf_a, buf_b, best)


@njit(cache=True)
def mesh_contacts(tri, nbr_ptr, nbr_idx, seeds, wx, wy, fx, fy, r, hw, reach, out,
                  stamp, stack, mark0):
    """Per wheel n: walk from ``seeds[n]`` (triangle ids, -1 = none) over the mesh.

    tri (M, 9) world vertices per triangle; nbr_ptr/nbr_idx: CSR edge neighbours;
    seeds (N, S); wx, wy, fx, fy, r, hw, reach (N,); out (N, 4). ``stamp`` and ``stack``
    (M,) int64 are scratch kept between calls: a triangle is visited for wheel n when
    ``stamp == mark0 + n + 1``; returns the next free mark.
    """
    buf_a = np.empty((12, 3))
    buf_b = np.empty((12, 3))
    best = np.empty(4)
    keep = np.empty(0, dtype=np.int64)
    for n in range(seeds.shape[0]):
        best[0] = MISS
        best[1] = 0.0
        best[2] = 0.0
        best[3] = 0.0
        walk_wheel(tri, nbr_ptr, nbr_idx, seeds[n], wx[n], wy[n], fx[n], fy[n], r[n], hw[n],
                   reach[n], stamp, stack, mark0 + n + 1, buf_a, buf_b, best, keep)
        for c in range(4):
            out[n, c] = best[c]
    return mark0 + seeds.shape[0]


@njit(cache=True)
def grid_contacts(heights, x0, y0, dx, dy, wx, wy, fx, fy, r, hw, out):
    """Per wheel n: every heightfield triangle under the footprint (same split as the mesh)."""
    buf_a = np.empty((12, 3))
    buf_b = np.empty((12, 3))
    best = np.empty(4)
    tri = np.empty((1, 9))
    for n in range(wx.shape[0]):
        best[0] = MISS
        best[1] = 0.0
        best[2] = 0.0
        best[3] = 0.0
        grid_wheel(heights, x0, y0, dx, dy, wx[n], wy[n], fx[n], fy[n], r[n], hw[n],
                   buf_a, buf_b, tri, best)
        for c in range(4):
            out[n, c] = best[c]
