"""``run.py solve SCENE [--frames A-B] [--out motion.csv]``: solve a scene, summarise each
vehicle. By default the range runs on past the last key until every vehicle rests at its
last key (at most 30 s more, reported); ``--frames`` fixes it."""

from __future__ import annotations

import argparse
import time

import numpy as np

from realtime.errors import RealtimeError
from realtime.model.bounds import MAX_FPS
from realtime.model.conventions import KMH
from realtime.model.motion import Motion
from realtime.model.scene import load_scene


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="scene folder or its scene.toml")
    parser.add_argument("--out", help="write per-frame channels to this CSV file")
    parser.add_argument("--fps", type=float, help="override the take's frame rate")
    parser.add_argument("--frames", metavar="A-B",
                        help="frame range (inclusive); default: until every vehicle rests at "
                        "its last key")


def summary(motion: Motion) -> list[str]:
    limits = {k: v for k, v in motion.limit_frames().items() if v}
    active = ", ".join(f"{k} {v}" for k, v in limits.items()) or "none"
    lines = [
        f"{motion.name}: {motion.frame_count} frames, {motion.distance:.1f} m, "
        f"top speed {np.max(np.abs(motion.speed)) / KMH:.1f} km/h",
        f"  limits active (frames): {active}",
    ]
    off = np.any(motion.off_terrain, axis=1)
    if off.any():
        lines.append(f"  off terrain: {int(off.sum())} frames (wheels with no ground under them)")
    for r in motion.key_report:
        late = "never reached" if not np.isfinite(r.lateness) else f"late {r.lateness:.2f} s"
        lines.append(f"  key {r.index} at {r.t:.2f} s: {late}, miss {r.miss:.3f} m")
    return lines


def run(args: argparse.Namespace) -> int:
    from realtime.export.bake import slice_motion
    from realtime.export.csv import write_csv
    from realtime.model.frame_range import parse_frame_range
    from realtime.solver import settle_report, solve_many

    scene = load_scene(args.scene)
    fps = scene.fps if args.fps is None else args.fps
    if not 0 < fps <= MAX_FPS:  # NaN and inf fail too
        raise RealtimeError(f"--fps must lie in (0, {MAX_FPS:g}], got {fps}")
    start = time.perf_counter()
    motions = solve_many(scene.rigs, scene.keys, terrain=scene.terrain, fps=fps,
                         names=[t.name for t in scene.tracks])
    elapsed = time.perf_counter() - start
    frame_range = parse_frame_range(args.frames, motions[0].frame_count)
    if args.frames is None:
        for line in settle_report(motions, scene.keys):
            print(line)
    motions = [slice_motion(m, frame_range.start, frame_range.stop) for m in motions]
    print(f"scene {scene.name}: {len(motions)} vehicles at {fps:g} fps, solved in "
          f"{elapsed * 1000:.1f} ms")
    for m in motions:
        print("\n".join(summary(m)))
    if args.out:
        write_csv(motions, args.out)
        print(f"wrote {args.out}")
    return 0
