"""Axis and unit conventions: how a model's own axes and units map to the vehicle frame.

A model is described by which of its axes points up and which forward (``"+Y"``, ``"-X"``,
...) and by its unit. The vehicle frame is +Y forward, +X right, +Z up, metres, so right
is ``forward x up`` and the mapping is always a proper rotation (no mirroring).
"""

from __future__ import annotations

import math

import numpy as np

from realtime.errors import RealtimeError
from realtime.model.geometry import AXES

UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}
# Typical sizes used to judge a unit: a wheelbase and a wheel radius in metres.
TYPICAL_WHEELBASE = 2.8
TYPICAL_RADIUS = 0.34
PLAUSIBLE_WHEELBASE = (1.2, 12.0)
PLAUSIBLE_RADIUS = (0.1, 1.0)


def axis_vector(axis: str) -> np.ndarray:
    """``"+X"`` -> (1, 0, 0), ``"-Z"`` -> (0, 0, -1)."""
    if axis not in AXES:
        raise RealtimeError(f"axis {axis!r}: expected one of {', '.join(AXES)}")
    v = np.zeros(3)
    v["XYZ".index(axis[1])] = 1.0 if axis[0] == "+" else -1.0
    return v


def axis_name(index: int, sign: float) -> str:
    return ("+" if sign >= 0 else "-") + "XYZ"[index]


def rotation(up: str, forward: str) -> np.ndarray:
    """3x3 rotation taking model vectors to the vehicle frame: rows are right, forward, up."""
    u, f = axis_vector(up), axis_vector(forward)
    if abs(float(u @ f)) > 0.5:
        raise RealtimeError(f"forward axis {forward} must be perpendicular to up axis {up}")
    return np.stack([np.cross(f, u), f, u])


def model_to_vehicle(up: str, forward: str, scale: float, origin) -> np.ndarray:
    """4x4 transform ``p_vehicle = R @ p_model * scale - origin``."""
    m = np.eye(4)
    m[:3, :3] = rotation(up, forward) * scale
    m[:3, 3] = -np.asarray(origin, dtype=float)
    return m


def parse_units(text: str) -> float:
    """A unit name (m, cm, mm, in, ft) or a number of metres per model unit."""
    if text in UNITS:
        return UNITS[text]
    try:
        value = float(text)
    except ValueError:
        raise RealtimeError(
            f"--units {text!r}: expected one of {', '.join(UNITS)} or metres per unit"
        ) from None
    if not math.isfinite(value) or value <= 0:
        raise RealtimeError(f"--units {text!r}: metres per unit must be a positive number")
    return value


def guess_units(wheelbase: float, radius: float) -> tuple[str, float, float]:
    """Pick the unit that makes a wheelbase and a wheel radius (model units) car-sized.

    Returns (unit name, metres per unit, confidence 0..1). Units are tried in the order
    m, cm, mm, in, ft and scored by how far (in log space) the sizes land from typical
    ones; implausible sizes rule a unit out.
    """
    scored = []
    for name, scale in UNITS.items():
        wb, r = wheelbase * scale, radius * scale
        if not (PLAUSIBLE_WHEELBASE[0] <= wb <= PLAUSIBLE_WHEELBASE[1]
                and PLAUSIBLE_RADIUS[0] <= r <= PLAUSIBLE_RADIUS[1]):
            continue
        score = abs(math.log(wb / TYPICAL_WHEELBASE)) + abs(math.log(r / TYPICAL_RADIUS))
        scored.append((score, name, scale))
    if not scored:
        raise RealtimeError(
            f"cannot tell the model's units: wheelbase {wheelbase:g} and wheel radius "
            f"{radius:g} (model units) are not car-sized in any of {', '.join(UNITS)}; "
            "give --units"
        )
    scored.sort()
    best = scored[0]
    margin = scored[1][0] - best[0] if len(scored) > 1 else 3.0
    return best[1], best[2], float(min(1.0, 0.5 + margin / 2))
