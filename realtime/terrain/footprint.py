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
    dd = d1 - d0
    dh = h1 - h0
    if abs(dd) < 1e-12:
        s = 1.0 if h1 > h0 else 0.0
    else:
        b = dh / dd
        d_star = b * r / math.sqrt(1.0 + b * b)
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
def _triangle(tri, wx, wy, fx, fy, r, hw, reach, buf_a, buf_b, best):
    """Evaluate one triangle (9 floats) against a footprint; True if its outline overlaps
    the footprint grown by ``reach`` (the walk continues through it)."""
    dmin = 1e300
    dmax = -1e300
    umin = 1e300
    umax = -1e300
    for k in range(3):
        px = tri[3 * k] - wx
        py = tri[3 * k + 1] - wy
        d = px * fx + py * fy
        u = px * fy - py * fx
        buf_a[k, 0] = d
        buf_a[k, 1] = u
        buf_a[k, 2] = tri[3 * k + 2]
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
    n = _clip(buf_a, 3, buf_b, 0, 1.0, r)
    n = _clip(buf_b, n, buf_a, 0, -1.0, r)
    n = _clip(buf_a, n, buf_b, 1, 1.0, hw)
    n = _clip(buf_b, n, buf_a, 1, -1.0, hw)
    for k in range(n):
        k2 = k + 1 if k + 1 < n else 0
        _edge_max(buf_a[k, 0], buf_a[k, 1], buf_a[k, 2],
                  buf_a[k2, 0], buf_a[k2, 1], buf_a[k2, 2], r, best)
    return True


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
    for n in range(seeds.shape[0]):
        best[0] = MISS
        best[1] = 0.0
        best[2] = 0.0
        best[3] = 0.0
        mark = mark0 + n + 1
        top = 0
        for k in range(seeds.shape[1]):
            t = seeds[n, k]
            if t >= 0 and stamp[t] != mark:
                stamp[t] = mark
                stack[top] = t
                top += 1
        while top > 0:
            top -= 1
            t = stack[top]
            if _triangle(tri[t], wx[n], wy[n], fx[n], fy[n], r[n], hw[n], reach[n],
                         buf_a, buf_b, best):
                for q in range(nbr_ptr[t], nbr_ptr[t + 1]):
                    nb = nbr_idx[q]
                    if stamp[nb] != mark:
                        stamp[nb] = mark
                        stack[top] = nb
                        top += 1
        for c in range(4):
            out[n, c] = best[c]
    return mark0 + seeds.shape[0]


@njit(cache=True)
def grid_contacts(heights, x0, y0, dx, dy, wx, wy, fx, fy, r, hw, out):
    """Per wheel n: every heightfield triangle under the footprint (same split as the mesh)."""
    ny, nx = heights.shape
    buf_a = np.empty((12, 3))
    buf_b = np.empty((12, 3))
    best = np.empty(4)
    tri = np.empty(9)
    for n in range(wx.shape[0]):
        best[0] = MISS
        best[1] = 0.0
        best[2] = 0.0
        best[3] = 0.0
        ex = abs(r[n] * fx[n]) + abs(hw[n] * fy[n])
        ey = abs(r[n] * fy[n]) + abs(hw[n] * fx[n])
        j0 = max(int(math.floor((wx[n] - ex - x0) / dx)), 0)
        j1 = min(int(math.floor((wx[n] + ex - x0) / dx)), nx - 2)
        i0 = max(int(math.floor((wy[n] - ey - y0) / dy)), 0)
        i1 = min(int(math.floor((wy[n] + ey - y0) / dy)), ny - 2)
        for i in range(i0, i1 + 1):
            ya = y0 + i * dy
            yb = y0 + (i + 1) * dy
            for j in range(j0, j1 + 1):
                xa = x0 + j * dx
                xb = x0 + (j + 1) * dx
                # (00, 10, 11) then (00, 11, 01): the split HeightField.mesh_arrays uses.
                tri[0], tri[1], tri[2] = xa, ya, heights[i, j]
                tri[3], tri[4], tri[5] = xb, ya, heights[i, j + 1]
                tri[6], tri[7], tri[8] = xb, yb, heights[i + 1, j + 1]
                _triangle(tri, wx[n], wy[n], fx[n], fy[n], r[n], hw[n], 0.0, buf_a, buf_b, best)
                tri[3], tri[4], tri[5] = xb, yb, heights[i + 1, j + 1]
                tri[6], tri[7], tri[8] = xa, yb, heights[i + 1, j]
                _triangle(tri, wx[n], wy[n], fx[n], fy[n], r[n], hw[n], 0.0, buf_a, buf_b, best)
        for c in range(4):
            out[n, c] = best[c]
