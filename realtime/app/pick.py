"""Picking in the viewport: camera rays, key gizmos and handles on screen, vehicles, ground.

Pure geometry on a :class:`realtime.render.camera.View` (no GL): a pixel gives a ray
from the eye; a key is hit when its gizmo centre projects within a few pixels of the
click; a vehicle when the ray crosses its box; the ground where the ray meets the
terrain (Embree) or, over flat ground, the plane at the given height.
Pixels are window pixels, x right, y down from the top, as glfw reports the cursor.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from realtime.model.motion import Motion
from realtime.model.take import DriverKey
from realtime.render.camera import View
from realtime.render.overlays import LIFT, ground_z, handle_points

PICK_PX = 12.0  # a key or handle within this many pixels of the click is hit


def ray(view: View, x: float, y: float, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Eye-space ray through window pixel (x, y): origin (3,), unit direction (3,)."""
    inverse = np.linalg.inv(view.view_proj(width / height))
    ndc_x, ndc_y = 2.0 * x / width - 1.0, 1.0 - 2.0 * y / height
    near = inverse @ np.array([ndc_x, ndc_y, -1.0, 1.0])
    far = inverse @ np.array([ndc_x, ndc_y, 1.0, 1.0])
    a, b = near[:3] / near[3], far[:3] / far[3]
    d = b - a
    return a, d / np.linalg.norm(d)


def screen_points(view: View, points: np.ndarray, width: int, height: int) -> np.ndarray:
    """(N, 2) window pixels of world points; NaN for points behind the eye or off depth."""
    pts = np.atleast_2d(np.asarray(points, float))
    if len(pts) == 0:
        return np.zeros((0, 2))
    clip = np.c_[pts, np.ones(len(pts))] @ view.view_proj(width / height).T
    w = clip[:, 3]
    ok = w > 1e-9
    ndc = clip[:, :3] / np.where(ok, w, 1.0)[:, None]
    ok &= np.abs(ndc[:, 2]) <= 1.0
    px = (ndc[:, 0] * 0.5 + 0.5) * width
    py = (1.0 - (ndc[:, 1] * 0.5 + 0.5)) * height
    out = np.stack([px, py], axis=1)
    out[~ok] = np.nan
    return out


def nearest(pixels: np.ndarray, x: float, y: float, radius: float = PICK_PX) -> int | None:
    """Index of the pixel nearest (x, y) within ``radius``, or ``None``."""
    if len(pixels) == 0:
        return None
    d = np.hypot(pixels[:, 0] - x, pixels[:, 1] - y)
    d = np.where(np.isnan(d), np.inf, d)
    i = int(np.argmin(d))
    return i if d[i] <= radius else None


def key_heights(keys: Sequence[DriverKey], motion: Motion) -> np.ndarray:
    """(K,) the height the key gizmos are drawn at (the ground under the key's frame)."""
    z = ground_z(motion)
    frames = np.clip(np.round(np.array([k.t for k in keys]) * motion.fps).astype(int), 0,
                     len(z) - 1)
    return z[frames] + LIFT + 0.03


def key_points(keys: Sequence[DriverKey], motion: Motion) -> np.ndarray:
    """(K, 3) key gizmo centres in the world, where ``overlays.key_gizmos`` draws them."""
    if not keys:
        return np.zeros((0, 3))
    return np.c_[np.array([[k.x, k.y] for k in keys], float), key_heights(keys, motion)]


def handle_world(keys: Sequence[DriverKey], motion: Motion) -> tuple[np.ndarray, np.ndarray]:
    """(K, 3) in- and out-handle ends (a key's own centre where it has no handle)."""
    h_in, h_out = handle_points(keys)
    z = key_heights(keys, motion)
    return np.c_[h_in, z], np.c_[h_out, z]


def ground_point(origin: np.ndarray, direction: np.ndarray, terrain: object | None,
                 plane_z: float = 0.0) -> np.ndarray | None:
    """Where the ray meets the ground: the terrain's first hit, else the plane z = plane_z."""
    if terrain is not None:
        hits = terrain.cast(origin[None], direction[None])  # type: ignore[attr-defined]
        t = float(hits.t[0])
        if math.isfinite(t):
            return origin + t * direction
    return plane_point(origin, direction, plane_z)


def plane_point(origin: np.ndarray, direction: np.ndarray, z: float) -> np.ndarray | None:
    """Where the ray crosses the horizontal plane at height ``z`` (in front of the eye)."""
    if abs(direction[2]) < 1e-9:
        return None
    t = (z - origin[2]) / direction[2]
    return origin + t * direction if t > 0 else None


def pick_box(origin: np.ndarray, direction: np.ndarray, transforms: np.ndarray,
             low: np.ndarray, high: np.ndarray) -> int | None:
    """The nearest of V oriented boxes the ray crosses, or ``None``.

    ``transforms`` (V, 4, 4) box frames in the world; ``low``/``high`` (V, 3) the box
    corners in each frame (a vehicle: its wheels and body in the vehicle frame).
    """
    best, best_t = None, math.inf
    for i, m in enumerate(transforms):
        r, p = m[:3, :3], m[:3, 3]
        o = r.T @ (origin - p)
        d = r.T @ direction
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (low[i] - o) / d, (high[i] - o) / d
        t1 = np.where(np.isnan(t1), -np.inf, t1)
        t2 = np.where(np.isnan(t2), np.inf, t2)
        near, far = np.minimum(t1, t2).max(), np.maximum(t1, t2).min()
        if near <= far and far > 0 and near < best_t:
            best, best_t = i, max(near, 0.0)
    return best


def in_rect(pixels: np.ndarray, a: tuple[float, float], b: tuple[float, float]) -> np.ndarray:
    """Which pixels lie in the screen rectangle with corners a and b."""
    x0, x1 = sorted((a[0], b[0]))
    y0, y1 = sorted((a[1], b[1]))
    with np.errstate(invalid="ignore"):
        return ((pixels[:, 0] >= x0) & (pixels[:, 0] <= x1) & (pixels[:, 1] >= y0)
                & (pixels[:, 1] <= y1))


def bezier_samples(keys: Sequence[DriverKey], count: int = 24
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points along each segment's Bezier: xy (S, count, 2), segment index (S,), u (count,)."""
    if len(keys) < 2:
        return np.zeros((0, count, 2)), np.zeros(0, int), np.linspace(0, 1, count)
    h_in, h_out = handle_points(keys)
    p = np.array([[k.x, k.y] for k in keys], float)
    u = np.linspace(0.0, 1.0, count)[:, None]
    b = [((1 - u) ** 3) * p[i] + 3 * (1 - u) ** 2 * u * h_out[i]
         + 3 * (1 - u) * u ** 2 * h_in[i + 1] + u ** 3 * p[i + 1] for i in range(len(keys) - 1)]
    return np.stack(b), np.arange(len(keys) - 1), u[:, 0]
