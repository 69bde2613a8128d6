"""Anticipation: the reference the zero rig follows, bent from the intent only as far and
as early as the steering limits force.

Where the intent turns tighter than the rig can steer, a window of its path (six turning
radii either side) is replaced by a path the rig can follow: a lateral offset ``l(s)``
from the intent (Frenet frame, ``l > 0`` left of the direction of travel).

- A turn counts as tight by its *mean* curvature over a turning radius of path, so the
  corners of a squarish turn are cut, not swung round: what the car must make is the
  turn's heading change, over the length it can.
- Where that mean curvature ``k`` is beyond the steering limit ``kappa_max``, the car must
  be out of the turn by ``1 / kappa - 1 / k``, where the concentric arc's curvature
  ``kappa`` keeps a margin below the limit for the feedback: ``MARGIN_GAIN`` times the
  relative excess, at most ``1 - CURVATURE_MARGIN``. So the bend vanishes as the excess
  does: a turn a hair beyond the limit (a fitted drive that was at full lock) is bent by
  millimetres, not by the full margin.
- The offset eases in and out with ``|l''| <= EASE * kappa_max``: the least such function
  above what is needed (an envelope of parabolic bumps with its valleys filled, the least
  concave majorant of ``l - a s^2 / 2``). So the car swings out *before* a hairpin as well
  as after it, and turns in early.

The bent table points get the offset path's position, heading ``psi + atan(l' / (1 - k
l))``, curvature (from the bent polyline), offset and stretch (its length per unit of
intent distance). Where the reference's curvature changes faster per metre than the
steering rate can follow at speed, its top speed is capped (softly: ``RATE_MARGIN``
times the rate, never below ``MIN_TOP_SPEED``) and braked for ahead.

This is a fast, closed-form stand-in for the optimal path (a curvature- and
curvature-rate-bounded least-squares offset, as in Apollo's piecewise-jerk path
optimiser); ``run.py bench limits`` measures how far from the optimum it is. Everything
runs compiled, O(n) per window; outside the windows the reference is the intent exactly.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from realtime.solver.intent import IntentBlock
from realtime.solver.kinematics import NO_LIMIT
from realtime.solver.layout import (
    L_MAX_BRAKE,
    L_MAX_STEER,
    L_MAX_STEER_RATE,
    L_WHEELBASE,
    R_CURVATURE,
    R_DIRECTION,
    R_DISTANCE,
    R_HEADING,
    R_OFFSET,
    R_STRETCH,
    R_TOP_SPEED,
    R_X,
    R_Y,
    REF_ROWS,
)
from realtime.solver.search import bracket

CURVATURE_MARGIN = 0.95  # the reference keeps this fraction of the steering limit
MARGIN_GAIN = 1.0  # margin below the limit per unit of relative excess (up to the above)
RATE_MARGIN = 6.0  # and this multiple of its steering rate (a soft cap)
BRAKE_MARGIN = 0.8  # and brakes for it at this fraction of the braking limit
MIN_TOP_SPEED = 6.0  # m/s: never slower than this for the steering's sake
RATE_BASELINE = 1.5  # m of reference over which its curvature rate is measured
TURN_SPAN = 1.0  # turning radii over which a turn's curvature is averaged
EASE = 0.15  # |l''| <= EASE * kappa_max: how sharply the swing eases in and out
STEP = 0.25  # m: grid spacing of a window (coarser for long windows)
MAX_POINTS = 800


@njit(cache=True, inline="always")
def _bump(height: float, d: float, a: float) -> float:
    """The least offset a path with |l''| <= a needs at distance d from a point where it
    must be ``height`` out: a parabola down from the peak, then one easing onto zero."""
    if height <= 0.0:
        return 0.0
    half = math.sqrt(height / a)
    if d <= half:
        return height - 0.5 * a * d * d
    if d <= 2.0 * half:
        e = 2.0 * half - d
        return 0.5 * a * e * e
    return 0.0


@njit(cache=True)
def envelope(need: np.ndarray, h: float, a: float, out: np.ndarray) -> None:
    """The smallest u >= need (n,) on a grid of spacing h with |u''| <= a, zero where
    nothing needs it: the upper envelope of bumps, its valleys filled so that u'' <= a
    also where two bumps meet (the least concave majorant of u - a s^2 / 2)."""
    n = need.shape[0]
    out[:] = 0.0
    for i in range(n):
        height = need[i]
        if height <= 0.0:
            continue
        reach = int(2.0 * math.sqrt(height / a) / h) + 1
        for j in range(max(0, i - reach), min(n, i + reach + 1)):
            u = _bump(height, abs(j - i) * h, a)
            if u > out[j]:
                out[j] = u
    # Upper hull of w = u - a s^2 / 2 (monotone chain), then back to u.
    hull = np.empty(n, dtype=np.int64)
    w = np.empty(n)
    for i in range(n):
        w[i] = out[i] - 0.5 * a * (i * h) ** 2
    top = 0
    for i in range(n):
        while top >= 2:
            i0, i1 = hull[top - 2], hull[top - 1]
            # drop i1 if it lies on or below the chord i0 -> i
            if (w[i1] - w[i0]) * (i - i0) <= (w[i] - w[i0]) * (i1 - i0):
                top -= 1
            else:
                break
        hull[top] = i
        top += 1
    for q in range(top - 1):
        i0, i1 = hull[q], hull[q + 1]
        for i in range(i0 + 1, i1):
            t = (i - i0) / (i1 - i0)
            out[i] = w[i0] + (w[i1] - w[i0]) * t + 0.5 * a * (i * h) ** 2


@njit(cache=True)
def solve_offset(k: np.ndarray, kmax: float, a: float, h: float, l: np.ndarray) -> None:
    """The offset l (n,) on a grid of spacing h from the intent's geometric curvature k
    (n,): out of every turn tighter than the limit kmax by just enough that a concentric
    arc there keeps a margin below kmax that grows with the excess (``k / (1 - k l)``,
    down to ``CURVATURE_MARGIN * kmax``), eased in and out with |l''| <= a."""
    n = k.shape[0]
    left = np.zeros(n)
    right = np.zeros(n)
    # A turn is as tight as its mean curvature over a stretch of TURN_SPAN / kmax: the
    # corners of a squarish turn are cut rather than swung round (its heading change is
    # what the car must make, over the length it can).
    half = max(1, int(0.5 * TURN_SPAN / (CURVATURE_MARGIN * kmax) / h))
    csum = np.zeros(n + 1)
    for i in range(n):
        csum[i + 1] = csum[i] + k[i]
    for i in range(n):
        lo, hi = max(0, i - half), min(n, i + half + 1)
        mean = (csum[hi] - csum[lo]) / (hi - lo)
        excess = abs(mean) / kmax - 1.0
        if excess <= 0.0:
            continue
        # The concentric arc keeps a margin below the limit for the feedback, growing
        # with the excess: a turn barely beyond the limit is barely bent.
        arc = kmax * max(CURVATURE_MARGIN, 1.0 - MARGIN_GAIN * excess)
        if mean > 0.0:
            right[i] = 1.0 / arc - 1.0 / mean  # a left turn pushes the car right
        else:
            left[i] = 1.0 / arc + 1.0 / mean
    out_left = np.zeros(n)
    out_right = np.zeros(n)
    envelope(left, h, a, out_left)
    envelope(right, h, a, out_right)
    for i in range(n):
        l[i] = out_left[i] - out_right[i]


@njit(cache=True)
def _windows(table: np.ndarray, first: int, last: int, kmax: float, lo: float, hi: float,
             out: np.ndarray) -> int:
    """Stretches [start, end] of the run [lo, hi] (table points first..last) where the
    intent turns tighter than kmax, widened by the room a swing needs (merged where they
    overlap); written to out (W, 2); returns W."""
    margin = 4.0 / (CURVATURE_MARGIN * kmax) / math.sqrt(EASE)
    count = 0
    for p in range(first, last + 1):
        if abs(table[R_CURVATURE, p]) <= kmax:
            continue
        s = table[R_DISTANCE, p]
        a, b = max(lo, s - margin), min(hi, s + margin)
        if count > 0 and a <= out[count - 1, 1]:
            out[count - 1, 1] = max(out[count - 1, 1], b)
        else:
            out[count, 0], out[count, 1] = a, b
            count += 1
    return count


@njit(cache=True, inline="always")
def _pose_at(table: np.ndarray, n: int, s: float) -> tuple:
    dist = table[R_DISTANCE]
    i = bracket(dist, n, s)
    span = dist[i + 1] - dist[i]
    t = min(max((s - dist[i]) / span, 0.0), 1.0) if span > 0 else 0.0
    a, b = table[:, i], table[:, i + 1]
    return (a[R_CURVATURE] + (b[R_CURVATURE] - a[R_CURVATURE]) * t,
            a[R_DIRECTION] if t < 0.5 else b[R_DIRECTION])


@njit(cache=True)
def _bend_window(table: np.ndarray, n: int, a: float, b: float, kmax: float, rate_k: float,
                 brake: float, first: int, last: int, pinned_start: bool,
                 pinned_end: bool) -> None:
    """Offset the table points inside [a, b]; a pinned end (a stop) keeps l = 0 there."""
    length = b - a
    if length <= 4 * STEP:
        return
    m = min(MAX_POINTS, int(length / STEP) + 1)
    h = length / (m - 1)
    k = np.empty(m)
    for i in range(m):
        kap, d = _pose_at(table, n, a + i * h)
        k[i] = kap * d  # geometric curvature along the direction of travel
    l = np.zeros(m)
    solve_offset(k, kmax, EASE * CURVATURE_MARGIN * kmax, h, l)
    # A window that runs into a stop lands on it: ease the offset to zero before it.
    for i in range(m):
        fade = 1.0
        if pinned_start:
            fade = min(fade, _ease((i * h) / max(length * 0.25, 1e-9)))
        if pinned_end:
            fade = min(fade, _ease(((m - 1 - i) * h) / max(length * 0.25, 1e-9)))
        l[i] *= fade
    dist = table[R_DISTANCE]
    for p in range(first, last + 1):
        s = dist[p]
        if s <= a or s >= b:
            continue
        u = (s - a) / h
        i = min(int(u), m - 2)
        t = u - i
        off = l[i] + (l[i + 1] - l[i]) * t
        slope = (l[i + 1] - l[i]) / h
        psi, kap, d = table[R_HEADING, p], table[R_CURVATURE, p], table[R_DIRECTION, p]
        stretch = max(1.0 - kap * d * off, 0.2)
        table[R_X, p] += d * -math.cos(psi) * off  # left of the direction of travel
        table[R_Y, p] += d * -math.sin(psi) * off
        table[R_HEADING, p] = psi + math.atan2(slope, stretch)
        table[R_OFFSET, p] = off
        table[R_STRETCH, p] = math.hypot(stretch, slope)
    # The bent points' curvature from their headings along the bent polyline.
    kap_new = np.zeros(last - first + 1)
    for p in range(first + 1, last):
        if table[R_OFFSET, p - 1] == 0.0 and table[R_OFFSET, p + 1] == 0.0:
            kap_new[p - first] = table[R_CURVATURE, p]
            continue
        ds = math.hypot(table[R_X, p + 1] - table[R_X, p - 1],
                        table[R_Y, p + 1] - table[R_Y, p - 1])
        dpsi = table[R_HEADING, p + 1] - table[R_HEADING, p - 1]
        kap_new[p - first] = dpsi / ds * table[R_DIRECTION, p] if ds > 1e-9 else 0.0
    for p in range(first + 1, last):
        if table[R_OFFSET, p] != 0.0:
            table[R_CURVATURE, p] = kap_new[p - first]
    _top_speed(table, first, last, rate_k, brake)


@njit(cache=True)
def _top_speed(table: np.ndarray, first: int, last: int, rate_k: float, brake: float) -> None:
    """Where the reference's curvature changes faster per metre than the steering rate can
    follow at speed, cap the speed (v |d kappa / ds| <= rate), and brake for it ahead."""
    if rate_k >= NO_LIMIT:
        return
    for p in range(first, last):
        if table[R_OFFSET, p] == 0.0:
            continue
        # The curvature's change over a baseline of RATE_BASELINE metres of reference.
        ds, q = 0.0, p
        while q < last and ds < RATE_BASELINE:
            ds += math.hypot(table[R_X, q + 1] - table[R_X, q], table[R_Y, q + 1] - table[R_Y, q])
            q += 1
        dk = abs(table[R_CURVATURE, q] - table[R_CURVATURE, p])
        if ds > 1e-9 and dk > 1e-12:
            top = max(rate_k * ds / dk, MIN_TOP_SPEED)
            for r in range(p, q + 1):
                table[R_TOP_SPEED, r] = min(table[R_TOP_SPEED, r], top)
    if brake >= NO_LIMIT:
        return
    for p in range(last - 1, first - 1, -1):  # brake ahead of every cap
        ds = math.hypot(table[R_X, p + 1] - table[R_X, p], table[R_Y, p + 1] - table[R_Y, p])
        after = table[R_TOP_SPEED, p + 1]
        if after < NO_LIMIT:
            table[R_TOP_SPEED, p] = min(table[R_TOP_SPEED, p],
                                        math.sqrt(after * after + 2.0 * brake * ds))


@njit(cache=True, inline="always")
def _ease(x: float) -> float:
    """0 at x <= 0, 1 at x >= 1, smooth (zero slope) at both ends."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    return x * x * (3.0 - 2.0 * x)


