"""Scripted drives: controls over time replayed through a live vehicle, as in the window.

The named drives (slalom, hairpin at the steering limit, stop and go with a hold,
reverse parking, a three-point turn, two minutes on the hills) are what the key-fitting
tests and ``run.py bench keyfit`` measure; :func:`replay` drives any
:class:`ControlTrack` (for example one read from a controls file).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from realtime.capture.controls import ControlTrack, DriverInput
from realtime.capture.drive import LiveVehicle, Trajectory
from realtime.model.rig import Rig

STEP = 1.0 / 120.0  # s: the window's fixed update


def replay(rig: Rig, controls: ControlTrack, start: tuple[float, float, float] = (0, 0, 0),
           terrain=None, *, duration: float | None = None, step: float = STEP,
           time: float = 0.0) -> Trajectory:
    """Drive ``rig`` from ``start`` under ``controls`` for ``duration`` (default: to the
    last row) at the fixed step, and return the recorded trajectory."""
    car = LiveVehicle(rig, start, terrain, time=time)
    end = controls.duration if duration is None else duration
    for i in range(int(round(end / step))):
        car.step(controls.at(i * step), step)
    return car.trajectory()


@dataclass(frozen=True)
class ScriptedDrive:
    name: str
    controls: ControlTrack
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    on_terrain: bool = False  # drive on the scene's terrain (the hills drive)


def _rows(*rows: tuple) -> ControlTrack:
    """Rows of (t, throttle, brake, steer[, handbrake, reverse])."""
    out = []
    for row in rows:
        t, throttle, brake, steer, *rest = row
        handbrake, reverse = (list(rest) + [False, False])[:2]
        out.append((t, DriverInput(throttle, brake, steer, bool(handbrake), bool(reverse))))
    return ControlTrack.of(out)


def slalom() -> ScriptedDrive:
    rows = [(0.0, 0.6, 0, 0)]
    t = 3.0
    for i in range(8):
        rows.append((t, 0.25, 0, 0.55 if i % 2 == 0 else -0.55))
        t += 1.3
    rows += [(t, 0.0, 0.6, 0), (t + 4.0, 0.0, 0.6, 0)]
    return ScriptedDrive("slalom", _rows(*rows))


def hairpin() -> ScriptedDrive:
    return ScriptedDrive("hairpin", _rows(
        (0.0, 0.7, 0, 0), (3.5, 0.0, 0.5, 0), (5.0, 0.15, 0, 1.0), (8.4, 0.5, 0, 0.0),
        (11.0, 0.0, 0.7, 0), (15.0, 0.0, 0.7, 0)))


def stop_and_go() -> ScriptedDrive:
    return ScriptedDrive("stop-and-go", _rows(
        (0.0, 0.0, 1.0, 0), (1.0, 0.8, 0, 0), (4.0, 0.0, 1.0, 0), (9.0, 0.6, 0, 0.2),
        (12.0, 0.0, 0.8, -0.2), (16.0, 0.0, 1.0, 0)))


def reverse_parking() -> ScriptedDrive:
    return ScriptedDrive("reverse-parking", _rows(
        (0.0, 0.35, 0, 0), (3.0, 0.0, 1.0, 0), (4.2, 0.0, 1.0, 0, False, True),
        (4.7, 0.3, 0, -1.0, False, True), (7.5, 0.3, 0, 0.0, False, True),
        (9.0, 0.0, 1.0, 0.0, False, True), (11.0, 0.0, 1.0, 0.0, False, True)))


def three_point_turn() -> ScriptedDrive:
    return ScriptedDrive("three-point-turn", _rows(
        (0.0, 0.3, 0, 0), (1.5, 0.2, 0, 1.0), (4.0, 0.0, 1.0, 1.0),
        (5.0, 0.0, 1.0, -1.0, False, True), (6.3, 0.25, 0, -1.0, False, True),
        (8.6, 0.0, 1.0, -1.0, False, True), (9.6, 0.0, 1.0, 1.0), (10.9, 0.3, 0, 1.0),
        (12.5, 0.3, 0, 0.0), (15.0, 0.0, 1.0, 0.0), (16.0, 0.0, 1.0, 0.0)))


def hills_drive(seconds: float = 120.0, seed: int = 7) -> ScriptedDrive:
    """Two minutes of varied driving: throttle and brake phases, steering changes."""
    rng = np.random.default_rng(seed)
    rows = [(0.0, 0.5, 0.0, 0.0)]
    t = 2.0
    while t < seconds:
        phase = rng.choice(["cruise", "brake", "turn", "stop"], p=[0.4, 0.15, 0.35, 0.1])
        length = float(rng.uniform(1.5, 4.0))
        if phase == "cruise":
            rows.append((t, float(rng.uniform(0.2, 0.6)), 0.0, float(rng.uniform(-0.1, 0.1))))
        elif phase == "brake":
            rows.append((t, 0.0, float(rng.uniform(0.2, 0.6)), 0.0))
        elif phase == "turn":
            rows.append((t, 0.2, 0.0, float(rng.choice([-1, 1]) * rng.uniform(0.3, 0.8))))
        else:
            rows.append((t, 0.0, 1.0, 0.0))
            rows.append((t + length, 0.0, 1.0, 0.0))
            length += 1.0
        t += length
    rows.append((seconds, 0.0, 1.0, 0.0))
    return ScriptedDrive("hills-2min", _rows(*rows), start=(0.0, -100.0, 0.0), on_terrain=True)


def drives() -> list[ScriptedDrive]:
    """Every named drive, in the order the benchmark prints them."""
    return [slalom(), hairpin(), stop_and_go(), reverse_parking(), three_point_turn(),
            hills_drive()]
