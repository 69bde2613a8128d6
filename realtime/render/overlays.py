"""Overlay geometry (NumPy only): intent and feasible paths, key gizmos, limit bites.

Each builder returns ``(points (S, 2, 3), colors (S, 2, 4))`` segment arrays for a
:class:`realtime.render.meshes.LineBatch`. Paths come straight from the solver's Motion
(``intent_xy``, ``zero_xy``, ``limit_flags``); gizmos from the driver keys. Heights are
the ground under the vehicle (from the Motion's contacts), lifted a little.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from realtime.model.take import DriverKey
from realtime.solver.motion import Motion

INTENT_COLOR = (0.25, 0.65, 1.00, 0.60)
FEASIBLE_COLOR = (1.00, 0.84, 0.30, 0.95)
LIMIT_COLOR = (1.00, 0.22, 0.12, 1.00)
KEY_COLOR = (0.97, 0.97, 0.97, 1.00)
HANDLE_COLOR = (0.80, 0.62, 1.00, 1.00)
LIFT = 0.06
Segments = tuple[np.ndarray, np.ndarray]


def ground_z(motion: Motion) -> np.ndarray:
    """(F,) ground height under the rear axle centre, from the wheel contacts."""
    return motion.contact[:, 2:4, 2].mean(axis=1)


def _polyline(xyz: np.ndarray, colors: np.ndarray) -> Segments:
    pts = np.stack([xyz[:-1], xyz[1:]], axis=1)
    cols = np.stack([colors[:-1], colors[1:]], axis=1)
    return pts, cols


def path_segments(motion: Motion, alpha: float = 1.0) -> tuple[Segments, Segments]:
    """Intent path (blue) and feasible path (amber, red where a limit binds), separately."""
    z = ground_z(motion) + LIFT
    intent = np.c_[motion.intent_xy, z + 0.01]
    feasible = np.c_[motion.zero_xy, z + 0.02]
    f = len(z)
    intent_col = np.tile(np.array(INTENT_COLOR) * [1, 1, 1, alpha], (f, 1))
    bite = (np.asarray(motion.limit_flags) != 0)[:, None]
    feasible_col = np.where(bite, LIMIT_COLOR, FEASIBLE_COLOR) * [1, 1, 1, alpha]
    return _polyline(intent, intent_col), _polyline(feasible, feasible_col)


def handle_points(keys: Sequence[DriverKey]) -> tuple[np.ndarray, np.ndarray]:
    """(K, 2) in-handle and out-handle ends of each key (DESIGN step 1, the Bezier controls).

    Handles lie on the key's forward axis, negated for a reverse segment; an automatic
    handle is a third of the chord; a hold (same position) has none. A key without a
    handle on one side (first/last key) gets its own position.
    """
    p = np.array([[k.x, k.y] for k in keys], dtype=float)
    fwd = np.array([[-math.sin(k.heading), math.cos(k.heading)] for k in keys])
    h_in, h_out = p.copy(), p.copy()
    for i in range(len(keys) - 1):
        chord = float(np.linalg.norm(p[i + 1] - p[i]))
        if chord <= 1e-9:
            continue
        sign = -1.0 if keys[i + 1].reverse else 1.0
        out_len = keys[i].tan_out if keys[i].tan_out is not None else chord / 3
        in_len = keys[i + 1].tan_in if keys[i + 1].tan_in is not None else chord / 3
        h_out[i] = p[i] + sign * out_len * fwd[i]
        h_in[i + 1] = p[i + 1] - sign * in_len * fwd[i + 1]
    return h_in, h_out


def key_gizmos(keys: Sequence[DriverKey], motion: Motion, color: Sequence[float] = KEY_COLOR,
               ring_radius: float = 0.7, arrow: float = 2.2) -> Segments:
    """Per key: a ring at its position, a heading arrow, and its two tangent handles."""
    if not keys:
        return np.zeros((0, 2, 3)), np.zeros((0, 2, 4))
    z_ground = ground_z(motion)
    frames = np.clip(np.round(np.array([k.t for k in keys]) * motion.fps).astype(int), 0,
                     len(z_ground) - 1)
    z = z_ground[frames] + LIFT + 0.03
    p = np.array([[k.x, k.y] for k in keys], dtype=float)
    psi = np.array([k.heading for k in keys])
    fwd = np.stack([-np.sin(psi), np.cos(psi)], axis=1)
    right = np.stack([fwd[:, 1], -fwd[:, 0]], axis=1)
    segs: list[np.ndarray] = []
    cols: list[np.ndarray] = []

    def add(a_xy: np.ndarray, b_xy: np.ndarray, rgba: Sequence[float],
            zz: np.ndarray = z) -> None:
        a = np.c_[a_xy, zz]
        b = np.c_[b_xy, zz]
        segs.append(np.stack([a, b], axis=1))
        cols.append(np.broadcast_to(np.asarray(rgba, float), (len(a), 2, 4)))

    ring = np.linspace(0, 2 * math.pi, 25)
    for j in range(24):
        a = p + ring_radius * np.array([math.cos(ring[j]), math.sin(ring[j])])
        b = p + ring_radius * np.array([math.cos(ring[j + 1]), math.sin(ring[j + 1])])
        add(a, b, color)
    tip = p + fwd * arrow
    add(p + fwd * ring_radius, tip, color)
    add(tip, tip - fwd * 0.6 + right * 0.35, color)
    add(tip, tip - fwd * 0.6 - right * 0.35, color)
    h_in, h_out = handle_points(keys)
    for h in (h_in, h_out):
        moved = np.linalg.norm(h - p, axis=1) > 1e-6
        if not moved.any():
            continue
        zm = z[moved]
        add(p[moved], h[moved], HANDLE_COLOR, zm)
        d = 0.28
        hm = h[moved]
        for (ax, ay), (bx, by) in (((d, 0), (0, d)), ((0, d), (-d, 0)), ((-d, 0), (0, -d)),
                                   ((0, -d), (d, 0))):
            add(hm + [ax, ay], hm + [bx, by], HANDLE_COLOR, zm)
    return np.concatenate(segs), np.concatenate(cols)


def merge(parts: Sequence[Segments]) -> Segments:
    parts = [p for p in parts if len(p[0])]
    if not parts:
        return np.zeros((0, 2, 3)), np.zeros((0, 2, 4))
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
