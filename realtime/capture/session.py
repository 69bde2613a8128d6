"""The record mode's timeline: arm, count down while the take plays up to the start,
record, stop. GL-free, so the window and tests drive it the same way.

A :class:`RecordSession` is armed for one track at a take time: playback jumps
``countdown`` seconds before it and plays; when the playhead reaches the start, the live
vehicle takes over the track's solved pose there (place, heading, speed, steering) and a
:class:`~realtime.capture.recording.Recording` begins. The caller steps it at the fixed
rate with ``dt * time_scale`` (slow motion: the driver sees the world slowed down, keys
land at true take time) and calls :meth:`frame` once per drawn frame. :meth:`stop` returns
the take with the recording as the track's new take.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

from realtime.capture.drive import LiveVehicle
from realtime.capture.recording import Recording, RecordSettings
from realtime.model.motion import Motion
from realtime.model.rig import Rig
from realtime.model.take import DriverKey, Take

TIME_SCALES = (1.0, 0.5, 0.25)


class Phase(StrEnum):
    IDLE = "idle"
    COUNTDOWN = "countdown"
    RECORDING = "recording"


@dataclass(frozen=True)
class Target:
    """What is recorded: a track, its rig, and the motion to take over from."""

    track: str
    rig: Rig
    rig_ref: str  # the rig file relative to the take's folder
    motion: Motion  # the track's current solve (the pose at the start is taken from it)
    new_track: bool = False


class RecordSession:
    """Arm -> countdown -> recording -> stop, for one track at a time."""

    def __init__(self, take_path: str | Path, settings: RecordSettings | None = None,
                 terrain=None) -> None:
        self.take_path = Path(take_path)
        self.settings = settings or RecordSettings()
        self.terrain = terrain
        self.phase = Phase.IDLE
        self.target: Target | None = None
        self.start = 0.0
        self.punch_out: float | None = None
        self.recording: Recording | None = None
        self.hold = 0.0  # s of count-down still to wait before the take plays
        self._finished: Recording | None = None  # stopped, its take not yet saved

    @property
    def time_scale(self) -> float:
        return self.settings.time_scale

    def arm(self, target: Target, start: float, punch_out: float | None = None) -> float:
        """Prepare to record ``target`` from take time ``start``; returns the take time
        playback should jump to (the countdown's start)."""
        if self.phase is not Phase.IDLE:
            raise RuntimeError("already recording; stop first")
        if not (math.isfinite(start) and start >= 0):
            raise ValueError(f"record start must be a time >= 0 s, got {start!r}")
        if punch_out is not None and punch_out <= start:
            raise ValueError(f"punch-out {punch_out:g} s must come after the start {start:g} s")
        self.target, self.start, self.punch_out = target, float(start), punch_out
        self.phase = Phase.COUNTDOWN
        jump = max(0.0, self.start - self.settings.countdown)
        # What the take cannot pre-roll (a start near 0) the count-down waits out first.
        self.hold = self.settings.countdown - (self.start - jump)
        return jump

    def countdown_left(self, playhead: float) -> float:
        if self.phase is not Phase.COUNTDOWN:
            return 0.0
        return max(0.0, self.hold) + max(0.0, self.start - playhead)

    @property
    def holding(self) -> bool:
        """The count-down waits with the take stopped (it cannot pre-roll that far)."""
        return self.phase is Phase.COUNTDOWN and self.hold > 0

    def wait(self, dt: float) -> None:
        """Wall time passing while :attr:`holding`."""
        self.hold -= dt

    def update(self, playhead: float) -> bool:
        """During the countdown: start recording once the playhead reaches the start.
        Returns True on the frame recording starts."""
        if self.phase is not Phase.COUNTDOWN or self.holding or playhead < self.start - 1e-9:
            return False
        target = self.target
        motion = target.motion
        frame = min(int(round(self.start * motion.fps)), motion.frame_count - 1)
        car = LiveVehicle.from_motion(target.rig, motion, frame, terrain=self.terrain)
        self.recording = Recording(self.take_path, target.track, target.rig_ref, car,
                                   car.time, settings=self.settings,
                                   punch_out=self.punch_out, new_track=target.new_track)
        self.phase = Phase.RECORDING
        return True

    @property
    def car(self) -> LiveVehicle | None:
        return self.recording.car if self.recording is not None else None

    def step(self, controls, dt: float) -> None:
        """One fixed step of take time ``dt`` (already scaled for slow motion)."""
        if self.phase is Phase.RECORDING:
            self.recording.step(controls, dt)

    def frame(self) -> None:
        if self.phase is Phase.RECORDING:
            self.recording.frame()

    def preview_keys(self) -> list[DriverKey]:
        return self.recording.preview_keys() if self.recording is not None else []

    def status(self, playhead: float) -> str:
        """One HUD line: the countdown, or recording time, key count and current error."""
        if self.phase is Phase.COUNTDOWN:
            return (f"REC {self.target.track} in {self.countdown_left(playhead):.1f} s"
                    + (f" at {self.time_scale:g}x" if self.time_scale != 1 else ""))
        if self.phase is Phase.RECORDING:
            rec = self.recording
            slow = f"  {self.time_scale:g}x" if self.time_scale != 1 else ""
            return (f"REC {self.target.track}  {rec.elapsed:5.1f} s  {rec.key_count} keys  "
                    f"error {rec.error * 100:.1f} cm{slow}")
        return ""

    def stop(self, take: Take) -> Take | None:
        """End the recording; returns the take with it as a new take of the track (None
        when stopped during the countdown: nothing was recorded)."""
        phase, recording = self.phase, self.recording
        self.phase, self.recording = Phase.IDLE, None
        if phase is not Phase.RECORDING or recording is None:
            return None
        self._finished = recording
        return recording.finish(take)

    def saved(self) -> None:
        """The take with the recording is on disk: drop the journal."""
        if self._finished is not None:
            self._finished.saved()
            self._finished = None

    def cancel(self) -> None:
        """Throw the recording away (journal included)."""
        if self.recording is not None:
            self.recording.discard()
        self.phase, self.recording = Phase.IDLE, None
