"""The program's record mode: a live drive becomes a new take of the selected track.

Shift+R (or the gamepad's Y, or the panel's Record button) arms the selected vehicle at
the playhead (at the start of the play range when one is set, which then also sets the
punch-out): playback jumps back by the countdown and plays, the other tracks with it;
when the playhead reaches the start the live car takes over the vehicle's solved pose
and every fixed step is recorded, fitted into keys as it goes (drawn on the path) and
journaled beside the take. Shift+R or Esc stops: the keys become the track's next take
through the edit history (Ctrl+Z undoes it), the take file is saved and the journal
removed. A slow-motion setting (1x, 0.5x, 0.25x) slows the world while keys land at
true take time.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from realtime.app import edit
from realtime.capture.keyfit import FitSettings
from realtime.capture.recording import DEFAULT_COUNTDOWN, RecordSettings
from realtime.capture.session import TIME_SCALES, Phase, RecordSession, Target
from realtime.render import overlays

if TYPE_CHECKING:
    from realtime.app.loop import App
    from realtime.capture.drive import Trajectory

KEY_TINT = (1.0, 0.25, 0.25, 0.95)  # keys fitted while recording
DRIVES_KEPT = 2  # the newest recordings whose drive samples the run report keeps
DRIVE_CHANNELS = ("time", "x", "y", "psi", "speed", "steer", "limit_flags")


class RecordingLog:
    """What each recording of a run drove and became, for the run report (``--report``).

    Every recording keeps its summary (track, take, keys, samples, seconds, distance); only
    the newest ``kept`` keep their drive samples as well (about 13 KB a second of driving
    each), so a long session's report stays small.
    """

    def __init__(self, kept: int = DRIVES_KEPT) -> None:
        self.kept = kept
        self.entries: list[dict] = []

    def add(self, track: str, take: int, keys: int, drive: Trajectory) -> None:
        samples = len(drive.time)
        self.entries.append({
            "track": track, "take": take, "keys": keys, "samples": samples,
            "seconds": float(drive.time[-1] - drive.time[0]) if samples else 0.0,
            "distance": float(np.hypot(np.diff(drive.x), np.diff(drive.y)).sum()),
            "drive": {name: getattr(drive, name).tolist() for name in DRIVE_CHANNELS},
        })
        for entry in self.entries[:max(len(self.entries) - self.kept, 0)]:
            entry.pop("drive", None)


class RecordMode:
    """Arms, runs and stops recordings for the app (one at a time)."""

    def __init__(self, app: App, countdown: float = DEFAULT_COUNTDOWN) -> None:
        self.app = app
        self.countdown = countdown
        self.time_scale = 1.0
        self.session: RecordSession | None = None
        self.track_index = 0
        self._rate = 1.0  # the playback rate before recording (slow motion changes it)
        self._drawn_keys = -1
        self.log = RecordingLog()  # what each recording drove and became (run report)

    @property
    def active(self) -> bool:
        return self.session is not None and self.session.phase is not Phase.IDLE

    def cycle_speed(self, speed: float | None = None) -> None:
        """Set the recording speed (slow motion), or step to the next of TIME_SCALES."""
        if speed is None:
            i = TIME_SCALES.index(self.time_scale) if self.time_scale in TIME_SCALES else 0
            speed = TIME_SCALES[(i + 1) % len(TIME_SCALES)]
        if float(speed) not in TIME_SCALES:
            self.app.say(f"recording speed must be one of {TIME_SCALES}")
            return
        self.time_scale = float(speed)
        self.app.say(f"recording speed {self.time_scale:g}x (keys at true take time)")

    def toggle(self) -> None:
        if self.active:
            self.stop()
        else:
            self.arm()

    def arm(self) -> None:
        app = self.app
        i = app.state.selected
        doc = app.history.doc
        track = doc.tracks[i]
        pb = app.playback
        start, punch_out = pb.time, None
        play_range = getattr(pb, "range", None)
        if play_range is not None:
            start, punch_out = float(play_range[0]), float(play_range[1])
        settings = RecordSettings(countdown=self.countdown, time_scale=self.time_scale,
                                  fit=FitSettings(fps=app.scene.fps))
        self.session = RecordSession(app.scene.take_path, settings, app.scene.terrain)
        target = Target(track.name, doc.rigs[i], track.rig, app.view.motions[i])
        pb.time = self.session.arm(target, start, punch_out)
        self.track_index = i
        self._rate, pb.rate = pb.rate, self.time_scale
        pb.playing = True
        app.state.mode = "record"
        app.say(f"recording {track.name} from {start:.2f} s"
                + (f" to {punch_out:.2f} s" if punch_out is not None else "")
                + f" after a {settings.countdown:g} s count-down; Shift+R stops")

    def step(self, dt: float, controls) -> None:
        """One fixed step (``dt`` of wall time; the take advances ``dt * time_scale``)."""
        session = self.session
        if session is None:
            return
        app = self.app
        if session.holding:  # the count-down waits at the start of the take
            session.wait(dt)
            app.playback.time = max(0.0, session.start - session.settings.countdown)
            return
        if session.phase is Phase.COUNTDOWN and session.update(app.playback.time):
            app.live = session.car
            app.poller.mapper.reset_state(reverse=session.car.reverse)
        elif session.phase is Phase.RECORDING:
            session.step(controls, dt * session.time_scale)
            app.playback.time = session.car.time  # the take's time is the car's
            if session.punch_out is not None and session.car.time >= session.punch_out:
                self.stop()

    def frame(self) -> None:
        """Once per drawn frame: bounded fitting work; draw the keys fitted so far."""
        session = self.session
        if session is None or session.phase is not Phase.RECORDING:
            return
        session.frame()
        keys = session.preview_keys()
        if len(keys) != self._drawn_keys:
            self._drawn_keys = len(keys)
            motion = self.app.view.motions[self.track_index]
            segs, colors = overlays.key_gizmos(keys, motion, KEY_TINT)
            self.app.view.renderer.set_lines("record", segs, colors)

    def status(self) -> str:
        if self.session is None:
            return ""
        return self.session.status(self.app.playback.time)

    def stop(self) -> None:
        """Stop: the recording becomes the track's next take, saved with the take file."""
        session, app = self.session, self.app
        if session is None:
            return
        self.session = None
        session_car = session.car
        app.live = None
        app.playback.rate = self._rate
        app.state.mode = "play"
        app.view.renderer.set_lines("record", np.zeros((0, 2, 3)), np.zeros((0, 2, 4)))
        app.trail.clear()
        self._drawn_keys = -1
        doc = app.history.doc
        take = session.stop(doc.take)
        if take is None:
            app.say("recording cancelled during the count-down")
            return
        i = self.track_index
        after = take.tracks[i]
        cmd = edit.ReplaceTrack(i, doc.tracks[i], after,
                                label=f"record take {after.active_take} of {after.name}")
        self.log.add(after.name, after.active_take, len(after.keys), session_car.trajectory())
        if app.do_edit(cmd) and app.save():
            session.saved()
            app.say(f"{after.name}: take {after.active_take} recorded, "
                    f"{len(after.keys)} keys (Ctrl+Z undoes it)")
