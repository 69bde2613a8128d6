"""``run.py bench app``: frame time of the real window loop while driving, beside headless.

For each scene (default, rough) and window size (1280x720, 960x540) it opens the
program's window on a private Xvfb server (started here; the machine's display is
not used), drives the scene's first listed vehicle (``--drive`` picks another) with a
scripted weave, panels and HUD on, on the wall clock, and prints:

- the median and 90th percentile frame time and the fps from the median (the loop as
  the user sees it, no per-pass waits);
- the frame-time governor's state at the end: internal 3D resolution and quality tier;
- the simulated / wall-clock time ratio over the timed frames (1.00 keeps real time);
- the process's CPU time per frame (every thread, llvmpipe's included: a machine shared
  with other work inflates it far less than the wall time) and the share of frames that
  rebuilt the panels;
- a per-pass split, mean wall and CPU ms per frame, from a second run of the same length
  whose passes each end in ``ctx.finish()`` (so its total is a little above the plain
  frame time); a pass that runs on some frames only (the panels' rebuild) is spread over
  all of them, so the passes add up to a frame.

The same run then renders the same scene headless (EGL) at full quality (``run.py
render``'s settings) at each size and prints its median frame time for comparison.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import time
from pathlib import Path

SCENES_DIR = Path(__file__).resolve().parents[2] / "scenes"
SCRIPT = ("0:throttle=0.8,steer=0.35; 2:throttle=0.6,steer=-0.4; 4:throttle=0.7,steer=0.3; "
          "6:throttle=0.5,steer=-0.3; 8:brake=0.4,steer=0.2; 9:throttle=0.8")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenes", default="default,rough",
                        help="scene names or folders, comma separated (default default,rough)")
    parser.add_argument("--sizes", default="1280x720,960x540", help="window sizes, comma separated")
    parser.add_argument("--frames", type=int, default=90, help="timed frames per case (<= 110)")
    parser.add_argument("--warmup", type=int, default=40,
                        help="frames before timing (the governor settles here)")
    parser.add_argument("--drive", default=None, help="vehicle to drive (default: the first)")
    parser.add_argument("--target-fps", type=float, default=None,
                        help="the governor's target (default: the program's, 30)")
    parser.add_argument("--no-headless", action="store_true", help="skip the headless column")


class Xvfb:
    """A private X server on a free display number, big enough for the largest window."""

    def __init__(self, screen: str = "1920x1080x24") -> None:
        exe = shutil.which("Xvfb")
        if exe is None:
            from realtime.errors import RealtimeError

            raise RealtimeError("bench app needs Xvfb (Debian: apt-get install xvfb)")
        read_fd, write_fd = os.pipe()
        self.proc = subprocess.Popen([exe, "-displayfd", str(write_fd), "-screen", "0", screen,
                                      "-nolisten", "tcp"], pass_fds=(write_fd,),
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(write_fd)
        with os.fdopen(read_fd) as pipe:
            self.display = ":" + pipe.readline().strip()

    def close(self) -> None:
        self.proc.terminate()
        self.proc.wait(timeout=10)


def _scene_path(name: str) -> Path:
    path = Path(name)
    return path if path.exists() else SCENES_DIR / name


def window_case(scene, size: tuple[int, int], args: argparse.Namespace) -> dict:
    """Time the window loop on one scene and size; returns the figures of one table row."""
    from realtime.app.input import ControlScript
    from realtime.app.loop import App
    from realtime.render.context import open_window

    window = open_window(*size, f"bench - {scene.name}", vsync=False)
    drive = args.drive or scene.tracks[0].name
    if drive not in [t.name for t in scene.tracks]:
        drive = scene.tracks[0].name
    try:
        app = App(window, scene, script=ControlScript.parse(SCRIPT, "bench"), drive=drive)
        try:
            scaled = getattr(app, "scaled", None)  # absent: a build before the governor
            if scaled is not None and args.target_fps:
                scaled.governor.set_target_fps(args.target_fps)
            app.run(args.warmup)
            sim0, wall0, cpu0 = app.sim_time, time.perf_counter(), time.process_time()
            rebuilds0 = getattr(app.ui, "rebuilds", 0)
            app.run(args.frames + 1)
            ratio = (app.sim_time - sim0) / (time.perf_counter() - wall0)
            cpu_ms = (time.process_time() - cpu0) * 1000.0 / (args.frames + 1)
            rebuilds = getattr(app.ui, "rebuilds", 0) - rebuilds0
            frame_ms = list(app.state.frame_ms[-args.frames:])
            timer = app.view.renderer.timer
            timer.enabled = True
            timer.reset()
            app.run(args.frames)
            timer.stop()
            timer.enabled = False
            split = _means(timer.frames)
            split_cpu = _means(getattr(timer, "cpu_frames", []))
            state = scaled.describe() if scaled is not None else f"{size[0]}x{size[1]} -"
        finally:
            app.close()
    finally:
        window.close()
    frame_ms.sort()
    return {"median": statistics.median(frame_ms),
            "p90": frame_ms[int(0.9 * (len(frame_ms) - 1))], "ratio": ratio,
            "state": state, "split": split, "split_cpu": split_cpu, "vehicle": drive,
            "cpu": cpu_ms, "rebuilds": rebuilds / (args.frames + 1)}


def _means(frames: list[dict[str, float]]) -> dict[str, float]:
    """Mean ms per frame of each pass over the timed frames (0 on a frame without it): a
    pass that runs on some frames only (the panels' rebuild) is spread over all of them,
    so the passes add up to the cost of a frame."""
    names: list[str] = []
    for frame in frames:
        names += [n for n in frame if n not in names]
    return {n: statistics.fmean(f.get(n, 0.0) for f in frames) for n in names} if frames \
        else {}


def headless_case(scene, size: tuple[int, int], repeats: int) -> float:
    """Median ms of a headless full-quality frame (draw + read back) behind the live car."""
    from realtime.render.context import standalone_context
    from realtime.render.offscreen import OffscreenTarget
    from realtime.render.sceneview import SceneView
    from realtime.solver.scene import solve_scene

    ctx = standalone_context()
    try:
        view = SceneView(ctx, scene, solve_scene(scene))
        target = OffscreenTarget(ctx, *size)
        frame = view.frame_count // 3
        cam = view.camera(f"follow:{scene.tracks[0].name}", frame, size[0] / size[1])
        times = []
        for _ in range(repeats + 1):
            start = time.perf_counter()
            view.draw(frame, cam, target.fbo, size)
            target.read()
            times.append((time.perf_counter() - start) * 1000.0)
        target.release()
        view.release()
    finally:
        ctx.release()
    return statistics.median(times[1:])


def run(args: argparse.Namespace) -> int:
    from realtime.model.scene import load_scene
    from realtime.render.offscreen import parse_size

    sizes = [parse_size(s, "--sizes") for s in args.sizes.split(",")]
    args.frames = max(5, min(args.frames, 110))
    scenes = [load_scene(_scene_path(name)) for name in args.scenes.split(",")]
    server = Xvfb()
    previous = os.environ.get("DISPLAY")
    os.environ["DISPLAY"] = server.display
    rows = []
    try:
        for scene in scenes:
            for size in sizes:
                rows.append((scene, size, window_case(scene, size, args)))
    finally:
        server.close()
        if previous is None:
            os.environ.pop("DISPLAY", None)
        else:
            os.environ["DISPLAY"] = previous
    print(f"app bench: window loop under Xvfb while driving, panels on, median of {args.frames} "
          f"frames after {args.warmup} warm-up frames ({os.cpu_count()} CPU cores)")
    print("frame ms: wall clock; cpu ms: the process's CPU time per frame, every thread (a "
          "shared machine inflates it far less); panels: share of frames that rebuilt them; "
          f"load average {os.getloadavg()[0]:.1f}")
    print(f"{'scene':>8} {'window':>9} {'vehicle':>9} {'frame ms':>9} {'p90 ms':>7} "
          f"{'fps':>6} {'cpu ms':>7} {'panels':>6} {'sim/wall':>8}  "
          f"{'3D view (internal resolution, tier)':<40}{'headless ms':>12}")
    headless: dict[tuple[str, tuple[int, int]], float] = {}
    for scene, size, row in rows:
        key = (scene.name, size)
        if not args.no_headless and key not in headless:
            headless[key] = headless_case(scene, size, 5)
        head = f"{headless[key]:12.1f}" if key in headless else f"{'-':>12}"
        print(f"{scene.name:>8} {size[0]:>4}x{size[1]:<4} {row['vehicle']:>9} "
              f"{row['median']:9.1f} {row['p90']:7.1f} {1000 / row['median']:6.1f} "
              f"{row['cpu']:7.1f} {row['rebuilds']:6.2f} "
              f"{row['ratio']:8.2f}  {row['state']:<40}{head}")
    for key, what in (("split", "wall"), ("split_cpu", "CPU (every thread)")):
        print(f"per-pass split, mean {what} ms per frame (each pass ends in ctx.finish(); "
              "'present' is the swap; 'panels' their rebuilds, spread over all frames):")
        names = []
        for _, _, row in rows:
            names += [n for n in row[key] if n not in names]
        print(f"{'scene':>8} {'window':>9} " + " ".join(f"{n:>9}" for n in names)
              + f" {'sum':>7}")
        for scene, size, row in rows:
            split = row[key]
            cells = " ".join(f"{split.get(n, 0.0):9.1f}" for n in names)
            print(f"{scene.name:>8} {size[0]:>4}x{size[1]:<4} {cells} "
                  f"{sum(split.values()):7.1f}")
    return 0
