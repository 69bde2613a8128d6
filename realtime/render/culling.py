"""View-frustum culling and screen-space level-of-detail selection, in NumPy.

Frustum planes come from a world -> clip matrix (column-vector convention,
``p_clip = M @ p``), so the same tests serve the camera (perspective) and the sun's
shadow pass (orthographic). Tests are conservative: a sphere or box that might touch
the frustum counts as visible, so culling never drops something on screen.
"""

from __future__ import annotations

import math

import numpy as np


def frustum_planes(clip_from_world: np.ndarray) -> np.ndarray:
    """(6, 4) planes ``(n, d)`` with ``n . p + d >= 0`` inside (left, right, bottom, top,
    near, far), normalised so that ``n . p + d`` is a distance in world units."""
    m = np.asarray(clip_from_world, float)
    rows = np.stack([m[3] + m[0], m[3] - m[0], m[3] + m[1], m[3] - m[1], m[3] + m[2],
                     m[3] - m[2]])
    norms = np.linalg.norm(rows[:, :3], axis=1, keepdims=True)
    return rows / np.maximum(norms, 1e-30)


def spheres_visible(planes: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(N,) bool: spheres (centres (N, 3), radii (N,)) touching the frustum ``planes``."""
    dist = np.asarray(centres, float) @ planes[:, :3].T + planes[:, 3]  # (N, 6)
    return np.all(dist >= -np.asarray(radii, float)[:, None], axis=1)


def boxes_visible(planes: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(N,) bool: axis-aligned boxes (corners lo, hi (N, 3)) touching the frustum.

    The usual "positive vertex" test: a box is out only when its corner furthest along a
    plane's normal is behind that plane.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    normals = planes[:, :3]
    corner = np.where(normals[None] >= 0, hi[:, None, :], lo[:, None, :])  # (N, 6, 3)
    dist = np.einsum("npk,pk->np", corner, normals) + planes[:, 3]
    return np.all(dist >= 0.0, axis=1)


def pixels_per_metre(distance: np.ndarray, fov_deg: float, height_px: int) -> np.ndarray:
    """Screen pixels one metre spans, facing the camera at ``distance`` (perspective)."""
    focal = height_px / (2.0 * math.tan(math.radians(fov_deg) / 2.0))
    return focal / np.maximum(np.asarray(distance, float), 1e-6)


def select_levels(errors: np.ndarray, pixels_per_m: np.ndarray, tolerance_px: float
                  ) -> np.ndarray:
    """Per object the coarsest level whose geometric error stays under ``tolerance_px``.

    ``errors`` (L,) world-space error of each level, increasing (level 0 exact) or
    (N, L) per object; ``pixels_per_m`` (N,). Returns (N,) int levels in ``0..L-1``.
    """
    err = np.asarray(errors, float)
    ppm = np.asarray(pixels_per_m, float)
    if err.ndim == 1:
        err = np.broadcast_to(err, (len(ppm), len(err)))
    fine_enough = err * ppm[:, None] <= tolerance_px
    fine_enough[:, 0] = True
    # Levels are ordered fine -> coarse: the last acceptable one, stopping at the first miss
    # so a level is never chosen past one that is too coarse.
    return np.cumprod(fine_enough, axis=1).sum(axis=1).astype(np.int64) - 1
