"""Intent path (the Bezier rig): cubic Bezier segments between driver keys.

Between keys i and i+1: P0 = p_i, P1 = p_i + tan_out_i * f_i, P2 = p_{i+1} - tan_in_{i+1} *
f_{i+1}, P3 = p_{i+1}, with f the key's forward unit vector, negated when the segment is
driven in reverse. Handles lie on the keys' forward axes, so the path is G1 at keys.
Automatic handles are a third of the chord. Arc-length tables (chord sums over
``TABLE_SAMPLES`` points per segment) map distance along a segment to its parameter.

These are numba kernels on one vehicle's arrays; :mod:`realtime.solver.intent` runs them
for every vehicle in one call.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from realtime.solver.layout import K_HEADING, K_REVERSE, K_TAN_IN, K_TAN_OUT, K_X, K_Y
from realtime.solver.search import bracket

TABLE_SAMPLES = 65  # per segment, uniform in the Bezier parameter


def forward(psi: np.ndarray) -> np.ndarray:
    """Unit forward vectors (..., 2) for headings psi: psi = 0 faces +Y, CCW positive."""
    return np.stack([-np.sin(psi), np.cos(psi)], axis=-1)


@njit(cache=True)
def build_segments(keys: np.ndarray, count: int, control: np.ndarray, direction: np.ndarray,
                   length: np.ndarray, table_s: np.ndarray, first: int = 0) -> None:
    """Control points (S, 4, 2), directions (S,), lengths (S,) and arc-length tables
    (S, TABLE_SAMPLES) for ``count`` keys; S = count - 1. Holds (equal positions) get
    zero-length segments and are driven in the gear of the segment before them.
    Segments before ``first`` are kept as an earlier call built them (a key appended)."""
    n = TABLE_SAMPLES
    for i in range(first, count - 1):
        a, b = keys[i], keys[i + 1]
        d = -1.0 if b[K_REVERSE] > 0.5 else 1.0
        dx, dy = b[K_X] - a[K_X], b[K_Y] - a[K_Y]
        chord = math.hypot(dx, dy)
        hold = chord <= 1e-9
        out_len = chord / 3.0 if math.isnan(a[K_TAN_OUT]) else a[K_TAN_OUT]
        in_len = chord / 3.0 if math.isnan(b[K_TAN_IN]) else b[K_TAN_IN]
        if hold:
            out_len = in_len = 0.0
        control[i, 0, 0], control[i, 0, 1] = a[K_X], a[K_Y]
        control[i, 1, 0] = a[K_X] - math.sin(a[K_HEADING]) * out_len * d
        control[i, 1, 1] = a[K_Y] + math.cos(a[K_HEADING]) * out_len * d
        control[i, 2, 0] = b[K_X] + math.sin(b[K_HEADING]) * in_len * d
        control[i, 2, 1] = b[K_Y] - math.cos(b[K_HEADING]) * in_len * d
        control[i, 3, 0], control[i, 3, 1] = b[K_X], b[K_Y]
        direction[i] = d
        total = 0.0
        px, py = a[K_X], a[K_Y]
        table_s[i, 0] = 0.0
        for j in range(1, n):
            x, y, _, _, _, _ = evaluate(control[i], j / (n - 1))
            total += math.hypot(x - px, y - py)
            table_s[i, j] = total
            px, py = x, y
        length[i] = 0.0 if hold else total
    # A hold keeps the gear of the segment before it (or after it, at the start), so
    # stopping and moving off again is never taken for a change of direction.
    first_moving = -1
    for i in range(count - 1):
        if length[i] > 0:
            first_moving = i
            break
    last = direction[first_moving] if first_moving >= 0 else 1.0
    for i in range(count - 1):
        if length[i] > 0:
            last = direction[i]
        else:
            direction[i] = last


@njit(cache=True, inline="always")
def evaluate(c: np.ndarray, u: float) -> tuple:
    """Position, first and second derivative of the Bezier with control points c (4, 2)."""
    w = 1.0 - u
    b0, b1, b2, b3 = w * w * w, 3.0 * w * w * u, 3.0 * w * u * u, u * u * u
    x = b0 * c[0, 0] + b1 * c[1, 0] + b2 * c[2, 0] + b3 * c[3, 0]
    y = b0 * c[0, 1] + b1 * c[1, 1] + b2 * c[2, 1] + b3 * c[3, 1]
    d0, d1, d2 = 3.0 * w * w, 6.0 * w * u, 3.0 * u * u
    dx = d0 * (c[1, 0] - c[0, 0]) + d1 * (c[2, 0] - c[1, 0]) + d2 * (c[3, 0] - c[2, 0])
    dy = d0 * (c[1, 1] - c[0, 1]) + d1 * (c[2, 1] - c[1, 1]) + d2 * (c[3, 1] - c[2, 1])
    ddx = 6.0 * (w * (c[2, 0] - 2.0 * c[1, 0] + c[0, 0]) + u * (c[3, 0] - 2.0 * c[2, 0] + c[1, 0]))
    ddy = 6.0 * (w * (c[2, 1] - 2.0 * c[1, 1] + c[0, 1]) + u * (c[3, 1] - 2.0 * c[2, 1] + c[1, 1]))
    return x, y, dx, dy, ddx, ddy


@njit(cache=True, inline="always")
def param_at(table: np.ndarray, local_s: float) -> float:
    """Bezier parameter for a distance along one segment, from its arc-length table."""
    n = table.shape[0]
    if local_s <= 0.0:
        return 0.0
    if local_s >= table[n - 1]:
        return 1.0
    lo = bracket(table, n, local_s)
    span = table[lo + 1] - table[lo]
    frac = (local_s - table[lo]) / span if span > 0 else 0.0
    return (lo + frac) / (n - 1)


@njit(cache=True, inline="always")
def pose_on_segment(control: np.ndarray, direction: float, hold: bool, key_heading: float,
                    u: float) -> tuple:
    """Position, vehicle heading and vehicle curvature at parameter u of a segment.

    The heading is the way the vehicle faces (the tangent, turned by pi in reverse); the
    vehicle curvature is d(heading)/d(signed distance), the bicycle model's kappa. A hold
    stands at its key with the key's heading.
    """
    x, y, dx, dy, ddx, ddy = evaluate(control, u)
    if hold:
        return x, y, key_heading, 0.0
    heading = math.atan2(-dx, dy)
    if direction < 0:
        heading += math.pi
    speed2 = dx * dx + dy * dy
    curvature = 0.0
    if speed2 > 1e-18:
        curvature = (dx * ddy - dy * ddx) / (speed2 * math.sqrt(speed2)) * direction
    return x, y, heading, curvature
