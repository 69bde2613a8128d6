"""Camera views: look-at and perspective matrices (pyrr), projection to pixels, framing.

Matrices here are NumPy (4, 4) in the column-vector convention the Motion arrays use
(``p_clip = M @ p``); :func:`gl_matrix` turns one into the bytes a GLSL ``mat4`` reads.
The framing helpers build stateless views (overview, top-down, follow) used by headless
renders; the interactive, sprung cameras live in ``realtime.app.cameras``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pyrr

UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class View:
    """A perspective camera: eye and target in world space (Z up)."""

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    fov_deg: float = 50.0
    near: float = 0.1
    far: float = 4000.0
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def view_matrix(self) -> np.ndarray:
        eye = tuple(float(v) for v in self.eye)
        forward = tuple(float(t) - e for t, e in zip(self.target, eye, strict=True))
        up = tuple(float(v) for v in self.up)
        if _norm(_cross(forward, up)) < 1e-9 * max(_norm(forward), 1e-9):
            up = (0.0, 1.0, 0.0)  # looking straight down: screen up is world +Y
        return look_at(eye, forward, up)

    def projection(self, aspect: float) -> np.ndarray:
        return pyrr.matrix44.create_perspective_projection(
            self.fov_deg, aspect, self.near, self.far, dtype=float
        ).T

    def view_proj(self, aspect: float) -> np.ndarray:
        return self.projection(aspect) @ self.view_matrix()

    def project(self, points: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (N, 2) (x right, y down from the top row) and NDC depth (N,)."""
        pts = np.atleast_2d(np.asarray(points, float))
        clip = np.c_[pts, np.ones(len(pts))] @ self.view_proj(width / height).T
        ndc = clip[:, :3] / clip[:, 3:4]
        px = (ndc[:, 0] * 0.5 + 0.5) * width
        py = (1.0 - (ndc[:, 1] * 0.5 + 0.5)) * height
        return np.stack([px, py], axis=1), ndc[:, 2]


def _cross(a: tuple, b: tuple) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _norm(a: tuple) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def _unit(a: tuple) -> tuple[float, float, float]:
    n = _norm(a)
    return (a[0] / n, a[1] / n, a[2] / n)


def look_at(eye: tuple, forward: tuple, up: tuple) -> np.ndarray:
    """World -> view matrix (column vectors) of a camera at ``eye`` looking along
    ``forward``: pyrr's ``create_look_at`` (transposed), in plain floats, since a frame
    asks for it every time and NumPy's calls on 3-vectors cost more than the arithmetic."""
    f = _unit(forward)
    side = _unit(_cross(f, up))
    u = _unit(_cross(side, f))
    dot = lambda a, b: a[0] * b[0] + a[1] * b[1] + a[2] * b[2]  # noqa: E731
    return np.array(((side[0], side[1], side[2], -dot(side, eye)),
                     (u[0], u[1], u[2], -dot(u, eye)),
                     (-f[0], -f[1], -f[2], dot(f, eye)),
                     (0.0, 0.0, 0.0, 1.0)))


def gl_matrix(m: np.ndarray) -> bytes:
    """Bytes of a column-vector (4, 4) matrix (or (..., 4, 4) stack) as GLSL mat4s."""
    return np.ascontiguousarray(np.swapaxes(m, -1, -2), dtype="f4").tobytes()


def overview_view(points: np.ndarray, fov_deg: float = 45.0, aspect: float = 16 / 9,
                  azimuth_deg: float = -35.0, elevation_deg: float = 38.0) -> View:
    """A three-quarter view that frames every point (N, 3), e.g. all vehicle paths."""
    pts = np.asarray(points, float).reshape(-1, 3)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    center = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 4.0)
    half = math.radians(fov_deg) / 2
    half_h = math.atan(math.tan(half) * min(aspect, 1.0))
    distance = radius / math.sin(min(half, half_h)) * 0.9
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    # Azimuth 0 looks along +Y (from the south); negative swings the eye to the east.
    offset = distance * np.array([-math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el),
                                  math.sin(el)])
    return View(tuple(center + offset), tuple(center), fov_deg=fov_deg,
                near=max(distance / 500, 0.05), far=distance * 20 + 500)


def top_view(points: np.ndarray, fov_deg: float = 40.0, aspect: float = 16 / 9) -> View:
    """Straight down over the points (N, 3), screen up = world +Y."""
    pts = np.asarray(points, float).reshape(-1, 3)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    center = (lo + hi) / 2
    half_extent = max((hi[0] - lo[0]) / 2 / max(aspect, 1e-6), (hi[1] - lo[1]) / 2, 4.0) * 1.1
    height = half_extent / math.tan(math.radians(fov_deg) / 2)
    eye = (center[0], center[1], hi[2] + height)
    return View(eye, tuple(center), fov_deg=fov_deg, near=max(height / 500, 0.05),
                far=height * 4 + 500, up=(0.0, 1.0, 0.0))


def follow_view(chassis: np.ndarray, distance: float = 9.0, height: float = 3.2,
                look_ahead: float = 3.0, fov_deg: float = 50.0) -> View:
    """A rigid camera behind a vehicle's (4, 4) transform, level with the horizon."""
    pos = chassis[:3, 3]
    forward = chassis[:3, 1].copy()
    forward[2] = 0.0
    norm = np.linalg.norm(forward)
    forward = forward / norm if norm > 1e-9 else np.array([0.0, 1.0, 0.0])
    eye = pos - forward * distance + UP * height
    target = pos + forward * look_ahead + UP * 0.8
    return View(tuple(eye), tuple(target), fov_deg=fov_deg, near=0.1, far=3000.0)
