"""``run.py bench drive``: the per-frame cost of live driving, medians over repeats.

Per default-scene rig: one ``LiveVehicle.step`` (the 120 Hz physics step), one
``LiveVehicle.motion()`` (the ground and wheel stages on the current sample, the springs
carried over the samples since the last call; once per drawn frame after two steps), and
one ``InputMapper.update`` with keyboard and gamepad states.
The scene's terrain is used; the last row drives the first rig over a rolling 200 x 200 m
heightfield so the ground stage's share shows even when the scene is flat.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from realtime.app.input import ControlScript, InputMapper
from realtime.capture.drive import LiveVehicle
from realtime.model.rig import Rig
from realtime.model.scene import load_scene
from realtime.terrain import HeightField, Terrain

DEFAULT_SCENE = Path(__file__).resolve().parents[2] / "scenes" / "default"
STEP = 1.0 / 120.0
SCRIPT = "0:throttle=1; 2:throttle=0.5,steer=0.8; 4:brake=0.5,steer=-0.5; 5:throttle=1"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scene", default=str(DEFAULT_SCENE), help="scene folder")
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats (median)")
    parser.add_argument("--seconds", type=float, default=6.0, help="simulated seconds a repeat")


def _median_us(samples: list[float]) -> float:
    return statistics.median(samples) * 1e6


def _time_drive(rig: Rig, terrain: Terrain | None, script: ControlScript, steps: int,
                repeats: int) -> tuple[float, float]:
    """Median microseconds per step and milliseconds per ``motion()``."""
    step_times, pose_times = [], []
    controls = [script.at(i * STEP) for i in range(steps)]
    for _ in range(repeats):
        car = LiveVehicle(rig, terrain=terrain)
        t0 = time.perf_counter()
        for c in controls:
            car.step(c, STEP)
        step_times.append((time.perf_counter() - t0) / steps)
        car.motion()  # warm: the first call may compile
        elapsed = 0.0
        for c in controls[:40]:  # a drawn frame at 60 Hz follows two physics steps
            car.step(c, STEP)
            car.step(c, STEP)
            t0 = time.perf_counter()
            car.motion()
            elapsed += time.perf_counter() - t0
        pose_times.append(elapsed / 40)
    return _median_us(step_times), _median_us(pose_times) / 1e3


def run(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    script = ControlScript.parse(SCRIPT)
    steps = int(args.seconds / STEP)
    print(f"live driving, {steps} steps of {STEP * 1e3:.2f} ms, median of {args.repeats}")
    print(f"{'rig':<18} {'step us':>9} {'motion ms':>10}")
    grid = np.arange(-100.0, 101.0)
    hills = 1.5 * np.sin(grid[:, None] / 9.0) * np.cos(grid[None, :] / 13.0)
    rolling = Terrain.from_heightfield(HeightField(hills, (-100.0, -100.0), (1.0, 1.0)))
    cases = [(t.name, t.rig, scene.terrain) for t in scene.tracks]
    cases.append((f"{scene.tracks[0].name} (hills)", scene.tracks[0].rig, rolling))
    for name, rig, terrain in cases:
        step_us, pose_ms = _time_drive(rig, terrain, script, steps, args.repeats)
        print(f"{name:<18} {step_us:9.1f} {pose_ms:10.3f}")
    mapper = InputMapper()
    pad = ([0] * 15, [-0.4, 0.1, 0.0, 0.0, -1.0, 0.6])
    keys = {87, 65}
    samples = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        for _ in range(2000):
            mapper.update(1 / 60, keys, pad)
        samples.append((time.perf_counter() - t0) / 2000)
    print(f"InputMapper.update (keys + gamepad): {_median_us(samples):.1f} us")
    return 0
