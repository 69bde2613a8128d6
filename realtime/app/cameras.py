"""Interactive cameras: chase (sprung behind the selected vehicle), orbit, top-down, scene.

Each controller is updated explicitly with ``update(dt, target)`` (no clock is read) and
returns a :class:`realtime.render.camera.View` from ``view()``. The chase camera is a
critically damped spring on position and heading, so it lags and settles like a camera
car instead of being bolted to the vehicle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from realtime.model.conventions import wrap_angle
from realtime.model.scene import Camera
from realtime.render.camera import View, top_view

MODES = ("chase", "orbit", "top", "scene")


def _spring(value: np.ndarray, velocity: np.ndarray, goal: np.ndarray, omega: float,
            dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Critically damped spring step (exact for constant goal), any shape."""
    x = value - goal
    exp = math.exp(-omega * dt)
    temp = (velocity + omega * x) * dt
    return goal + (x + temp) * exp, (velocity - omega * temp) * exp


def heading_of(transform: np.ndarray) -> float:
    forward = transform[:3, 1]
    return math.atan2(-forward[0], forward[1])


@dataclass
class ChaseCamera:
    """Behind and above the target, sprung; ``stiffness`` in 1/s."""

    distance: float = 9.0
    height: float = 3.0
    look_ahead: float = 4.0
    stiffness: float = 4.0
    fov_deg: float = 55.0
    _pos: np.ndarray | None = None
    _vel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _heading: float = 0.0
    _heading_vel: float = 0.0

    def reset(self, target: np.ndarray) -> None:
        self._pos = target[:3, 3].copy()
        self._vel = np.zeros(3)
        self._heading = heading_of(target)
        self._heading_vel = 0.0

    def update(self, dt: float, target: np.ndarray) -> None:
        if self._pos is None:
            self.reset(target)
            return
        goal_heading = heading_of(target)
        # Spring the heading on the short way round.
        unwrapped = self._heading + wrap_angle(goal_heading - self._heading)
        h, hv = _spring(np.array(self._heading), np.array(self._heading_vel),
                        np.array(unwrapped), self.stiffness * 0.8, dt)
        self._heading, self._heading_vel = float(h), float(hv)
        self._pos, self._vel = _spring(self._pos, self._vel, target[:3, 3],
                                       self.stiffness * 1.6, dt)

    def view(self) -> View:
        pos = np.zeros(3) if self._pos is None else self._pos
        fwd = np.array([-math.sin(self._heading), math.cos(self._heading), 0.0])
        eye = pos - fwd * self.distance + np.array([0.0, 0.0, self.height])
        target = pos + fwd * self.look_ahead + np.array([0.0, 0.0, 0.7])
        return View(tuple(eye), tuple(target), fov_deg=self.fov_deg)


@dataclass
class OrbitCamera:
    """Turntable around a point: drag to orbit, scroll to zoom, follows a target if given."""

    target: np.ndarray = field(default_factory=lambda: np.zeros(3))
    azimuth: float = math.radians(-30.0)
    elevation: float = math.radians(30.0)
    distance: float = 40.0
    fov_deg: float = 50.0
    follow: bool = True

    def update(self, dt: float, target: np.ndarray | None) -> None:
        if self.follow and target is not None:
            self.target = target[:3, 3].copy()

    def orbit(self, d_azimuth: float, d_elevation: float) -> None:
        self.azimuth = wrap_angle(self.azimuth + d_azimuth)
        self.elevation = float(np.clip(self.elevation + d_elevation, math.radians(3),
                                       math.radians(89)))

    def zoom(self, factor: float) -> None:
        self.distance = float(np.clip(self.distance * factor, 2.0, 2000.0))

    def view(self) -> View:
        ce = math.cos(self.elevation)
        offset = self.distance * np.array([-math.sin(self.azimuth) * ce,
                                           -math.cos(self.azimuth) * ce, math.sin(self.elevation)])
        return View(tuple(self.target + offset), tuple(self.target), fov_deg=self.fov_deg,
                    near=max(self.distance / 400, 0.05))


@dataclass
class TopDownCamera:
    """Straight down over the target (or the whole take), north up."""

    height: float = 60.0
    fov_deg: float = 45.0
    center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    follow: bool = True
    covered: float = 0.0  # share of the window's rows under the timeline (set by the app)

    def update(self, dt: float, target: np.ndarray | None) -> None:
        if self.follow and target is not None:
            self.center = target[:3, 3].copy()

    def zoom(self, factor: float) -> None:
        self.height = float(np.clip(self.height * factor, 5.0, 3000.0))

    def view(self) -> View:
        """Looking down at the target, which sits in the middle of the rows that show
        (``covered``: the share of the window's rows the timeline covers at the bottom)."""
        shift = self.covered * self.height * math.tan(math.radians(self.fov_deg) / 2)
        c = np.asarray(self.center, float) - (0.0, shift, 0.0)
        return View((c[0], c[1], c[2] + self.height), tuple(c), fov_deg=self.fov_deg,
                    near=max(self.height / 400, 0.05), up=(0.0, 1.0, 0.0))


class CameraRig:
    """The active camera mode and the controllers behind it."""

    def __init__(self, scene_cameras: list[Camera], overview_points: np.ndarray) -> None:
        self.chase = ChaseCamera()
        self.orbit = OrbitCamera()
        self.top = TopDownCamera()
        self.scene_cameras = list(scene_cameras)
        self.scene_index = 0
        self.mode = "chase"
        whole = top_view(overview_points)
        self.top.height = float(whole.eye[2] - whole.target[2])
        self.orbit.distance = max(self.top.height * 0.5, 15.0)

    def set_mode(self, mode: str) -> None:
        if mode not in MODES:
            raise ValueError(f"camera mode {mode!r}; expected one of {MODES}")
        if mode == "scene" and not self.scene_cameras:
            mode = "orbit"
        self.mode = mode

    def cycle(self) -> None:
        """Next camera: chase, orbit, top, then every scene camera in turn, then chase."""
        if self.mode == "scene" and self.scene_index + 1 < len(self.scene_cameras):
            self.scene_index += 1
            return
        modes = [m for m in MODES if m != "scene" or self.scene_cameras]
        self.mode = modes[(modes.index(self.mode) + 1) % len(modes)]
        if self.mode == "scene":
            self.scene_index = 0

    def choose(self, name: str) -> None:
        """Switch to a mode or a scene camera by name; RealtimeError lists the names."""
        names = [c.name for c in self.scene_cameras]
        if name in MODES and name != "scene":
            self.set_mode(name)
        elif name in names:
            self.mode, self.scene_index = "scene", names.index(name)
        else:
            from realtime.errors import RealtimeError

            raise RealtimeError(f"no camera {name!r}; cameras: "
                                f"{', '.join([m for m in MODES if m != 'scene'] + names)}")

    def describe(self) -> str:
        """``chase``, ``orbit``, ``top`` or ``scene:NAME``."""
        if self.mode == "scene":
            return f"scene:{self.scene_cameras[self.scene_index % len(self.scene_cameras)].name}"
        return self.mode

    def update(self, dt: float, target: np.ndarray | None) -> None:
        if target is not None:
            self.chase.update(dt, target)
        self.orbit.update(dt, target)
        self.top.update(dt, target)

    def view(self) -> View:
        if self.mode == "chase":
            return self.chase.view()
        if self.mode == "orbit":
            return self.orbit.view()
        if self.mode == "top":
            return self.top.view()
        cam = self.scene_cameras[self.scene_index % len(self.scene_cameras)]
        return View(cam.position, cam.target, fov_deg=cam.fov_deg)
