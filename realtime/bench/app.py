"""``run.py bench app``: frame time of the real window loop while driving, beside headless.

For each scene (default, rough) and window size (1280x720, 960x540) it opens the
program's window on a private Xvfb server (started here; the machine's display is
not used), drives the scene's first listed vehicle (``--drive`` picks another) with a
scripted weave, panels and HUD on, and prints:

- the median and 90th percentile frame time and the fps from the median (the loop as
  the user sees it, no per-pass waits);
- the frame-time governor's state at the end: internal 3D resolution and quality tier;
- the simulated / wall-clock time ratio over the timed frames (1.00 keeps real time;
  ``--wall-clock`` runs only);
- the process's CPU time per frame (every thread, llvmpipe's included: a machine shared
  with other work inflates it far less than the wall time) and the share of frames that
  rebuilt the panels;
- a per-pass split, mean wall and CPU ms per frame, from a second run over the same
  stretch of the drive, the 3D view held where the first left it, whose passes each end
  in ``ctx.finish()`` (so its total is a little above the plain frame time); a pass
  that runs on some frames only (the panels' rebuild) is spread over all of them, so
  the passes add up to a frame.

The timed stretch is a fixed stretch of the drive whatever the frame rate: by default
each displayed frame advances the simulation by exactly ``--frame-dt`` (1 / the target
fps: the frames a loop holding the target draws), so frame ``warmup + k`` shows the same
simulated moment in every run, and a faster build times the same frames, not an earlier
stretch of the drive (which passes more cars). ``--wall-clock`` lets the wall clock
drive the simulation as in normal use (and reports the simulated / wall ratio); its
timed frames are then those whose simulated time falls in the same stretch, warm-up *
frame-dt to (warm-up + frames) * frame-dt.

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
    parser.add_argument("--frames", type=int, default=90, help="timed frames per case")
    parser.add_argument("--warmup", type=int, default=40,
                        help="frames before timing (the governor settles here)")
    parser.add_argument("--drive", default=None, help="vehicle to drive (default: the first)")
    parser.add_argument("--target-fps", type=float, default=None,
                        help="the governor's target (default: the program's, 30)")
    parser.add_argument("--frame-dt", type=float, default=None, metavar="S",
                        help="simulated seconds per displayed frame (default 1 / the target "
                        "fps); warm-up and timed frames are a fixed stretch of the drive")
    parser.add_argument("--wall-clock", action="store_true",
                        help="the wall clock drives the simulation (the timed frames are "
                        "those in the same simulated stretch; prints sim/wall)")
    parser.add_argument("--scale", type=float, default=None,
                        help="hold the 3D view at this scale of the window (0.5 to 1) and "
                        "the start tier, instead of the governor choosing")
    parser.add_argument("--display", type=int, default=None, metavar="N",
                        help="the private Xvfb server's display number (default: a free one)")
    parser.add_argument("--no-headless", action="store_true", help="skip the headless column")


class Xvfb:
    """A private X server on a free display number, big enough for the largest window."""

    def __init__(self, screen: str = "1920x1080x24", display: int | None = None) -> None:
        exe = shutil.which("Xvfb")
        if exe is None:
            from realtime.errors import RealtimeError

            raise RealtimeError("bench app needs Xvfb (Debian: apt-get install xvfb)")
        read_fd, write_fd = os.pipe()
        number = [] if display is None else [f":{display}"]
        self.proc = subprocess.Popen([exe, *number, "-displayfd", str(write_fd), "-screen", "0",
                                      screen, "-nolisten", "tcp"], pass_fds=(write_fd,),
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(write_fd)
        with os.fdopen(read_fd) as pipe:
            number = pipe.readline().strip()
        if not number:
            from realtime.errors import RealtimeError

            self.proc.wait(timeout=10)
            raise RealtimeError(f"bench app: Xvfb did not start (display :{display} in use?)")
        self.display = ":" + number

    def close(self) -> None:
        self.proc.terminate()
        self.proc.wait(timeout=10)


def _scene_path(name: str) -> Path:
    path = Path(name)
    return path if path.exists() else SCENES_DIR / name


def window_case(scene, size: tuple[int, int], args: argparse.Namespace) -> dict:
    """Time the window loop on one scene and size; returns the figures of one table row.

    The timed frames and the per-pass split's frames are the same stretch of the drive
    (see the module's docstring); ``sim`` holds the simulated time and the live car's
    position at each timed frame, so runs can be checked to have timed the same frames."""
    from realtime.render.context import open_window

    window = open_window(*size, f"bench - {scene.name}", vsync=False)
    drive = args.drive or scene.tracks[0].name
    if drive not in [t.name for t in scene.tracks]:
        drive = scene.tracks[0].name
    try:
        row = _timed_drive(window, scene, drive, args, split=False)
        # The split's drive holds the view where the timed drive's governor left it.
        split = _timed_drive(window, scene, drive, args, split=True, hold=row["hold"])
    finally:
        window.close()
    frame_ms = sorted(row["frame_ms"])
    return {"median": statistics.median(frame_ms),
            "p90": frame_ms[int(0.9 * (len(frame_ms) - 1))], "ratio": row["ratio"],
            "state": row["state"], "split": split["split"], "split_cpu": split["split_cpu"],
            "vehicle": drive, "cpu": row["cpu"], "rebuilds": row["rebuilds"],
            "frames": len(frame_ms), "sim": row["sim"], "split_sim": split["sim"],
            "split_state": split["state"]}


def frame_dt(args: argparse.Namespace) -> float:
    """Simulated seconds per displayed frame: ``--frame-dt``, else 1 / the target fps."""
    from realtime.render.governor import DEFAULT_TARGET_FPS

    return args.frame_dt or 1.0 / (args.target_fps or DEFAULT_TARGET_FPS)


class _Stretch:
    """The bench's frame trace (the loop calls ``frame`` as each frame has drawn, before
    its swap): stamps every frame's end, records the timed frames' simulated time and the
    live car's position, and ends the run after the stretch.

    A frame is timed when it is frame ``warmup + 1`` to ``warmup + frames`` (fixed
    steps), or when its simulated time falls in ``(t0, t1]`` (the wall clock); its time
    is from the end of the frame before to its own end, its swap before it included."""

    def __init__(self, app, args: argparse.Namespace, dt: float, split: bool) -> None:
        self.app, self.args, self.split = app, args, split
        self.t0, self.t1 = args.warmup * dt, (args.warmup + args.frames) * dt
        self.timer = app.view.renderer.timer
        self.stamps: list[tuple[float, float, int]] = []  # wall, CPU, panel rebuilds
        self.sim: list[tuple[float, float, float]] = []
        self.sim0 = 0.0
        self.drawn = 0

    def _timed(self) -> bool:
        if self.args.wall_clock:
            return self.app.sim_time > self.t0 + 1e-9
        return self.drawn > self.args.warmup

    def frame(self, drawn: int, counts, mouse, mode: str) -> None:
        app = self.app
        self.drawn += 1
        stamp = (time.perf_counter(), time.process_time(), getattr(app.ui, "rebuilds", 0))
        if not self._timed():
            self.stamps = [stamp]  # the frame before the first timed one
            self.sim0 = app.sim_time
            if self.split:
                self.timer.enabled = True
                self.timer.reset()
            return
        self.stamps.append(stamp)
        car = app.live
        self.sim.append((app.sim_time, car.x if car else 0.0, car.y if car else 0.0))
        done = app.sim_time >= self.t1 - 1e-9 if self.args.wall_clock \
            else len(self.sim) >= self.args.frames
        if done:
            app.state.quit = True  # the loop ends after this frame's swap

    def close(self) -> None:
        pass


def _timed_drive(window, scene, drive: str, args: argparse.Namespace, split: bool,
                 hold: tuple[float, int] | None = None) -> dict:
    """One drive from the start in ``window``: the warm-up, then the timed stretch (with
    per-pass waits when ``split``). ``hold``: the governor's (scale, tier index) to hold
    instead of ``--scale``."""
    from realtime.app.input import ControlScript
    from realtime.app.loop import App

    dt = frame_dt(args)
    app = App(window, scene, script=ControlScript.parse(SCRIPT, "bench"), drive=drive)
    try:
        scaled = getattr(app, "scaled", None)  # absent: a build before the governor
        if scaled is not None and args.target_fps:
            scaled.governor.set_target_fps(args.target_fps)
        if scaled is not None and (args.scale or hold):
            governor = scaled.governor
            scale, tier = hold or (min(max(args.scale, 0.5), 1.0), governor.tier_index)
            governor.scale = governor.min_scale = scale
            governor.tier_index = tier
            governor.frame = lambda ms: False  # held: neither scale nor tier moves
        stretch = app.trace = _Stretch(app, args, dt, split)
        app.run(fixed_frame_dt=None if args.wall_clock else dt)
        timer = app.view.renderer.timer
        if split:
            timer.stop()
            timer.enabled = False
            # The first kept frame holds only the swap of the frame before the stretch.
            del timer.frames[:1], timer.cpu_frames[:1]
        stamps, sim = stretch.stamps, stretch.sim
        n = len(stamps) - 1
        wall = stamps[-1][0] - stamps[0][0]
        state = scaled.describe() if scaled is not None else f"{size_of(window)} -"
        held = (scaled.governor.scale, scaled.governor.tier_index) if scaled is not None \
            else None
        return {"frame_ms": [(stamps[i + 1][0] - stamps[i][0]) * 1000.0 for i in range(n)],
                "sim": sim, "state": state, "hold": held,
                "cpu": (stamps[-1][1] - stamps[0][1]) * 1000.0 / n,
                "rebuilds": (stamps[-1][2] - stamps[0][2]) / n,
                "ratio": (sim[-1][0] - stretch.sim0) / wall if args.wall_clock else None,
                "split": _means(timer.frames) if split else {},
                "split_cpu": _means(getattr(timer, "cpu_frames", [])) if split else {}}
    finally:
        app.close()


def size_of(window) -> str:
    w, h = window.framebuffer_size
    return f"{w}x{h}"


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
    args.frames = max(5, args.frames)
    args.warmup = max(1, args.warmup)
    scenes = [load_scene(_scene_path(name)) for name in args.scenes.split(",")]
    server = Xvfb(display=args.display)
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
    dt = frame_dt(args)
    stretch = (f"the drive's simulated {args.warmup * dt:.2f} to "
               f"{(args.warmup + args.frames) * dt:.2f} s")
    if args.wall_clock:
        stretch += " on the wall clock"
    else:
        stretch += f", {args.frames} frames of {dt * 1000:.1f} ms simulated each"
    print(f"app bench: window loop under Xvfb while driving, panels on, median frame over "
          f"{stretch} ({os.cpu_count()} CPU cores)")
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
        ratio = "-" if row["ratio"] is None else f"{row['ratio']:.2f}"
        print(f"{scene.name:>8} {size[0]:>4}x{size[1]:<4} {row['vehicle']:>9} "
              f"{row['median']:9.1f} {row['p90']:7.1f} {1000 / row['median']:6.1f} "
              f"{row['cpu']:7.1f} {row['rebuilds']:6.2f} "
              f"{ratio:>8}  {row['state']:<40}{head}")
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
