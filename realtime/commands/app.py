"""``run.py [SCENE]``: the interactive program (glfw window), with a headless fallback.

With no display (no DISPLAY/WAYLAND_DISPLAY, or the display refuses a window) it says
so and renders a preview still of the scene through EGL instead, prints the PNG's path
and exits 0, so ``python run.py`` still does something useful on a server.
``--frames-limit N`` and ``--screenshot PATH`` run a set number of frames and save the
window (HUD and panels included) for smoke tests; ``--drive`` and ``--controls`` start
driving a vehicle, optionally from a scripted control sequence.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import threading
from pathlib import Path

from realtime.errors import RealtimeError

DEFAULT_SCENE = Path(__file__).resolve().parents[2] / "scenes" / "default"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", nargs="?", default=None,
                        help="scene folder or scene.toml (default: scenes/default)")
    parser.add_argument("--frames-limit", type=int, default=None, metavar="N",
                        help="draw N frames, then exit")
    parser.add_argument("--screenshot", default=None, metavar="PATH",
                        help="save the last frame as PNG (with --frames-limit; "
                        "headless: the preview)")
    parser.add_argument("--size", default="1280x720", help="window size WIDTHxHEIGHT")
    parser.add_argument("--drive", default=None, metavar="VEHICLE",
                        help="start driving this vehicle (its track's name)")
    parser.add_argument("--controls", default=None, metavar="SCRIPT",
                        help="scripted controls instead of keyboard/gamepad, e.g. "
                        "'0:throttle=1; 2:throttle=0.5,steer=1'")
    parser.add_argument("--fixed-dt", type=float, default=None, metavar="S",
                        help="advance exactly S seconds per displayed frame (repeatable runs)")
    parser.add_argument("--report", default=None, metavar="JSON",
                        help="write a JSON summary of the run (frames, live vehicle state)")
    parser.add_argument("--trace", default=None, metavar="FILE",
                        help="write one line per drawn frame: frames drawn, input events "
                        "taken in, the mouse (for tools and tests driving the window)")
    parser.add_argument("--no-ui", action="store_true",
                        help="no panels or HUD (every hotkey still works)")
    parser.add_argument("--camera", default=None, metavar="NAME",
                        help="start with this camera: chase, orbit, top or a scene camera")
    parser.add_argument("--keys", default=None, metavar="TOML",
                        help="rebind hotkeys: a file of action = [\"ctrl+z\", ...] lines")
    parser.add_argument("--target-fps", type=float, default=None, metavar="FPS",
                        help="frame rate the window holds by scaling the 3D view (default 30)")
    parser.add_argument("--tier", default=None, choices=("full", "balanced", "software"),
                        help="quality tier to start in (default: from the GL renderer; "
                        "software on llvmpipe)")


def run(args: argparse.Namespace) -> int:
    from realtime.model.scene import load_scene
    from realtime.render.context import NoDisplayError, open_window
    from realtime.render.offscreen import parse_size

    width, height = parse_size(args.size)
    if args.frames_limit is not None and args.frames_limit < 1:
        raise RealtimeError(f"--frames-limit {args.frames_limit}: expected at least 1 frame")
    if args.target_fps is not None and not 1 <= args.target_fps <= 1000:
        raise RealtimeError(f"--target-fps {args.target_fps}: expected 1..1000 frames a second")
    if args.fixed_dt is not None and not 0 < args.fixed_dt <= 1:
        raise RealtimeError(f"--fixed-dt {args.fixed_dt}: expected seconds in (0, 1]")
    script = None
    if args.controls is not None:
        from realtime.app.input import ControlScript

        script = ControlScript.parse(args.controls, "--controls")
        if args.drive is None:
            raise RealtimeError("--controls needs --drive VEHICLE (which vehicle to drive)")
    actions = None
    if args.keys is not None:
        from realtime.app.actions import load_bindings

        actions = load_bindings(args.keys)
    scene = load_scene(args.scene if args.scene is not None else DEFAULT_SCENE)
    try:
        window = open_window(width, height, f"realtime - {scene.name}")
    except NoDisplayError as exc:
        return _headless_preview(scene, args, str(exc))
    from realtime.app.loop import App
    from realtime.capture.keyfit import warm_up

    # (the first recording would otherwise stop the window while the fit's kernels load)
    threading.Thread(target=warm_up, name="fit-warm-up", daemon=True).start()

    trace = None
    try:
        if args.trace is not None:
            from realtime.app.trace import FrameTrace

            trace = FrameTrace(args.trace)
        app = App(window, scene, script=script, drive=args.drive, ui=not args.no_ui,
                  actions=actions, target_fps=args.target_fps, tier=args.tier, trace=trace)
        # the solved timeline: on past the last key until every vehicle rests at its own
        print(f"playing {scene.name}: {len(scene.tracks)} vehicles, {app.view.frame_count} "
              f"frames at {scene.fps:g} fps (Space pauses, Enter drives, E edits keys, "
              "Esc quits)", flush=True)
        if args.camera is not None:
            app.cameras.choose(args.camera)
        try:
            result = app.run(args.frames_limit, args.screenshot, args.fixed_dt)
        finally:
            app.close()
    finally:
        if trace is not None:
            trace.close()
        window.close()
    if result.screenshot:
        print(f"screenshot: {result.screenshot}")
    if args.report:
        from realtime.model.atomic import write_atomic

        write_atomic(args.report, json.dumps(result.__dict__, indent=1))
    if result.dirty:
        print("quit without saving the changes", flush=True)
    return 0


def _headless_preview(scene, args: argparse.Namespace, problem: str) -> int:
    """No window possible: say why, render one still through EGL, print where it went."""
    from realtime.commands.render import render_scene

    print(f"cannot open the interactive window: {problem}.", file=sys.stderr)
    print("  Run it on a desktop session (or under Xvfb: xvfb-run python run.py). "
          "Rendering a headless preview instead.", file=sys.stderr)
    path = Path(args.screenshot) if args.screenshot else \
        Path(tempfile.gettempdir()) / f"realtime-preview-{scene.name}.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    frame = scene.frame_count // 2
    with tempfile.TemporaryDirectory() as tmp:
        render_scene(scene.path, str(frame), tmp, args.size, "overview")
        Path(tmp, f"frame_{frame:05d}.png").replace(path)
    print(f"preview (frame {frame}, overview camera): {path}")
    print(f"  for frames or a playblast (every frame until each vehicle rests): python run.py "
          f"render {scene.path} --out renders/ --video renders/{scene.name}.mp4")
    return 0
