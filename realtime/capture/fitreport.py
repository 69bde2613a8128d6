"""How well fitted keys reproduce a trajectory: solve them and compare at matched time."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from realtime.capture.keyfit import AT_LIMIT_WIDEN, Samples
from realtime.model.motion import Motion
from realtime.model.rig import Rig
from realtime.model.take import DriverKey
from realtime.solver import solve


@dataclass(frozen=True)
class FitReport:
    """The solve of fitted keys against the samples they were fitted to (SI units)."""

    keys: int
    duration: float  # s of samples
    max_position_error: float  # m, at matched time, every solved frame inside the samples
    max_heading_error_deg: float  # while moving
    intent_position_error: float  # m: the keys' intent alone (before limits)
    limit_trips: int  # frames where the solve is at a limit the drive was not at
    raw_distance: float | None = None  # m: largest distance to unsmoothed input, if any

    @property
    def keys_per_minute(self) -> float:
        return self.keys / self.duration * 60.0 if self.duration > 0 else math.nan

    def summary(self) -> str:
        text = (f"{self.keys} keys ({self.keys_per_minute:.1f} per minute) over "
                f"{self.duration:.1f} s; max error {self.max_position_error * 100:.1f} cm, "
                f"{self.max_heading_error_deg:.2f} deg")
        if self.raw_distance is not None:
            text += f"; {self.raw_distance * 100:.1f} cm from the raw input"
        if self.limit_trips:
            text += f"; {self.limit_trips} frames at a limit the drive was not at"
        return text


def solve_keys(rig: Rig, keys: list[DriverKey], samples: Samples, terrain=None,
               fps: float = 24.0) -> Motion:
    """Solve ``keys`` over the samples' time span (frames at ``fps`` from t = 0)."""
    frames = int(math.floor(float(samples.time[-1]) * fps + 1e-9)) + 1
    return solve(rig, keys, terrain=terrain, fps=fps, frames=frames)


def fit_report(rig: Rig, keys: list[DriverKey], samples: Samples, terrain=None,
               fps: float = 24.0, raw: Samples | None = None,
               moving_speed: float = 0.1) -> FitReport:
    """Solve ``keys`` and compare them with ``samples`` at every frame inside them."""
    motion = solve_keys(rig, keys, samples, terrain, fps)
    t = motion.time
    inside = (t >= samples.time[0]) & (t <= samples.time[-1])
    x = np.interp(t, samples.time, samples.x)
    y = np.interp(t, samples.time, samples.y)
    psi = np.interp(t, samples.time, samples.psi)
    v = np.interp(t, samples.time, samples.speed)
    error = np.hypot(motion.zero_xy[:, 0] - x, motion.zero_xy[:, 1] - y)[inside]
    intent = np.hypot(motion.intent_xy[:, 0] - x, motion.intent_xy[:, 1] - y)[inside]
    dpsi = np.abs((motion.heading - psi + math.pi) % (2 * math.pi) - math.pi)
    moving = inside & (np.abs(v) > moving_speed)
    trips = _unexpected_limits(motion, samples, inside)
    raw_distance = None
    if raw is not None:
        rx = np.interp(raw.time, t, motion.zero_xy[:, 0])
        ry = np.interp(raw.time, t, motion.zero_xy[:, 1])
        raw_distance = float(np.max(np.hypot(rx - raw.x, ry - raw.y)))
    return FitReport(
        keys=len(keys),
        duration=float(samples.time[-1] - samples.time[0]),
        max_position_error=float(error.max()) if error.size else 0.0,
        max_heading_error_deg=float(np.degrees(dpsi[moving].max())) if moving.any() else 0.0,
        intent_position_error=float(intent.max()) if intent.size else 0.0,
        limit_trips=trips,
        raw_distance=raw_distance,
    )


def _unexpected_limits(motion: Motion, samples: Samples, inside: np.ndarray) -> int:
    """Frames whose limit bits include one the drive was not at within AT_LIMIT_WIDEN."""
    count = 0
    st = samples.time
    for f in np.flatnonzero(inside & (motion.limit_flags != 0)):
        lo = np.searchsorted(st, motion.time[f] - AT_LIMIT_WIDEN)
        hi = np.searchsorted(st, motion.time[f] + AT_LIMIT_WIDEN, side="right")
        drive = int(np.bitwise_or.reduce(samples.limit_flags[lo:hi])) if hi > lo else 0
        if int(motion.limit_flags[f]) & ~drive:
            count += 1
    return count
