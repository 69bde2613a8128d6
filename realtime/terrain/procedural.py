"""Procedural heightfield terrains for the shipped scenes, tests and benchmarks.

- :func:`rolling_hills`: smooth hills from a few random plane waves (deterministic seed).
- :func:`with_roads`: flatten a road strip along polylines (the paths the take drives):
  its surface a heavily smoothed copy of the hills (gentle grades and camber), blended into
  the hills over a shoulder.
- :func:`rough_course`: a test course along +Y: small bumps, a kerb, a ramp and a hill
  with slopes up to 30 degrees.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter
from scipy.spatial import cKDTree

from realtime.terrain.heightfield import HeightField


def grid(extent: tuple[float, float, float, float], spacing: float
         ) -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
    """World x, y of every node of a grid covering xmin, ymin, xmax, ymax."""
    x0, y0, x1, y1 = extent
    nx = int(round((x1 - x0) / spacing)) + 1
    ny = int(round((y1 - y0) / spacing)) + 1
    gx, gy = np.meshgrid(x0 + np.arange(nx) * spacing, y0 + np.arange(ny) * spacing)
    return gx, gy, (x0, y0)


def rolling_hills(extent: tuple[float, float, float, float], spacing: float, *,
                  amplitude: float = 6.0, wavelength: float = 120.0, seed: int = 7) -> HeightField:
    """Smooth hills: six plane waves, wavelengths around ``wavelength`` (m)."""
    gx, gy, origin = grid(extent, spacing)
    rng = np.random.default_rng(seed)
    h = np.zeros_like(gx)
    weights = rng.uniform(0.5, 1.0, 6)
    weights *= amplitude / weights.sum()
    for w in weights:
        angle = rng.uniform(0, np.pi)
        k = 2 * np.pi / (wavelength * rng.uniform(0.6, 1.5))
        phase = rng.uniform(0, 2 * np.pi)
        h += w * np.sin(k * (gx * np.cos(angle) + gy * np.sin(angle)) + phase)
    return HeightField(h, origin, (spacing, spacing))


def with_roads(field: HeightField, paths: list[np.ndarray], *, half_width: float = 4.5,
               shoulder: float = 6.0, smoothing: float = 25.0) -> HeightField:
    """Flatten a road of ``half_width`` along each (K, 2) polyline of ``paths``.

    The road surface is the hills blurred over ``smoothing`` metres (one surface for all
    roads, so crossings agree); it blends back into the hills over ``shoulder`` metres.
    The field's ``road`` cover is 0.5 on the road's edge, ramping from 1 to 0 over the 3 m
    across it (a ramp several grid steps wide keeps the painted edge smooth between them).
    """
    points = np.concatenate([_densify(p, 0.5) for p in paths])
    ny, nx = field.shape
    gx = field.origin[0] + np.arange(nx) * field.spacing[0]
    gy = field.origin[1] + np.arange(ny) * field.spacing[1]
    mx, my = np.meshgrid(gx, gy)
    dist, _ = cKDTree(points).query(np.stack([mx.ravel(), my.ravel()], axis=1))
    dist = dist.reshape(field.shape)
    road = gaussian_filter(field.heights, smoothing / field.spacing[0], mode="nearest")
    t = np.clip((dist - half_width) / shoulder, 0.0, 1.0)
    blend = t * t * (3 - 2 * t)
    cover = np.clip(0.5 + (half_width - dist) / 3.0, 0.0, 1.0)
    return HeightField(road + blend * (field.heights - road), field.origin, field.spacing, cover)


def _densify(path: np.ndarray, step: float) -> np.ndarray:
    path = np.asarray(path, dtype=float)
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return path[:1]
    q = np.arange(0.0, s[-1] + step, step)
    return np.stack([np.interp(q, s, path[:, 0]), np.interp(q, s, path[:, 1])], axis=1)


def rough_course(spacing: float = 0.1, seed: int = 3) -> HeightField:
    """The rough scene's course, 24 m wide (x in [-12, 12]) from y = -10 to 90.

    y 10..22 bumps (4-8 cm, 12-25 cm radius: smaller than a wheel); y 28..36 a raised
    slab with a 12 cm kerb at each end; y 44..54 a ramp 0.8 m high on the left half;
    around (6, 72) a hill whose steepest slope is 30 degrees; gentle undulation elsewhere.
    """
    gx, gy, origin = grid((-12.0, -10.0, 12.0, 90.0), spacing)
    rng = np.random.default_rng(seed)
    h = 0.15 * np.sin(gx / 7.0) * np.sin(gy / 9.0)
    # Bumps: cosine caps, each smaller than a wheel.
    for _ in range(60):
        cx, cy = rng.uniform(-9, 9), rng.uniform(10, 22)
        radius, height = rng.uniform(0.12, 0.25), rng.uniform(0.04, 0.08)
        d = np.hypot(gx - cx, gy - cy) / radius
        h += np.where(d < 1, height * 0.5 * (1 + np.cos(np.pi * np.minimum(d, 1))), 0.0)
    # Kerbs: a slab 12 cm proud, sharp edges at y = 28 and y = 36 (one grid cell).
    h += np.where((gy >= 28.0) & (gy < 36.0), 0.12, 0.0)
    # Ramp on the left half: up 4 m, flat 2 m, down 4 m; sloped sides 1.5 m wide.
    along = np.clip(np.minimum((gy - 44.0) / 4.0, (54.0 - gy) / 4.0), 0.0, 1.0)
    side = np.clip(np.minimum((gx + 10.0) / 1.5, (-1.0 - gx) / 1.5), 0.0, 1.0)
    h += 0.8 * along * side
    # Hill: a Gaussian whose steepest slope is exactly 30 degrees.
    sigma = 6.0
    amp = np.tan(np.radians(30.0)) * sigma / np.exp(-0.5)
    h += amp * np.exp(-((gx - 6.0) ** 2 + (gy - 72.0) ** 2) / (2 * sigma**2))
    return HeightField(h, origin, (spacing, spacing))
