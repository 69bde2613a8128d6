"""Live driving: a kinematic bicycle driven by per-frame controls under its rig's limits.

:class:`LiveVehicle` is what the user drives in the window. Each :meth:`LiveVehicle.step`
advances the zero rig (rear-axle reference, no lateral slip, exact circular arc per step,
all from :mod:`realtime.solver.kinematics`, the solver's own) from a controls snapshot and
the slope of the terrain under the car, keeping ``|v| <= max_speed``, acceleration
within ``max_accel``, braking within ``max_brake``, ``|steer| <= max_steer`` and the
steering rate within ``max_steer_rate``. It records every sample (time, x, y, heading,
speed, steer, pedals, gear, active limits) so the capture step can fit driver keys to the
drive.
:meth:`LiveVehicle.motion` returns the current frame as a one-frame Motion: the solver's
ground and wheel stages on the current sample, and its secondary springs carried from
sample to sample, so the live car follows the terrain and pitches and rolls like a solved
one at a cost independent of how long it has been driven.

Where a rig sets no limit, a live driver still needs a car that feels like one; see
:class:`DriveSettings` for the defaults used then. No GL, no window: controls are any
object with the fields of ``realtime.app.input.Controls``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, Protocol

import numpy as np

from realtime.model.conventions import KMH
from realtime.model.motion import Motion
from realtime.model.rig import Rig
from realtime.model.transforms import rot_x
from realtime.solver.kinematics import NO_LIMIT, advance, clamp_speed, clamp_steer, slope_accel
from realtime.solver.rigarrays import RigArrays
from realtime.solver.secondary import channel_scales, spring_advance, spring_matrix

if TYPE_CHECKING:
    from realtime.terrain import Terrain


class DriverControls(Protocol):
    """The fields :meth:`LiveVehicle.step` reads (``realtime.app.input.Controls`` has them)."""

    throttle: float  # 0..1
    brake: float  # 0..1
    steer: float  # -1..1, +1 = full left
    handbrake: bool
    reverse: bool  # reverse gear selected
    reset: bool


@dataclass(frozen=True)
class DriveSettings:
    """How the live car feels, and the limits it uses where its rig sets none."""

    default_max_speed_kmh: float = 180.0
    default_accel: float = 3.5  # m/s^2, about 0-100 km/h in 8 s
    default_brake: float = 8.0  # m/s^2, a firm stop on dry tarmac
    lock_to_lock_s: float = 0.8  # steering rate when the rig sets none: full left to full right
    reverse_max_speed_kmh: float = 30.0  # reverse gear tops out here (or at max_speed if lower)
    rolling_resistance: float = 0.15  # m/s^2 while rolling: coast-down
    drag: float = 4e-4  # 1/m: aerodynamic deceleration drag * v^2
    lateral_grip: float = 8.0  # m/s^2: steering is limited to atan(L * grip / v^2); inf = off
    handbrake_fraction: float = 0.6  # handbrake deceleration as a fraction of the brake limit
    standstill: float = 0.02  # m/s: below this a car without throttle stands still

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not value >= 0 or (value == 0 and f.name not in ("rolling_resistance", "drag")):
                raise ValueError(f"DriveSettings.{f.name} must be > 0, got {value!r}")


@dataclass(frozen=True)
class DriveLimits:
    """The limits a live car obeys, in SI units, resolved from a rig and settings."""

    max_speed: float  # m/s forwards
    max_reverse_speed: float  # m/s backwards
    accel: float  # m/s^2
    brake: float  # m/s^2
    max_steer: float  # rad
    steer_rate: float  # rad/s
    wheelbase: float  # m

    @staticmethod
    def resolve(rig: Rig, settings: DriveSettings) -> DriveLimits:
        s = settings
        max_speed = rig.max_speed if math.isfinite(rig.max_speed) else s.default_max_speed_kmh * KMH
        max_steer = rig.max_steer  # one steering default for driving and solving
        rate = rig.max_steer_rate
        if not math.isfinite(rate):
            rate = 2.0 * max_steer / s.lock_to_lock_s
        return DriveLimits(
            max_speed=max_speed,
            max_reverse_speed=min(max_speed, s.reverse_max_speed_kmh * KMH),
            accel=rig.max_accel if math.isfinite(rig.max_accel) else s.default_accel,
            brake=rig.max_brake if math.isfinite(rig.max_brake) else s.default_brake,
            max_steer=max_steer,
            steer_rate=rate,
            wheelbase=rig.dimensions.wheelbase,
        )


# Columns of the recorded history.
_T, _X, _Y, _PSI, _V, _STEER, _THROTTLE, _BRAKE, _HANDBRAKE, _REVERSE, _FLAGS = range(11)
_COLUMNS = 11


@dataclass(frozen=True)
class Trajectory:
    """A recorded drive, one entry per sample; shapes (N,). Heading is unwrapped."""

    time: np.ndarray
    x: np.ndarray
    y: np.ndarray
    psi: np.ndarray  # rad, 0 faces +Y, counter-clockwise positive
    speed: np.ndarray  # m/s along the heading, negative backwards
    steer: np.ndarray  # rad bicycle steering angle, > 0 left
    throttle: np.ndarray
    brake: np.ndarray
    handbrake: np.ndarray  # bool
    reverse: np.ndarray  # bool: reverse gear selected
    limit_flags: np.ndarray  # int: LIMIT_* bits active on the step that ended here

    def __len__(self) -> int:
        return len(self.time)

    @property
    def duration(self) -> float:
        return float(self.time[-1] - self.time[0]) if len(self.time) else 0.0


class LiveVehicle:
    """One vehicle driven live; ``step`` it at a fixed rate, draw ``motion()``.

    ``start`` is ``(x, y, heading)`` of the rear-axle centre (m, m, rad); ``speed`` and
    ``steer`` let a drive take over a moving car (see :meth:`from_motion`); ``time`` is
    the take time of the first sample, so a recording lines up with the other tracks.
    """

    def __init__(
        self,
        rig: Rig,
        start: tuple[float, float, float] = (0.0, 0.0, 0.0),
        terrain: Terrain | None = None,
        *,
        speed: float = 0.0,
        steer: float = 0.0,
        time: float = 0.0,
        wheel_spin: np.ndarray | None = None,
        settings: DriveSettings | None = None,
        name: str | None = None,
    ) -> None:
        self.rig = rig
        self.terrain = terrain
        self.name = name or rig.name
        self.settings = settings or DriveSettings()
        self.limits = DriveLimits.resolve(rig, self.settings)
        arrays = RigArrays.from_rigs([rig])
        self._arrays = arrays
        self._spring_limit, self._spring_ref = channel_scales(rig)
        self._spring_dt = 1.0 / 120.0
        self._spring_m = spring_matrix(rig, self._spring_dt)
        self._wheel_xy = [(float(w[0]), float(w[1])) for w in arrays.wheel_rest[0]]
        self._wheel_radius = [float(r) for r in arrays.wheel_radius[0]]
        x, y, psi = (float(v) for v in start)
        if not all(math.isfinite(v) for v in (x, y, psi, speed, steer, time)):
            raise ValueError(f"LiveVehicle start must be finite, got {start}, {speed}, {steer}")
        steer = max(-self.limits.max_steer, min(self.limits.max_steer, float(steer)))
        spin = np.zeros(4) if wheel_spin is None else np.asarray(wheel_spin, float).copy()
        self._start = (x, y, psi, float(speed), steer, float(time), spin.copy())
        self._buf = np.empty((1024, _COLUMNS))
        self._probe_x, self._probe_y = np.zeros(2), np.zeros(2)
        self.reset()

    @classmethod
    def from_motion(cls, rig: Rig, motion: Motion, frame: int, terrain: Terrain | None = None,
                    settings: DriveSettings | None = None) -> LiveVehicle:
        """Take over a solved vehicle at ``frame``: same place, heading, speed and steer."""
        if not 0 <= frame < motion.frame_count:
            last = motion.frame_count - 1
            raise ValueError(f"frame {frame} is outside {motion.name}'s frames 0..{last}")
        car = cls(
            rig,
            (*motion.zero_xy[frame], motion.heading[frame]),
            terrain,
            speed=float(motion.speed[frame]),
            steer=float(motion.steer[frame]),
            time=float(motion.time[frame]),
            wheel_spin=motion.wheel_spin[frame],
            settings=settings,
            name=motion.name,
        )
        car.reverse = bool(motion.speed[frame] < 0)
        return car

    def reset(self) -> None:
        """Back to the start pose and speed; the recording starts again."""
        x, y, psi, speed, steer, time, spin = self._start
        self.x, self.y, self.psi, self.speed, self.steer, self.time = x, y, psi, speed, steer, time
        self.reverse = speed < 0
        self.limit_flags = 0
        self.wheel_spin = spin.copy()
        self._count = 0
        self._spring = np.zeros((3, 2))  # pitch, roll, yaw: (angle, rate)
        self._angles = np.zeros(3)
        self._spring_at = -1  # last sample the springs have seen
        self._accel = 0.0
        self._record(0.0, 0.0, False)

    # -- stepping ---------------------------------------------------------------------

    def step(self, controls: DriverControls, dt: float) -> None:
        """Advance by ``dt`` seconds under ``controls`` (use a fixed ``dt``, e.g. 1/120).

        Steering and speed go through the clamps of :mod:`realtime.solver.kinematics` and
        the pose through its exact arc step, the same functions the zero rig uses.
        """
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"LiveVehicle.step: dt must be a finite time > 0 s, got {dt!r}")
        if controls.reset:
            self.reset()
            return
        lim = self.limits
        throttle = min(max(float(controls.throttle), 0.0), 1.0)
        brake = min(max(float(controls.brake), 0.0), 1.0)
        v0, steer0 = self.speed, self.steer
        steer, steer_bits = clamp_steer(self._steer_target(controls, v0), steer0,
                                        lim.max_steer, lim.steer_rate, dt)
        v, speed_bits = self._next_speed(controls, throttle, brake, dt)
        self.x, self.y, self.psi, distance, kappa = advance(
            self.x, self.y, self.psi, v0, v, steer0, steer, lim.wheelbase, dt)
        self.speed, self.steer = v, steer
        self.time += dt
        self.reverse = bool(controls.reverse)
        self.limit_flags = steer_bits | speed_bits
        # Each wheel rolls the distance its own contact travels (rigid body, yaw kappa*ds).
        spin = self.wheel_spin
        for w, ((wx, wy), r) in enumerate(zip(self._wheel_xy, self._wheel_radius, strict=True)):
            along_w = 1.0 + kappa * wx
            spin[w] += distance * math.copysign(math.hypot(along_w, kappa * wy), along_w) / r
        self._record(throttle, brake, bool(controls.handbrake))

    def _steer_target(self, controls: DriverControls, speed: float) -> float:
        """The angle the driver asks for: the stick times full lock, less at speed where the
        tyres could not hold the turn (``lateral_grip``)."""
        lim, s = self.limits, self.settings
        allowed = lim.max_steer
        if math.isfinite(s.lateral_grip) and speed != 0.0:
            allowed = min(allowed, math.atan(lim.wheelbase * s.lateral_grip / (speed * speed)))
        return min(max(float(controls.steer), -1.0), 1.0) * allowed

    def _next_speed(self, controls: DriverControls, throttle: float, brake: float,
                    dt: float) -> tuple[float, int]:
        """Signed speed after ``dt`` and the bits of the speed limits it lies on.

        The engine pushes towards the selected gear; brakes, handbrake, rolling resistance
        and drag resist the motion; gravity along the slope under the car slows it
        climbing and speeds it up descending, but never rolls a stopped car. The result is
        then clamped to the car's speed, acceleration and braking limits.
        """
        lim, s = self.limits, self.settings
        v0 = self.speed
        if abs(v0) <= s.standstill and throttle <= 0.0:
            return 0.0, 0
        gear = -1.0 if controls.reverse else 1.0
        engine = 0.0 if controls.handbrake else gear * throttle * lim.accel
        pushed = v0 + engine * dt
        direction = math.copysign(1.0, pushed if pushed != 0.0 else (v0 if v0 != 0 else gear))
        resist = brake * lim.brake
        if controls.handbrake:
            resist += s.handbrake_fraction * lim.brake
        resist = min(resist, lim.brake) + s.rolling_resistance + s.drag * v0 * v0
        along = self._slope_accel() * direction - resist
        wanted = max(abs(pushed) + along * dt, 0.0)
        if v0 != 0.0 and direction * v0 < 0.0:
            # The gear is against the motion: brake to a stop first, then pull away.
            stopped, bits = clamp_speed(abs(v0), 0.0, NO_LIMIT, lim.accel, lim.brake, dt)
            return math.copysign(stopped, v0), bits
        top = lim.max_speed if direction > 0 else lim.max_reverse_speed
        speed, bits = clamp_speed(abs(v0), wanted, top, lim.accel, lim.brake, dt)
        return direction * speed, bits

    def _slope_accel(self) -> float:
        """Gravity along the heading (m/s^2) from the terrain's height at the two axles."""
        if self.terrain is None:
            return 0.0
        wb = self.limits.wheelbase
        fx, fy = -math.sin(self.psi), math.cos(self.psi)
        self._probe_x[0], self._probe_y[0] = self.x + fx * wb, self.y + fy * wb
        self._probe_x[1], self._probe_y[1] = self.x, self.y
        ahead, behind = self.terrain.height(self._probe_x, self._probe_y)
        return slope_accel(float(ahead), float(behind), wb)

    def _record(self, throttle: float, brake: float, handbrake: bool) -> None:
        if self._count == len(self._buf):
            grown = np.empty((2 * len(self._buf), _COLUMNS))
            grown[: self._count] = self._buf
            self._buf = grown
        row = self._buf[self._count]
        row[_T], row[_X], row[_Y], row[_PSI] = self.time, self.x, self.y, self.psi
        row[_V], row[_STEER], row[_THROTTLE], row[_BRAKE] = self.speed, self.steer, throttle, brake
        row[_HANDBRAKE], row[_REVERSE], row[_FLAGS] = handbrake, self.reverse, self.limit_flags
        self._count += 1

    # -- results ----------------------------------------------------------------------

    @property
    def speed_kmh(self) -> float:
        return self.speed / KMH

    @property
    def sample_count(self) -> int:
        return self._count

    def positions(self, start: int = 0, step: int = 1) -> np.ndarray:
        """(M, 2) x, y of samples ``start``, ``start + step``, ... (a copy; no other field)."""
        return self._buf[max(int(start), 0): self._count: max(int(step), 1), _X:_Y + 1].copy()

    def trajectory(self) -> Trajectory:
        """A copy of everything recorded since the start (or the last reset)."""
        b = self._buf[: self._count]
        return Trajectory(
            time=b[:, _T].copy(), x=b[:, _X].copy(), y=b[:, _Y].copy(), psi=b[:, _PSI].copy(),
            speed=b[:, _V].copy(), steer=b[:, _STEER].copy(), throttle=b[:, _THROTTLE].copy(),
            brake=b[:, _BRAKE].copy(), handbrake=b[:, _HANDBRAKE] > 0.5,
            reverse=b[:, _REVERSE] > 0.5, limit_flags=b[:, _FLAGS].astype(np.int64),
        )

    def motion(self) -> Motion:
        """The current pose as a one-frame Motion: the ground stage on the current sample,
        secondary motion from springs carried sample by sample over the whole drive (so
        nothing is re-run over a window), wheel spin continued over the whole drive."""
        from realtime.solver import pose_from_state

        accel = self._advance_springs()
        b = self._buf[self._count - 1]
        pose = pose_from_state(self.rig, self._arrays, b[_T], b[_X], b[_Y], b[_PSI], b[_V],
                               b[_STEER], accel, self._angles, self.terrain, self.name)
        # The one-frame stage starts its spin anew; swap in the spin of the whole drive.
        # Wheels are hub @ rot_x(-spin), so post-multiplying rot_x(old - new) re-spins them.
        correction = np.eye(4)[None].repeat(4, axis=0)
        correction[:, :3, :3] = rot_x(pose.wheel_spin[0] - self.wheel_spin)
        return replace(pose, wheels=pose.wheels @ correction[None],
                       wheel_spin=self.wheel_spin[None].copy(),
                       limit_flags=np.array([self.limit_flags], dtype=np.int64))

    def _advance_springs(self) -> float:
        """Carry the pitch, roll and yaw springs over the samples recorded since the last
        call; returns the latest longitudinal acceleration. Before the first sample the
        car is taken to have been cruising at its start speed (springs settled)."""
        b = self._buf
        accel = self._accel
        for i in range(self._spring_at + 1, self._count):
            first = i == 0
            if not first:
                dt = b[i, _T] - b[i - 1, _T]
                if dt <= 0:
                    continue
                accel = (b[i, _V] - b[i - 1, _V]) / dt
                if abs(dt - self._spring_dt) > 1e-12:
                    self._spring_dt = dt
                    self._spring_m = spring_matrix(self.rig, dt)
            lateral = b[i, _V] ** 2 * math.tan(b[i, _STEER]) / self.limits.wheelbase
            for c, drive in enumerate((accel, lateral, -lateral)):
                self._angles[c] = spring_advance(drive, self._spring_limit[c],
                                                 self._spring_ref[c], self._spring_m,
                                                 self._spring[c], first)
        self._spring_at = self._count - 1
        self._accel = accel
        return accel
