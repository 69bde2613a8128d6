"""``run.py recover SCENE``: turn an unfinished recording (its journal beside the scene's
take) into a new take, as the program offers on its next start."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="scene folder or its scene.toml")


def run(args: argparse.Namespace) -> int:
    from realtime.capture.journal import journal_path
    from realtime.capture.recording import recover_recording
    from realtime.model.scene import resolve_scene_file, scene_take_path

    take_path = scene_take_path(resolve_scene_file(args.scene))
    if not journal_path(take_path).exists():
        print(f"nothing to recover: no unfinished recording beside {take_path}")
        return 0
    result = recover_recording(take_path)
    track = result.take.track(result.track)
    cut = " (the last line was cut short by the crash)" if result.truncated else ""
    print(f"recovered {result.track}: {result.seconds:.1f} s, {result.samples} samples{cut} "
          f"-> {result.keys} keys, take {track.active_take}")
    print(f"wrote {take_path}")
    return 0
