"""``run.py keyfit TRAJECTORY --rig RIG.rig.toml --out TAKE.take.json``: fit the fewest
driver keys to a trajectory CSV (``t,x,y[,heading_deg]``) or a GPX track."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from realtime.errors import RealtimeError
from realtime.model.bounds import MAX_FPS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("trajectory", help="CSV (t,x,y[,heading_deg]) or .gpx file")
    parser.add_argument("--rig", required=True, help="the vehicle's rig file")
    parser.add_argument("--out", required=True, help="take file to write (.take.json)")
    parser.add_argument("--name", help="track name (default: the trajectory's file name)")
    parser.add_argument("--tolerance-cm", type=float, default=5.0)
    parser.add_argument("--tolerance-deg", type=float, default=1.0)
    parser.add_argument("--fps", type=float, default=24.0, help="the take's frame rate")
    parser.add_argument("--no-smooth", action="store_true",
                        help="fit the samples as they are (default: smooth measured input)")


def run(args: argparse.Namespace) -> int:
    from realtime.capture.fitreport import fit_report
    from realtime.capture.imports import load_trajectory, smooth
    from realtime.capture.keyfit import FitSettings, fit_keys
    from realtime.model.rig import load_rig
    from realtime.model.take import Take, TakeRecord, Track, now_iso, save_take

    out = Path(args.out)
    if not out.name.endswith(".take.json"):
        raise RealtimeError(f"--out {out}: expected a file name ending in .take.json")
    if not out.parent.is_dir():
        raise RealtimeError(f"--out {out}: folder {out.parent} does not exist")
    for name in ("tolerance_cm", "tolerance_deg", "fps"):
        value = getattr(args, name)
        if not (value > 0 and value < 1e6):
            raise RealtimeError(f"--{name.replace('_', '-')} must be a number > 0, got {value}")
    if args.fps > MAX_FPS:
        raise RealtimeError(f"--fps must be at most {MAX_FPS:g}, got {args.fps:g}")
    rig_path = Path(args.rig)
    rig = load_rig(rig_path)
    imported = load_trajectory(args.trajectory)
    raw = imported.samples
    samples = raw if args.no_smooth else smooth(raw, imported.has_heading)
    settings = FitSettings(tolerance=args.tolerance_cm / 100.0,
                           heading_tolerance_deg=args.tolerance_deg, fps=args.fps)
    keys = fit_keys(samples, rig, settings)
    report = fit_report(rig, keys, samples, fps=args.fps,
                        raw=None if args.no_smooth else raw)
    name = args.name or Path(args.trajectory).name.split(".")[0]
    ref = Path(os.path.relpath(rig_path.resolve(), out.resolve().parent)).as_posix()
    keys_t = tuple(keys)
    track = Track(name, ref, keys_t, (TakeRecord(1, "keyfit", keys_t, now_iso(),
                                                 Path(args.trajectory).name),), 1)
    save_take(Take(args.fps, (track,), georeference=imported.georeference), out)
    print(f"{name}: {report.summary()}")
    print(f"  re-solve: max position error {report.max_position_error * 100:.2f} cm, "
          f"max heading error {report.max_heading_error_deg:.2f} deg")
    print(f"wrote {out}")
    return 0
