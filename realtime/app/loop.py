"""The window program's frame loop: poll input -> fixed-step update -> upload -> draw -> swap.

Updates run at a fixed rate (``FIXED_DT``) from :class:`realtime.app.simclock.SimClock`,
which keeps simulated time with the wall clock at any frame rate (the HUD says when it
cannot). The 3D view draws through :class:`realtime.render.quality.ScaledView`, whose
governor holds the frame-time target by the view's internal resolution and quality
tier; panels draw at the window's resolution. Modes:

- ``play``: the take plays (play/pause, scrub, loop); every vehicle follows its solve.
- ``drive``: the selected vehicle is driven live (keyboard, gamepad or a script) while
  the others keep playing their tracks.

The loop never computes motion itself: solved tracks come from the solver, the live car
from :class:`realtime.capture.drive.LiveVehicle`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from realtime.app.cameras import CameraRig
from realtime.app.input import Controls, ControlScript, GlfwInputPoller
from realtime.app.simclock import FIXED_DT, SimClock
from realtime.capture.drive import LiveVehicle
from realtime.model.scene import Scene
from realtime.render.context import Window
from realtime.render.frames import FramePose
from realtime.render.quality import ScaledView, tier_named
from realtime.render.sceneview import SceneView
from realtime.solver.scene import solve_scene

TRAIL_COLOR = (0.35, 1.0, 0.45, 0.95)


@dataclass
class Playback:
    """Take playhead: time in seconds, playing, looping, rate."""

    duration: float
    fps: float
    time: float = 0.0
    playing: bool = True
    loop: bool = True
    rate: float = 1.0

    @property
    def frame(self) -> int:
        return int(math.floor(self.time * self.fps + 1e-9))

    @property
    def last_frame(self) -> int:
        return int(math.floor(self.duration * self.fps + 1e-9))

    def step(self, dt: float) -> None:
        if not self.playing:
            return
        self.time += dt * self.rate
        if self.time > self.duration:
            if self.loop and self.duration > 0:
                self.time %= self.duration
            else:
                self.time, self.playing = self.duration, False

    def scrub(self, frame: int) -> None:
        self.time = min(max(frame, 0), self.last_frame) / self.fps


@dataclass
class RunResult:
    """What a run did: frames drawn, simulated time, and the live vehicle's last state."""

    frames: int
    sim_time: float
    fps: float
    live: dict | None = None
    screenshot: str | None = None
    view: str = ""  # the 3D view at the end: internal resolution and quality tier
    sim_ratio: float = 1.0  # simulated / wall time over the last seconds (1 = real time)


@dataclass
class AppState:
    mode: str = "play"
    selected: int = 0
    show_paths: bool = True
    show_keys: bool = True
    show_ui: bool = True
    quit: bool = False
    fps: float = 0.0
    frame_ms: list[float] = field(default_factory=list)


