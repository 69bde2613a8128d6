"""The intent (Bezier rig) per frame: pose, speed and steering the keys ask for."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from realtime.model.take import DriverKey
from realtime.solver.path import BezierPath, build_path, forward
from realtime.solver.timing import Timing, build_timing

GRID_STEP = 0.05  # m, spacing of the distance tables the limit integrator looks up
GRID_MAX = 8192


@dataclass(frozen=True)
class Intent:
    """Where the keys put the vehicle on each frame. Shapes (F,)."""

    time: np.ndarray
    xy: np.ndarray  # (F, 2)
    heading: np.ndarray  # unwrapped
    curvature: np.ndarray  # vehicle curvature d(heading)/d(signed distance)
    speed: np.ndarray  # signed along the heading
    distance: np.ndarray  # travel distance along the path (non-decreasing)
    path: BezierPath
    timing: Timing


@dataclass(frozen=True)
class DistanceTable:
    """The path sampled uniformly in travel distance, for lookups while off the intent."""

    step: float
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray  # unwrapped
    curvature: np.ndarray
    direction: np.ndarray  # +1 / -1 of the segment at each sample


def normalise_keys(keys: tuple[DriverKey, ...] | list[DriverKey]) -> list[DriverKey]:
    keys = list(keys)
    if not keys:
        raise ValueError("a track needs at least one key")
    if len(keys) == 1:  # a parked vehicle: hold its one key for a second
        k = keys[0]
        keys.append(DriverKey(t=k.t + 1.0, x=k.x, y=k.y, heading_deg=k.heading_deg))
    return keys


COAST_DECEL = 3.0  # m/s^2: a track that ends moving rolls to a stop this gently


def _path_and_timing(keys: list[DriverKey]) -> tuple[BezierPath, Timing]:
    path = build_path(keys)
    times = np.array([k.t for k in keys])
    pinned = np.array([np.nan if k.speed is None else k.speed for k in keys])
    return path, build_timing(times, path.start, path.direction, pinned)


def intent_motion(keys: tuple[DriverKey, ...] | list[DriverKey], time: np.ndarray,
                  coast_decel: float = COAST_DECEL) -> Intent:
    """The keys' motion at the frame times. A track whose last key is still moving
    (a pinned ``speed_kmh``) runs on straight and brakes to rest at ``coast_decel``,
    rather than stopping dead; the extra stretch is not a key and is not reported."""
    keys = normalise_keys(keys)
    path, timing = _path_and_timing(keys)
    end_speed = timing.slope[-1]
    if end_speed > 0:
        last = keys[-1]
        run_out = end_speed**2 / (2 * coast_decel)
        ahead = forward(np.array(last.heading)) * (-1.0 if last.reverse else 1.0) * run_out
        keys.append(DriverKey(t=last.t + 2 * run_out / end_speed, x=last.x + float(ahead[0]),
                              y=last.y + float(ahead[1]), heading_deg=last.heading_deg,
                              reverse=last.reverse))
        path, timing = _path_and_timing(keys)
    times = timing.times
    s, ds, _ = timing.evaluate(time)
    xy, heading, curvature = path.at_distance(s)
    seg_t = np.clip(np.searchsorted(times, time, side="right") - 1, 0, len(times) - 2)
    speed = ds * path.direction[seg_t]
    return Intent(time, xy, np.unwrap(heading), curvature, speed, s, path, timing)


def distance_table(intent: Intent) -> DistanceTable:
    path = intent.path
    total = path.total_length
    n = int(min(GRID_MAX, max(2, np.ceil(total / GRID_STEP) + 1)))
    step = total / (n - 1) if total > 0 else 1.0
    s = np.linspace(0.0, total, n)
    xy, heading, curvature = path.at_distance(s)
    seg, _ = path.locate(s)
    return DistanceTable(step, xy[:, 0], xy[:, 1], np.unwrap(heading), curvature,
                         path.direction[seg].astype(float))
