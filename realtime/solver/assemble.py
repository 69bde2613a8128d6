"""Assemble the per-frame world transforms of chassis, body and wheels, and wheel spin.

One compiled pass over (V, F) frames; it builds 4x4 matrices directly instead of
multiplying batches of small matrices, which NumPy does slowly.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _matmul3(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    for i in range(3):
        for j in range(3):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]


@njit(cache=True)
def assemble(rotation: np.ndarray, position: np.ndarray, angles: np.ndarray,
             pivot: np.ndarray, wheel_steer: np.ndarray, wheel_center: np.ndarray,
             radius: np.ndarray) -> tuple:
    """Chassis (V, F, 4, 4), body (V, F, 4, 4), wheels (V, F, 4, 4, 4), spin (V, F, 4).

    ``rotation`` (V, F, 3, 3) and ``position`` (V, F, 3) place the chassis; ``angles``
    (V, F, 3) are the body's secondary pitch, roll, yaw about ``pivot`` (V, 3) in the
    vehicle frame, applied as Rz(yaw) Rx(pitch) Ry(roll). Wheel w is steered by
    ``wheel_steer`` about the chassis up axis at ``wheel_center`` (V, F, 4, 3, world) and
    spun by its rolling distance along its own heading over its radius (V, 4): a
    right-handed rotation of -spin about its +X axle, so the wheel rolls forward.
    """
    n_v, n_f = rotation.shape[:2]
    chassis = np.empty((n_v, n_f, 4, 4))
    body = np.empty((n_v, n_f, 4, 4))
    wheels = np.empty((n_v, n_f, 4, 4, 4))
    spin = np.empty((n_v, n_f, 4))
    sec = np.empty((3, 3))
    tmp = np.empty((3, 3))
    steered = np.empty((3, 3))
    prev_dir = np.empty((4, 3))
    for v in range(n_v):
        px, py, pz = pivot[v, 0], pivot[v, 1], pivot[v, 2]
        for f in range(n_f):
            r = rotation[v, f]
            c = chassis[v, f]
            for i in range(3):
                for j in range(3):
                    c[i, j] = r[i, j]
                c[i, 3] = position[v, f, i]
            c[3, 0], c[3, 1], c[3, 2], c[3, 3] = 0.0, 0.0, 0.0, 1.0
            # secondary: S = Rz(yaw) Rx(pitch) Ry(roll), about the pivot
            p, q, y = angles[v, f, 0], angles[v, f, 1], angles[v, f, 2]
            cp, sp, cq, sq, cy, sy = (math.cos(p), math.sin(p), math.cos(q), math.sin(q),
                                      math.cos(y), math.sin(y))
            sec[0, 0] = cy * cq - sy * sp * sq
            sec[0, 1] = -sy * cp
            sec[0, 2] = cy * sq + sy * sp * cq
            sec[1, 0] = sy * cq + cy * sp * sq
            sec[1, 1] = cy * cp
            sec[1, 2] = sy * sq - cy * sp * cq
            sec[2, 0] = -cp * sq
            sec[2, 1] = sp
            sec[2, 2] = cp * cq
            b = body[v, f]
            _matmul3(r, sec, tmp)
            for i in range(3):
                for j in range(3):
                    b[i, j] = tmp[i, j]
            # translation: position + R @ (pivot - S pivot)
            ox = px - (sec[0, 0] * px + sec[0, 1] * py + sec[0, 2] * pz)
            oy = py - (sec[1, 0] * px + sec[1, 1] * py + sec[1, 2] * pz)
            oz = pz - (sec[2, 0] * px + sec[2, 1] * py + sec[2, 2] * pz)
            for i in range(3):
                b[i, 3] = position[v, f, i] + r[i, 0] * ox + r[i, 1] * oy + r[i, 2] * oz
            b[3, 0], b[3, 1], b[3, 2], b[3, 3] = 0.0, 0.0, 0.0, 1.0
            for w in range(4):
                d = wheel_steer[v, f, w]
                cd, sd = (1.0, 0.0) if d == 0.0 else (math.cos(d), math.sin(d))
                # steered = R Rz(d): its columns are the axle, the rolling direction, up
                for i in range(3):
                    steered[i, 0] = cd * r[i, 0] + sd * r[i, 1]
                    steered[i, 1] = cd * r[i, 1] - sd * r[i, 0]
                    steered[i, 2] = r[i, 2]
                hx, hy, hz = steered[0, 1], steered[1, 1], steered[2, 1]
                if f == 0:
                    spin[v, f, w] = 0.0
                else:
                    sx = wheel_center[v, f, w, 0] - wheel_center[v, f - 1, w, 0]
                    sy_ = wheel_center[v, f, w, 1] - wheel_center[v, f - 1, w, 1]
                    sz = wheel_center[v, f, w, 2] - wheel_center[v, f - 1, w, 2]
                    rolled = 0.5 * (sx * (hx + prev_dir[w, 0]) + sy_ * (hy + prev_dir[w, 1])
                                    + sz * (hz + prev_dir[w, 2]))
                    spin[v, f, w] = spin[v, f - 1, w] + rolled / radius[v, w]
                prev_dir[w, 0], prev_dir[w, 1], prev_dir[w, 2] = hx, hy, hz
                # wheel = steered Rx(-spin)
                a = -spin[v, f, w]
                ca, sa = math.cos(a), math.sin(a)
                m = wheels[v, f, w]
                for i in range(3):
                    m[i, 0] = steered[i, 0]
                    m[i, 1] = ca * steered[i, 1] + sa * steered[i, 2]
                    m[i, 2] = ca * steered[i, 2] - sa * steered[i, 1]
                    m[i, 3] = wheel_center[v, f, w, i]
                m[3, 0], m[3, 1], m[3, 2], m[3, 3] = 0.0, 0.0, 0.0, 1.0
    return chassis, body, wheels, spin