class App:
    """The interactive program on one scene, in an already open window."""

    def __init__(self, window: Window, scene: Scene, *, script: ControlScript | None = None,
                 drive: str | None = None, ui: bool = True,
                 clock: Callable[[], float] | None = None, target_fps: float | None = None,
                 tier: str | None = None) -> None:
        self.window = window
        self.ctx = window.ctx
        self.scene = scene
        self.view = SceneView(self.ctx, scene, solve_scene(scene))
        # The 3D view's frame-time governor (tier: None = from the GL renderer string).
        self.scaled = ScaledView(self.ctx, self.view.renderer, target_fps,
                                 tier_named(tier) if tier else None)
        self.sim_clock = SimClock()
        self.state = AppState()
        self.playback = Playback(duration=(self.view.frame_count - 1) / scene.fps, fps=scene.fps)
        self.cameras = CameraRig(scene.cameras, self.view.frames.positions())
        self.script = script
        self.poller = GlfwInputPoller(window.handle)
        self.controls = Controls()
        self.live: LiveVehicle | None = None
        self.sim_time = 0.0
        self.clock = clock or time.perf_counter
        self.ui = None
        if ui:
            from realtime.app.ui import Ui

            self.ui = Ui(self)
        if drive is not None:
            self.select(self._track_index(drive))
            self.start_drive()
        self.cameras.chase.reset(self.view.frames.pose(0).chassis[self.state.selected])

    # -- actions (called by the UI and hotkeys) -----------------------------------------

    def _track_index(self, name: str) -> int:
        names = [t.name for t in self.scene.tracks]
        if name not in names:
            from realtime.errors import RealtimeError

            raise RealtimeError(f"no vehicle {name!r} to drive; vehicles: {', '.join(names)}")
        return names.index(name)

    def select(self, index: int) -> None:
        if self.state.mode == "drive":
            self.stop_drive()
        self.state.selected = index % len(self.scene.tracks)
        self.view.selected = self.state.selected
        self.view.refresh_overlays(self.state.show_paths, self.state.show_keys)
        self.cameras.chase.reset(self.current_pose().chassis[self.state.selected])

    def start_drive(self) -> None:
        """Take over the selected vehicle where it is now; the others keep playing."""
        i = self.state.selected
        track = self.scene.tracks[i]
        frame = self.view.frames.clamp(self.playback.frame)
        self.live = LiveVehicle.from_motion(track.rig, self.view.motions[i], frame,
                                            terrain=self.scene.terrain)
        self.poller.mapper.reset_state(reverse=self.live.reverse)
        self.state.mode = "drive"
        self.playback.playing = True

    def stop_drive(self) -> None:
        self.live = None
        self.state.mode = "play"
        self.renderer_lines_clear()

    def renderer_lines_clear(self) -> None:
        self.view.renderer.set_lines("live", np.zeros((0, 2, 3)), np.zeros((0, 2, 4)))

    # -- the four sections: poll, update, upload, draw ----------------------------------

    def poll(self, frame_dt: float) -> Controls:
        import glfw

        glfw.poll_events()
        if self.script is not None:
            return self.script.at(self.sim_time)
        keyboard = self.ui is None or not self.ui.wants_keyboard()
        return self.poller.poll(frame_dt, keyboard=keyboard and self.state.mode == "drive")

    def update(self, dt: float, controls: Controls) -> None:
        """One fixed step: playhead, live vehicle. Never draws (cameras follow per frame)."""
        self.sim_time += dt
        self.playback.step(dt)
        if self.live is not None:
            if controls.reset:
                self.live.reset()
            self.live.step(controls, dt)

    def follow(self, dt: float) -> None:
        """Cameras follow the focus once per displayed frame (their springs are exact for
        any step), so the live car's pose is computed once a frame, not once a step."""
        if dt > 0:
            self.cameras.update(dt, self.focus_transform())

    def current_pose(self) -> FramePose:
        pose = self.view.frames.pose(self.playback.frame)
        if self.live is None:
            return pose
        motion = self.live_motion
        i = self.state.selected
        body, chassis, wheels = pose.body.copy(), pose.chassis.copy(), pose.wheels.copy()
        flags = pose.limit_flags.copy()
        body[i], chassis[i], wheels[i] = motion.body[0], motion.chassis[0], motion.wheels[0]
        flags[i] = motion.limit_flags[0]
        return replace(pose, body=body, chassis=chassis, wheels=wheels, limit_flags=flags)

    def focus_transform(self) -> np.ndarray:
        if self.live is not None:
            return self.live_motion.chassis[0]
        return self.view.frames.pose(self.playback.frame).chassis[self.state.selected]

    @property
    def live_motion(self):
        if self.live is None:
            raise RuntimeError("not driving")
        cached = getattr(self, "_live_cache", None)
        if cached is None or cached[0] != self.live.sample_count or cached[1] is not self.live:
            self._live_cache = (self.live.sample_count, self.live, self.live.motion())
        return self._live_cache[2]

    def upload(self) -> None:
        self.view.renderer.upload(self.current_pose())
        if self.live is not None:
            traj = self.live.trajectory()
            xy = np.stack([traj.x, traj.y], axis=1)[-2400:]
            # Every 4th sample (30 Hz) and the newest: a quarter of the welding per frame.
            xy = xy[np.r_[np.arange(0, len(xy) - 1, 4), len(xy) - 1]] if len(xy) else xy
            if len(xy) > 1:
                z = self.live_motion.contact[0, 2:4, 2].mean() + 0.1
                pts = np.c_[xy, np.full(len(xy), z)]
                segs = np.stack([pts[:-1], pts[1:]], axis=1)
                self.view.renderer.set_lines("live", segs, np.tile(TRAIL_COLOR, (len(segs), 1)))

    def draw(self) -> None:
        size = self.window.framebuffer_size
        if size[0] < 1 or size[1] < 1:
            return
        self.scaled.draw(self.cameras.view(), self.ctx.screen, size)
        if self.ui is not None and self.state.show_ui:
            self.ui.draw()
        self.view.renderer.timer.lap("panels")

    def screenshot(self, path: str | Path) -> str:
        from PIL import Image

        width, height = self.window.framebuffer_size
        data = self.ctx.screen.read(viewport=(0, 0, width, height), components=3, alignment=1)
        _ = self.ctx.error  # reading the default framebuffer flags a harmless read-buffer error
        image = np.frombuffer(data, np.uint8).reshape(height, width, 3)[::-1]
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(image).save(path)
        return str(path)

    # -- loop ---------------------------------------------------------------------------

    def run(self, frames_limit: int | None = None, screenshot: str | Path | None = None,
            fixed_frame_dt: float | None = None) -> RunResult:
        """Run until the window closes (or ``frames_limit`` frames); return what happened.

        ``fixed_frame_dt`` makes each displayed frame advance exactly that much time
        (deterministic smoke tests); otherwise the wall clock drives the accumulator.
        """
        clock = self.sim_clock
        last = self.clock()
        drawn = 0
        shot = None
        started = last
        timer = self.view.renderer.timer  # per-pass laps; no-ops unless a benchmark asks
        while not self.window.should_close() and not self.state.quit:
            timer.start()
            now = self.clock()
            wall_dt, last = now - last, now
            frame_dt = fixed_frame_dt if fixed_frame_dt is not None else wall_dt
            if drawn:
                self.scaled.frame(wall_dt * 1000.0)  # the governor sees real frame times
            controls = self.poll(frame_dt)
            self.controls = controls
            steps = clock.advance(frame_dt)
            for _ in range(steps):
                self.update(FIXED_DT, controls)
            self.follow(steps * FIXED_DT)
            timer.lap("update")
            self.upload()
            self.draw()
            drawn += 1
            self._count_fps(frame_dt)
            if frames_limit is not None and drawn >= frames_limit:
                if screenshot is not None:
                    shot = self.screenshot(screenshot)
                self.window.swap()
                break
            self.window.swap()
            timer.lap("present")
        elapsed = self.clock() - started
        return RunResult(frames=drawn, sim_time=self.sim_time,
                         fps=drawn / elapsed if elapsed > 0 else 0.0,
                         live=self.live_state(), screenshot=shot,
                         view=self.scaled.describe(), sim_ratio=self.sim_clock.ratio)

    def _count_fps(self, frame_dt: float) -> None:
        times = self.state.frame_ms
        times.append(frame_dt * 1000.0)
        if len(times) > 120:
            del times[: len(times) - 120]
        mean = sum(times) / len(times)
        self.state.fps = 1000.0 / mean if mean > 0 else 0.0

    def live_state(self) -> dict | None:
        if self.live is None:
            return None
        car = self.live
        traj = car.trajectory()
        return {
            "name": car.name, "x": car.x, "y": car.y, "heading": car.psi, "speed": car.speed,
            "steer": car.steer, "start": [float(traj.x[0]), float(traj.y[0]),
                                          float(traj.psi[0])],
            "max_abs_speed": float(np.max(np.abs(traj.speed))),
            "max_abs_steer": float(np.max(np.abs(traj.steer))),
            "limit_speed": car.limits.max_speed, "limit_steer": car.limits.max_steer,
        }

    def close(self) -> None:
        if self.ui is not None:
            self.ui.shutdown()
        self.scaled.release()
        self.view.release()