@njit(cache=True)
def bend_reference(ref: np.ndarray, table_n: np.ndarray, stops: np.ndarray,
                   run_rests: np.ndarray, limits: np.ndarray) -> None:
    """Bend every vehicle's reference (V, REF_ROWS, N) in place, run by run, where the
    intent turns tighter than its steering allows."""
    windows = np.zeros((ref.shape[2], 2))
    n_runs = run_rests.shape[1]
    for v in range(ref.shape[0]):
        table, n, lim = ref[v], table_n[v], limits[v]
        kmax = math.tan(lim[L_MAX_STEER]) / lim[L_WHEELBASE]
        rate_k = lim[L_MAX_STEER_RATE] / lim[L_WHEELBASE] * RATE_MARGIN
        brake = lim[L_MAX_BRAKE] * BRAKE_MARGIN
        dist = table[R_DISTANCE]
        for r in range(n_runs):
            lo, hi = stops[v, r], stops[v, r + 1]
            if hi <= lo:
                continue
            first = bracket(dist, n, lo)
            while first < n - 1 and dist[first] < lo - 1e-9:
                first += 1
            last = first
            while last < n - 1 and dist[last + 1] <= hi + 1e-9:
                last += 1
            count = _windows(table, first, last, kmax, lo, hi, windows)
            for w in range(count):
                a, b = windows[w, 0], windows[w, 1]
                pinned_start = a <= lo + 1e-9 and r > 0
                pinned_end = b >= hi - 1e-9 and run_rests[v, r] > 0
                _bend_window(table, n, a, b, kmax, rate_k, brake, first, last, pinned_start,
                             pinned_end)


def reference_table(block: IntentBlock, limits: np.ndarray, dt: float) -> np.ndarray:
    """(V, REF_ROWS, N): the intent's path table, bent where the limits force it."""
    v, rows, n = block.table.shape
    ref = np.zeros((v, REF_ROWS, n))
    ref[:, :rows] = block.table
    ref[:, R_OFFSET] = 0.0
    ref[:, R_STRETCH] = 1.0
    ref[:, R_TOP_SPEED] = NO_LIMIT
    bend_reference(ref, block.table_count, block.run_start, block.run_rests, limits)
    return ref
