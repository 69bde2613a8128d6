"""Independent check of wheel contact: how far the terrain pokes into (or falls away from)
each wheel, by sampling the terrain densely under the wheel's circle.

Used by tests and the ground benchmark to measure what the ground stage promises: no
wheel sinks (``sink <= 5 mm``) and wheels within their suspension travel do not float
(``gap <= 1 cm``).
"""

from __future__ import annotations

import numpy as np

from realtime.terrain.core import Terrain


def wheel_clearance(terrain: Terrain, centre: np.ndarray, forward: np.ndarray,
                    radius: np.ndarray, half_width: np.ndarray, along: int = 161,
                    across: int = 11, method: str = "auto") -> tuple[np.ndarray, np.ndarray]:
    """Sink and gap (m) per wheel. Shapes: centre (..., 3), forward (..., 2) unit rolling
    direction, radius and half_width (...). ``sink`` is the most the terrain rises above
    the wheel's rim (> 0: inside the tyre), ``gap`` the least distance from rim down to the
    terrain (0 when touching). Wheels with no terrain under them get ``-inf`` and ``inf``.

    Sampling bounds ``gap`` from above: a wheel touching a sharp edge between samples (a
    kerb's corner under the tyre, ``hw / 5`` apart across it by default) reads a few
    millimetres of gap. Finer ``across`` converges on the exact contact.
    """
    centre = np.asarray(centre, dtype=float)
    shape = centre.shape[:-1]
    s = np.linspace(-1.0, 1.0, along)
    c = np.linspace(-1.0, 1.0, across) if across > 1 else np.zeros(1)
    r = np.broadcast_to(radius, shape)[..., None, None]
    hw = np.broadcast_to(half_width, shape)[..., None, None]
    d = r * s[:, None]
    u = hw * c[None, :]
    fx, fy = forward[..., 0][..., None, None], forward[..., 1][..., None, None]
    x = centre[..., 0][..., None, None] + d * fx + u * fy
    y = centre[..., 1][..., None, None] + d * fy - u * fx
    h, hit = terrain.sample(x, y, method)
    rim = centre[..., 2][..., None, None] - np.sqrt(np.maximum(r**2 - d**2, 0.0))
    above = np.where(hit, h - rim, -np.inf)
    sink = above.max(axis=(-2, -1))
    gap = np.where(np.isfinite(sink), -sink, np.inf)
    return sink, gap
