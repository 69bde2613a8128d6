"""``run.py record SCENE --vehicle NAME --controls CONTROLS.csv --out TAKE.take.json``:
drive one vehicle from a controls file (as the window would, at its fixed step), fit keys
to the drive and write the scene's take with the drive as a new take of that track."""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

from realtime.errors import RealtimeError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="scene folder or its scene.toml")
    parser.add_argument("--vehicle", required=True, help="the track to record")
    parser.add_argument("--controls", required=True,
                        help="CSV with header t,throttle,brake,steer,handbrake,reverse")
    parser.add_argument("--out", required=True, help="take file to write (.take.json)")
    parser.add_argument("--start", type=float, default=0.0,
                        help="take time the drive starts at (s); the car takes over its "
                        "solved pose there")
    parser.add_argument("--punch-out", type=float, default=None,
                        help="punch-in: keep the track's keys after this time (s)")
    parser.add_argument("--realtime", action="store_true",
                        help="pace the drive to the wall clock, as a live drive is")
    parser.add_argument("--tolerance-cm", type=float, default=5.0)
    parser.add_argument("--tolerance-deg", type=float, default=1.0)


def run(args: argparse.Namespace) -> int:
    from realtime.capture.controls import load_controls
    from realtime.capture.drive import LiveVehicle
    from realtime.capture.fitreport import fit_report
    from realtime.capture.keyfit import FitSettings, Samples
    from realtime.capture.recording import Recording, RecordSettings
    from realtime.capture.scripted import STEP
    from realtime.model.scene import load_scene
    from realtime.model.take import save_take
    from realtime.solver import solve

    scene = load_scene(args.scene)
    out = Path(args.out)
    if not out.name.endswith(".take.json"):
        raise RealtimeError(f"--out {out}: expected a file name ending in .take.json")
    if not out.parent.is_dir():
        raise RealtimeError(f"--out {out}: folder {out.parent} does not exist")
    track = scene.track(args.vehicle)
    controls = load_controls(args.controls)
    if not (math.isfinite(args.start) and args.start >= 0):
        raise RealtimeError(f"--start must be a time >= 0 s, got {args.start}")
    settings = RecordSettings(countdown=0.0, fit=FitSettings(
        tolerance=args.tolerance_cm / 100.0, heading_tolerance_deg=args.tolerance_deg,
        fps=scene.fps))
    frames = max(scene.frame_count, int(math.floor(args.start * scene.fps)) + 1)
    motion = solve(track.rig, track.keys, terrain=scene.terrain, fps=scene.fps, frames=frames)
    frame = min(int(round(args.start * scene.fps)), motion.frame_count - 1)
    car = LiveVehicle.from_motion(track.rig, motion, frame, terrain=scene.terrain)
    take = _relocated(scene, out)
    rig_ref = take.track(track.name).rig
    recording = Recording(out, track.name, rig_ref, car, car.time, settings=settings,
                          punch_out=args.punch_out)
    steps = int(round(controls.duration / STEP))
    began = time.perf_counter()
    for i in range(steps):
        recording.step(controls.at(i * STEP), STEP)
        recording.frame()
        if args.realtime:
            ahead = (i + 1) * STEP - (time.perf_counter() - began)
            if ahead > 0:
                time.sleep(ahead)
    result = recording.finish(take)
    save_take(result, out)
    recording.saved()
    samples = Samples.from_trajectory(car.trajectory())
    new_track = result.track(track.name)
    report = fit_report(track.rig, list(new_track.keys), samples, scene.terrain, scene.fps)
    print(f"recorded {track.name}: {samples.time[-1] - samples.time[0]:.1f} s driven, "
          f"take {new_track.active_take} of {len(new_track.takes)}")
    print(f"  {report.summary()}")
    print(f"wrote {out}")
    return 0


def _relocated(scene, out: Path):
    """The scene's take with rig paths relative to the folder ``out`` will be in."""
    from dataclasses import replace

    folder = out.resolve().parent
    tracks = []
    for take_track, scene_track in zip(scene.take.tracks, scene.tracks, strict=True):
        ref = Path(os.path.relpath(scene_track.rig_path, folder)).as_posix()
        tracks.append(replace(take_track, rig=ref))
    return replace(scene.take, tracks=tuple(tracks))
