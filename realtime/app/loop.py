"""The window program's frame loop: poll -> update(actions) -> fixed steps -> upload -> draw.

``poll()`` drains every window event of the frame into one :class:`FrameInput` (the
driving controls, the key presses, the mouse, and what the panels asked for last frame);
``update()`` applies it once (hotkeys through the action table, panel requests, edits,
viewport clicks and drags); ``step()`` advances the simulation at a fixed rate
(``FIXED_DT``) from :class:`realtime.app.simclock.SimClock`, which keeps simulated time
with the wall clock at any frame rate (the HUD says when it cannot). The 3D view draws
through :class:`realtime.render.quality.ScaledView`, whose governor holds the frame-time
target by the view's internal resolution and quality tier; panels draw at the window's
resolution. Panels draw from a read-only view of the state and
return requests; they never reach into the app.

Modes: ``play`` (the take plays; scrub, loop), ``drive`` (the selected vehicle is driven
live while the others play), ``record`` (a live drive becomes the track's next take, one
undoable ReplaceTrack: :mod:`realtime.app.recordmode`), ``edit`` (keys are picked, dragged
and retimed; every change is an undoable command and re-solves only the edited vehicle).
Esc leaves the current mode first; in play mode it quits, asking first when there is
unsaved work.

The loop never computes motion itself: tracks come from the solver
(:mod:`realtime.app.solving`), the live car from :class:`realtime.capture.drive.LiveVehicle`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from realtime.app import edit
from realtime.app.actions import Act, ActionTable, Request
from realtime.app.cameras import CameraRig
from realtime.app.events import EventQueue, KeyPress, Mouse
from realtime.app.hints import unavailable
from realtime.app.input import Controls, ControlScript, GlfwInputPoller
from realtime.app.overlaycache import OverlayCache
from realtime.app.recordmode import RecordMode
from realtime.app.simclock import FIXED_DT, SimClock
from realtime.app.solving import GROUND_BUDGET, finish_pending, resolve_edit, solve_tracks
from realtime.app.trace import FrameTrace
from realtime.app.trail import LiveTrail
from realtime.capture.drive import LiveVehicle
from realtime.capture.journal import journal_path
from realtime.capture.recording import recovered_take
from realtime.errors import RealtimeError
from realtime.model.motion import Motion
from realtime.model.scene import Scene
from realtime.render.context import Window
from realtime.render.frames import FramePose, MotionFrames
from realtime.render.quality import ScaledView, tier_named
from realtime.render.sceneview import SceneView

AUTOSAVE_S = 60.0  # wall seconds between autosaves while there is unsaved work
MESSAGE_S = 4.0
MESSAGES_KEPT = 20


@dataclass
class Playback:
    """Take playhead: time in seconds, playing, looping, rate, optional play range."""

    duration: float
    fps: float
    time: float = 0.0
    playing: bool = True
    loop: bool = True
    rate: float = 1.0
    range: tuple[float, float] | None = None  # (start, end) s the loop plays between

    @property
    def frame(self) -> int:
        return int(math.floor(self.time * self.fps + 1e-9))

    @property
    def last_frame(self) -> int:
        return int(math.floor(self.duration * self.fps + 1e-9))

    def step(self, dt: float) -> None:
        if not self.playing:
            return
        start, end = self.range if self.range is not None else (0.0, self.duration)
        self.time += dt * self.rate
        if self.time > end:
            if self.loop and end > start:
                self.time = start + (self.time - start) % (end - start)
            else:
                self.time, self.playing = end, False

    def scrub(self, frame: int) -> None:
        self.time = min(max(frame, 0), self.last_frame) / self.fps

    def fit(self, duration: float) -> None:
        """A timeline ``duration`` s long now: a shorter one takes the playhead along, and
        cuts a play range reaching past its end there (or drops one left wholly beyond)."""
        self.duration = float(duration)
        self.time = min(self.time, self.duration)
        if self.range is not None:
            start, end = self.range
            self.range = (start, min(end, self.duration)) if start < self.duration else None


@dataclass
class RunResult:
    """What a run did: frames drawn, simulated time, and the live vehicle's last state."""

    frames: int
    sim_time: float
    fps: float
    live: dict | None = None
    screenshot: str | None = None
    view: str = ""  # the 3D view at the end: internal resolution and quality tier
    start_tier: str = ""  # the tier the view started in (from the GL renderer string)
    sim_ratio: float = 1.0  # simulated / wall time over the last seconds (1 = real time)
    mode: str = "play"
    dirty: bool = False
    quit: bool = False
    selected: int = 0
    selected_keys: list[int] = field(default_factory=list)
    camera: str = ""
    show_ui: bool = True
    playback_time: float = 0.0
    playing: bool = True
    undo: str | None = None
    key_report: list[dict] = field(default_factory=list)
    # each recording: track, take, keys, summary; the newest few with their drive samples
    recordings: list[dict] = field(default_factory=list)
    messages: list[str] = field(default_factory=list)  # the last lines said on screen
    panels: dict = field(default_factory=dict)  # each panel's rectangle as last drawn
    key_labels: list[dict] = field(default_factory=list)  # late keys' labels as laid out


@dataclass
class AppState:
    mode: str = "play"
    selected: int = 0
    selected_keys: frozenset[int] = frozenset()
    show_paths: bool = True
    show_keys: bool = True
    show_ui: bool = True
    quit: bool = False
    question: str | None = None  # "quit" (unsaved work), "recover" (an autosave), "recording"
    message: str = ""
    message_until: float = 0.0
    said: list[str] = field(default_factory=list)  # the last MESSAGES_KEPT messages
    fps: float = 0.0
    frame_ms: list[float] = field(default_factory=list)


@dataclass(frozen=True)
class FrameInput:
    """One frame of input: driving controls, key presses, mouse, panel requests."""

    controls: Controls
    keys: tuple[KeyPress, ...] = ()
    mouse: Mouse = field(default_factory=Mouse)
    requests: tuple[object, ...] = ()
    close_requested: bool = False


class App:
    """The interactive program on one scene, in an already open window."""

    def __init__(self, window: Window, scene: Scene, *, script: ControlScript | None = None,
                 drive: str | None = None, ui: bool = True,
                 clock: Callable[[], float] | None = None,
                 actions: ActionTable | None = None, target_fps: float | None = None,
                 tier: str | None = None, trace: FrameTrace | None = None) -> None:
        self.window = window
        self.trace = trace  # the caller's, closed by it
        self.ctx = window.ctx
        self.scene = scene
        self.actions = actions or ActionTable.default()
        self.history = edit.History(edit.Document(
            scene.take, tuple(t.rig for t in scene.tracks),
            tuple(str(t.rig_path) for t in scene.tracks)))
        self.saved_doc = self.history.doc
        self.shown_doc = self.history.doc
        self.view = SceneView(self.ctx, scene, solve_tracks(self.history.doc, scene.terrain))
        self.trail = LiveTrail(self.view.renderer, scene.terrain)
        # The 3D view's frame-time governor (tier: None = from the GL renderer string).
        self.scaled = ScaledView(self.ctx, self.view.renderer, target_fps,
                                 tier_named(tier) if tier else None)
        self.sim_clock = SimClock()
        self.state = AppState()
        self.playback = Playback(duration=(self.view.frame_count - 1) / scene.fps, fps=scene.fps)
        self.cameras = CameraRig(scene.cameras, self.view.frames.positions())
        self.script = script
        self.events = EventQueue(window.handle)
        self.poller = GlfwInputPoller(window.handle)
        self.controls = Controls()
        self.live: LiveVehicle | None = None
        self.drive_start_time = 0.0
        self.sim_time = 0.0
        self.clock = clock or time.perf_counter
        self._autosaved_doc = self.history.doc
        self._autosave_at = self.clock() + AUTOSAVE_S
        self.autosave: edit.Autosave | None = None
        self.pending: list[object] = []
        self.shot_requested = False
        self.ui = None
        if ui:
            from realtime.app.ui import Ui

            self.ui = Ui(window, self.events, self.view.renderer.shaders, clock=self.clock)
        from realtime.app.viewport import Viewport

        self.viewport = Viewport(self)
        self.overlays = OverlayCache(self.view.renderer)
        self.recorder = RecordMode(self)
        self._check_autosave()
        self._check_recording()
        if drive is not None:
            self.select(self._track_index(drive))
            self.start_drive()
        self.cameras.chase.reset(self.view.frames.pose(0).chassis[self.state.selected])

    # -- state the rest of the program reads --------------------------------------------

    @property
    def dirty(self) -> bool:
        return self.history.dirty

    def context(self) -> str:
        """Where a key press goes: the open question, a drag, else the mode."""
        if self.state.question is not None:
            return "confirm"
        if self.viewport.dragging:
            return "drag"
        return self.state.mode

    def say(self, text: str) -> None:
        """A line of feedback on screen (and on the console without panels)."""
        self.state.message, self.state.message_until = text, self.clock() + MESSAGE_S
        self.state.said = [*self.state.said[-(MESSAGES_KEPT - 1):], text]
        if self.ui is None:
            print(text, flush=True)

    def _track_index(self, name: str) -> int:
        names = [t.name for t in self.scene.tracks]
        if name not in names:
            raise RealtimeError(f"no vehicle {name!r} to drive; vehicles: {', '.join(names)}")
        return names.index(name)

    # -- actions --------------------------------------------------------------------------

    def select(self, index: int) -> None:
        if self.state.mode == "drive":
            self.stop_drive()
        if self.state.mode == "record":
            self.recorder.stop()
        index %= len(self.scene.tracks)
        if index != self.state.selected:
            self.state.selected_keys = frozenset()
        self.state.selected = index
        self.view.selected = index
        self.refresh_overlays()
        self.cameras.chase.reset(self.current_pose().chassis[index])

    def start_drive(self) -> None:
        """Take over the selected vehicle where it is now; the others keep playing."""
        self.viewport.cancel()
        i = self.state.selected
        track = self.scene.tracks[i]
        frame = self.view.frames.clamp(self.playback.frame)
        self.live = LiveVehicle.from_motion(track.rig, self.view.motions[i], frame,
                                            terrain=self.scene.terrain)
        self.poller.mapper.reset_state(reverse=self.live.reverse)
        self.drive_start_time = frame / self.playback.fps
        self.state.mode = "drive"
        self.playback.playing = True

    def stop_drive(self) -> None:
        self.live = None
        self.state.mode = "play"
        self.trail.clear()

    def set_mode(self, mode: str) -> None:
        if mode == self.state.mode:
            return
        if self.state.mode == "drive":
            self.stop_drive()
        if self.state.mode == "record":
            self.recorder.stop()
        self.viewport.cancel()
        if mode == "drive":
            self.start_drive()
            return
        if mode == "record":
            self.recorder.arm()
            return
        self.state.mode = mode
        if mode == "edit":
            self.playback.playing = False
        self.refresh_overlays()

    def escape(self) -> None:
        """Esc: close the quit question, cancel a drag, leave the mode; in play mode quit.
        A question about unsaved work left by a crash waits for Y or N."""
        if self.state.question in ("recover", "recording"):
            # Not dismissed by Esc: it would lose the work (an autosave is written over
            # by this session's next, a journal by its next recording).
            what = "autosave" if self.state.question == "recover" else "recording"
            self.say(f"Y recovers the unsaved {what}, N discards it")
        elif self.state.question is not None:
            self.state.question = None
        elif self.viewport.dragging:
            self.viewport.cancel()
        elif self.state.mode != "play":
            self.set_mode("play")
        else:
            self.request_quit()

    def request_quit(self) -> None:
        if self.dirty:
            self.state.question = "quit"
            self.say("Unsaved changes: Y saves and quits, N quits without saving, Esc stays")
        else:
            self.state.quit = True

    def answer(self, yes: bool) -> None:
        question, self.state.question = self.state.question, None
        if question == "quit":
            if yes and not self.save():
                return
            if not yes:
                edit.autosave_path(self.scene.take_path).unlink(missing_ok=True)
            self.state.quit = True
        elif question == "recording":
            if yes:
                self.recover_recording()
            else:
                journal_path(self.scene.take_path).unlink(missing_ok=True)
                self.say("the unfinished recording was discarded")
        elif question == "recover":
            if yes and self.autosave is not None:
                self.do_edit(edit.recover(self.history.doc, self.autosave))
                self.say("recovered the autosave (Ctrl+Z undoes it, Ctrl+S keeps it)")
            else:
                self.discard_autosave()

    def cycle_camera(self) -> None:
        self.cameras.cycle()
        name = self.cameras.mode
        if name == "scene":
            name += f": {self.cameras.scene_cameras[self.cameras.scene_index].name}"
        self.say(f"camera: {name}")

    def step_frames(self, n: int) -> None:
        pb = self.playback
        pb.playing = False
        pb.scrub(pb.frame + n)

    # -- edits ----------------------------------------------------------------------------

    def do_edit(self, cmd: edit.Command) -> bool:
        """Apply an edit through the history; re-solve the vehicles it touched."""
        try:
            touched = self.history.do(cmd)
        except RealtimeError as exc:
            self.say(f"cannot {cmd.label}: {exc}")
            return False
        self.show(self.history.doc, touched)
        return True

    def undo(self, redo: bool = False) -> None:
        self.viewport.cancel()
        done = self.history.redo() if redo else self.history.undo()
        if done is None:
            self.say("nothing to redo" if redo else "nothing to undo")
            return
        cmd, touched = done
        self.show(self.history.doc, touched)
        self.say(("redo: " if redo else "undo: ") + cmd.label)

    def show(self, doc: edit.Document, touched: tuple[int, ...]) -> None:
        """Put ``doc`` on screen: re-solve only ``touched`` tracks, ground included."""
        self.shown_doc = doc
        if len(doc.tracks) != len(self.scene.tracks):
            self._sync_tracks(doc)
            touched = ()
        earlier = [(self.scene.tracks[i].rig, self.view.motions[i]) for i in touched]
        for i in touched:
            self.scene.tracks[i] = replace(self.scene.tracks[i], keys=doc.tracks[i].keys,
                                           rig=doc.rigs[i])
        self.scene.take = doc.take
        if touched:  # only the frames the edit moved go through the ground stage again
            solved = resolve_edit(doc, self.scene.terrain, self.view.motions, touched, earlier,
                                  GROUND_BUDGET, self.playback.frame)
            self._put_motions(solved)
        keys = self.state.selected_keys
        count = len(doc.tracks[self.state.selected].keys)
        self.state.selected_keys = frozenset(k for k in keys if k < count)
        self.refresh_overlays()

    def _put_motions(self, solved: dict[int, Motion]) -> None:
        """Re-solved tracks' motions into the view: in place, or a new stack where the
        timeline's length changed (every track is then among them); the playback follows
        that length."""
        frames = self.view.frames.updated(solved)
        self.view.frames = frames
        self.view.motions = frames.motions
        self._fit_playback()

    def _fit_playback(self) -> None:
        """The playback spans the solved timeline."""
        self.playback.fit((self.view.frame_count - 1) / self.scene.fps)

    def _finish_solves(self) -> None:
        """An edit's re-solve left frames to finish (its ground, beyond the budget): one more
        step of it this frame."""
        if not any(m.ground_pending is not None for m in self.view.motions):
            return
        self._put_motions(finish_pending(self.shown_doc, self.scene.terrain, self.view.motions,
                                         self.playback.frame))

    def refresh_overlays(self) -> None:
        """Paths, key gizmos and the selection; only what changed is rebuilt."""
        focus = self.state.selected  # its lines redraw alone while it is edited
        self.overlays.refresh([t.keys for t in self.shown_doc.tracks], self.view.motions,
                              [t.color for t in self.scene.tracks], self.view.selected, focus,
                              self.state.show_paths, self.state.show_keys,
                              self.viewport.selection_lines())

    def _sync_tracks(self, doc: edit.Document) -> None:
        """A vehicle was added or removed: the scene, the solves and the drawn vehicles
        follow the document."""
        from realtime.model.scene import PALETTE, SceneTrack
        from realtime.render.sceneview import vehicle_parts

        tracks = list(self.scene.tracks[: len(doc.tracks)])
        for i in range(len(tracks), len(doc.tracks)):
            tr = doc.tracks[i]
            tracks.append(SceneTrack(tr.name, doc.rigs[i], tr.keys, Path(doc.rig_files[i]),
                                     None, PALETTE[i % len(PALETTE)]))
        self.scene.tracks = tracks
        self.scene.take = doc.take
        motions = solve_tracks(doc, self.scene.terrain)
        self.view.motions = motions
        self.view.frames = MotionFrames(motions)
        self._fit_playback()
        self.view.renderer.set_vehicles(vehicle_parts(tracks), np.array([t.color for t in tracks]))
        self.overlays = OverlayCache(self.view.renderer)
        if self.state.selected >= len(tracks):
            self.state.selected = len(tracks) - 1
            self.view.selected = self.state.selected

    def add_vehicle(self, rig_index: int | None = None) -> None:
        """A parked vehicle with the selected (or given) track's rig, beside the selected
        vehicle where it is now; drag its key in edit mode, then record it."""
        i = self.state.selected
        doc = self.history.doc
        pose = self.current_pose().chassis[i]
        right = pose[:2, 0] / max(np.linalg.norm(pose[:2, 0]), 1e-9)
        x, y = pose[:2, 3] + 4.0 * right
        heading = math.degrees(math.atan2(-pose[0, 1], pose[1, 1]))
        cmd = edit.add_vehicle(doc, self.scene.take_path, i if rig_index is None else rig_index,
                               float(x), float(y), heading, self.playback.time)
        if self.do_edit(cmd):
            self.select(len(self.history.doc.tracks) - 1)
            self.say(f"added {cmd.track.name}: Shift+R records it (Ctrl+Z removes it)")

    def use_take(self, number: int) -> None:
        """Make take ``number`` of the selected track active (undoable)."""
        i = self.state.selected
        track = self.history.doc.tracks[i]
        if number == track.active_take:
            return
        try:
            after = track.use_take(number)
        except KeyError as exc:
            self.say(str(exc.args[0]))
            return
        if self.do_edit(edit.ReplaceTrack(i, track, after, label=f"use take {number}")):
            self.say(f"{track.name}: take {number} ({len(after.keys)} keys)")

    def _check_recording(self) -> None:
        """An unfinished recording (its journal) from a crash is offered back."""
        if journal_path(self.scene.take_path).exists() and self.state.question is None:
            self.state.question = "recording"
            self.say("An unfinished recording was found: Y recovers it as a new take, "
                     "N discards it")

    def recover_recording(self) -> None:
        try:
            take, recovered = recovered_take(self.scene.take_path, self.history.doc.take)
        except RealtimeError as exc:
            self.say(f"cannot recover the recording: {exc}")
            return
        i = self._track_index(recovered.track)
        cmd = edit.ReplaceTrack(i, self.history.doc.tracks[i], take.tracks[i],
                                label=f"recover recording of {recovered.track}")
        if self.do_edit(cmd) and self.save():
            journal_path(self.scene.take_path).unlink(missing_ok=True)
            self.say(f"recovered {recovered.seconds:.1f} s of {recovered.track}: "
                     f"{recovered.keys} keys")

    def save(self) -> bool:
        doc = self.history.doc
        try:
            written = edit.save_document(doc, self.scene.take_path, self.saved_doc)
        except (OSError, RealtimeError) as exc:
            self.say(f"save failed: {exc}")
            return False
        self.saved_doc = doc
        self.history.mark_saved()
        self._autosaved_doc = doc
        self.say("saved " + ", ".join(p.name for p in written))
        return True

    def _check_autosave(self) -> None:
        try:
            self.autosave = edit.read_autosave(self.scene.take_path, self.history.doc)
        except RealtimeError as exc:
            self.say(str(exc))
            return
        if self.autosave is not None:
            when = time.strftime("%Y-%m-%d %H:%M", time.localtime(self.autosave.saved_at))
            self.state.question = "recover"
            self.say(f"Unsaved work from {when} was autosaved: Y recovers it, N discards it")

    def discard_autosave(self) -> None:
        if self.autosave is not None:
            self.autosave.path.unlink(missing_ok=True)
            self.autosave = None

    def _maybe_autosave(self) -> None:
        now = self.clock()
        if now < self._autosave_at:
            return
        self._autosave_at = now + AUTOSAVE_S
        doc = self.history.doc
        if self.dirty and doc is not self._autosaved_doc:
            try:
                edit.write_autosave(doc, self.scene.take_path)
                self._autosaved_doc = doc
            except OSError as exc:
                self.say(f"autosave failed: {exc}")

    def _handlers(self) -> dict[Act, Callable[[object], None]]:
        pb, state = self.playback, self.state
        vp = self.viewport

        def toggle(name: str) -> Callable[[object], None]:
            def flip(_: object) -> None:
                setattr(pb if name in ("playing", "loop") else state, name,
                        not getattr(pb if name in ("playing", "loop") else state, name))
            return flip

        def show(value: object) -> None:
            name, on = value  # type: ignore[misc]
            setattr(state, f"show_{name}", bool(on))
            self.refresh_overlays()

        def play_range(value: object) -> None:
            pb.range = None if value is None else (float(value[0]), float(value[1]))  # type: ignore[index]

        return {
            Act.PLAY_PAUSE: toggle("playing"),
            Act.STEP_FORWARD: lambda _: self.step_frames(1),
            Act.STEP_BACK: lambda _: self.step_frames(-1),
            Act.FIRST_FRAME: lambda _: pb.scrub(0),
            Act.LAST_FRAME: lambda _: pb.scrub(pb.last_frame),
            Act.TOGGLE_LOOP: toggle("loop"),
            Act.DRIVE: lambda _: self.set_mode("play" if state.mode == "drive" else "drive"),
            Act.RECORD: lambda _: self.set_mode("play" if state.mode == "record" else "record"),
            Act.RECORD_SPEED: lambda v: self.recorder.cycle_speed(v),  # type: ignore[arg-type]
            Act.USE_TAKE: lambda v: self.use_take(int(v)),  # type: ignore[arg-type]
            Act.ADD_VEHICLE: lambda v: self.add_vehicle(None if v is None else int(v)),  # type: ignore[arg-type]
            Act.EDIT: lambda _: self.set_mode("play" if state.mode == "edit" else "edit"),
            Act.NEXT_VEHICLE: lambda _: self.select(state.selected + 1),
            Act.PREVIOUS_VEHICLE: lambda _: self.select(state.selected - 1),
            Act.NEXT_CAMERA: lambda _: self.cycle_camera(),
            Act.TOGGLE_UI: toggle("show_ui"),
            Act.RELOAD_SHADERS: lambda _: self.view.renderer.reload_shaders(),
            Act.ESCAPE: lambda _: self.escape(),
            Act.QUIT: lambda _: self.request_quit(),
            Act.UNDO: lambda _: self.undo(),
            Act.REDO: lambda _: self.undo(redo=True),
            Act.SAVE: lambda _: self.save(),
            Act.ANSWER_SAVE: lambda _: self.answer(True),
            Act.ANSWER_DISCARD: lambda _: self.answer(False),
            Act.SET_MODE: lambda v: self.set_mode(str(v)),
            Act.SCREENSHOT: lambda _: setattr(self, "shot_requested", True),
            Act.SELECT_VEHICLE: lambda v: self.select(int(v)),  # type: ignore[arg-type]
            Act.SELECT_KEYS: lambda v: vp.select_keys(v),
            Act.SCRUB: lambda v: (setattr(pb, "playing", False), pb.scrub(int(v))),  # type: ignore[arg-type]
            Act.SET_RATE: lambda v: setattr(pb, "rate", float(v)),  # type: ignore[arg-type]
            Act.SET_LOOP: lambda v: setattr(pb, "loop", bool(v)),
            Act.SET_CAMERA: lambda v: self.cameras.set_mode(str(v)),
            Act.SET_SCENE_CAMERA: lambda v: setattr(self.cameras, "scene_index", int(v)),  # type: ignore[arg-type]
            Act.SET_SHOW: show,
            Act.SET_PLAY_RANGE: play_range,
            Act.SAVE_RIG_AS: lambda v: self.save_rig_as(str(v)),
            Act.GRAB: lambda _: vp.begin("grab"),
            Act.ROTATE: lambda _: vp.begin("rotate"),
            Act.LOCK_X: lambda _: vp.lock("x"),
            Act.LOCK_Y: lambda _: vp.lock("y"),
            Act.CONFIRM: lambda _: vp.confirm(),
            Act.INSERT_KEY: lambda _: vp.insert_at_playhead(),
            Act.DELETE_KEY: lambda _: vp.delete_selected(),
            Act.TOGGLE_REVERSE: lambda _: vp.toggle_reverse(),
            Act.RESET_HANDLES: lambda _: vp.reset_handles(),
            Act.SELECT_ALL: lambda _: vp.select_all(),
        }

    def save_rig_as(self, path: str) -> None:
        """A copy of the selected vehicle's rig as a new file: a name without a folder
        goes in the scene's folder (``.rig.toml`` added); an existing file is never
        overwritten (another vehicle's rig may be that file)."""
        from realtime.model.rig import save_rig

        name = str(path).strip()
        if not name:
            self.say("type a file name for the new rig first")
            return
        target = Path(name).expanduser()
        if not target.name.endswith(".toml"):
            target = target.with_name(target.name + ".rig.toml")
        if not target.is_absolute():
            target = self.scene.take_path.parent / target
        if target.exists():
            self.say(f"{target} exists: pick another name (Ctrl+S saves this rig's own file)")
            return
        rig = self.history.doc.rigs[self.state.selected]
        try:
            save_rig(rig, target)
        except (OSError, RealtimeError) as exc:
            self.say(f"saving the rig failed: {exc}")
            return
        self.say(f"rig saved as {target}")

    def perform(self, request: Request) -> None:
        handler = getattr(self, "_handler_table", None)
        if handler is None:
            handler = self._handler_table = self._handlers()
        handler[request.act](request.value)

    # -- the sections: poll, update, step, upload, draw ------------------------------------

    def poll(self, frame_dt: float) -> FrameInput:
        """Drain every window event of the frame into one snapshot."""
        import glfw

        glfw.poll_events()
        events = self.events.drain()
        requests, self.pending = tuple(self.pending), []
        if self.script is not None:
            controls = self.script.at(self.sim_time)
        else:
            text = self.ui is not None and self.ui.text_focus()
            keyboard = self.state.mode in ("drive", "record") and not text
            controls = self.poller.poll(frame_dt, keyboard=keyboard)
        return FrameInput(controls, events.keys, events.mouse, requests,
                          events.close_requested)

    def update(self, frame: FrameInput) -> None:
        """Apply one frame's input once: panel requests, hotkeys, viewport, autosave."""
        self.controls = frame.controls
        for request in frame.requests:
            if isinstance(request, Request):
                self.perform(request)
            else:
                self.viewport.panel_edit(request)
        for press in frame.keys:
            if self.viewport.typed(press):
                continue
            act = self.actions.resolve(press.key, press.mods, self.context(), press.repeat)
            if act is not None:
                self.perform(Request(act))
            elif not press.repeat:
                unavailable(self, press)
        if frame.controls.record and self.state.question is None:
            self.perform(Request(Act.RECORD))
        if frame.close_requested:
            self.request_quit()
        self.viewport.update(frame.mouse)
        if self.state.message and self.clock() > self.state.message_until:
            self.state.message = ""
        self.recorder.frame()
        self._finish_solves()
        self._maybe_autosave()

    def step(self, dt: float, controls: Controls) -> None:
        """One fixed step: playhead, live vehicle, cameras. Never draws."""
        self.sim_time += dt
        self.playback.step(dt)
        if self.state.mode == "record":
            self.recorder.step(dt, controls)
        elif self.live is not None:
            if controls.reset:
                # The car goes back to where driving began, and the take's time with it,
                # so the other tracks stay in step with the recording.
                self.live.reset()
                self.playback.time = self.drive_start_time
            self.live.step(controls, dt)

    def follow(self, dt: float) -> None:
        """Cameras follow the focus once per displayed frame (their springs are exact for
        any step), so the live car's pose is computed once a frame, not once a step.
        Not while a drag in the view goes on: a camera following the vehicle whose key is
        dragged would move the ground under the mouse, and the key would run away."""
        if dt > 0 and self.viewport.op is None:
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
            self.trail.update(self.live)

    def draw(self) -> None:
        """Panels first (rebuilt into their texture when due), then the 3D view, whose
        last pass composites them."""
        size = self.window.framebuffer_size
        if size[0] < 1 or size[1] < 1:
            return
        panels, covered = None, 0
        if self.ui is not None:
            from realtime.app.ui import UiView

            tier = self.scaled.governor.tier
            self.pending.extend(self.ui.draw(UiView.of(self), self.state.show_ui, size,
                                             tier.panel_hz, tier.panel_nearest))
            panels = self.ui.layer if self.ui.layer.ready(size) else None
            covered = self.ui.covered_rows
            self.view.renderer.timer.lap("panels")
        self.cameras.top.covered = covered / size[1]  # its target above the timeline
        self.scaled.draw(self.cameras.view(), self.ctx.screen, size, panels, covered)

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
            fixed_frame_dt: float | None = None,
            screenshot_every: tuple[int, str | Path] | None = None) -> RunResult:
        """Run until quit (or ``frames_limit`` frames); return what happened.

        ``fixed_frame_dt`` makes each displayed frame advance exactly that much time
        (deterministic smoke tests); otherwise the wall clock drives the accumulator.
        ``screenshot_every`` = (N, folder) saves every N-th frame there (scripted sessions).
        """
        clock = self.sim_clock
        last = self.clock()
        drawn = 0
        shot = None
        started = last
        timer = self.view.renderer.timer  # per-pass laps; no-ops unless a benchmark asks
        while not self.state.quit:
            timer.start()
            now = self.clock()
            wall_dt, last = now - last, now
            frame_dt = fixed_frame_dt if fixed_frame_dt is not None else wall_dt
            if drawn:
                self.scaled.frame(wall_dt * 1000.0)  # the governor sees real frame times
            frame = self.poll(frame_dt)
            self.update(frame)
            steps = clock.advance(frame_dt)
            for _ in range(steps):
                self.step(FIXED_DT, frame.controls)
            self.follow(steps * FIXED_DT)
            timer.lap("update")
            self.upload()
            timer.lap("upload")
            self.draw()
            drawn += 1
            if self.trace is not None:
                self.trace.frame(drawn, self.events.counts, frame.mouse, self.state.mode)
            self._count_fps(frame_dt)
            if screenshot_every is not None and drawn % screenshot_every[0] == 0:
                self.screenshot(Path(screenshot_every[1]) / f"frame_{drawn:05d}.png")
            if self.shot_requested:
                self.shot_requested = False
                stamp = time.strftime("%Y%m%d_%H%M%S")
                path = Path("screenshots") / f"{self.scene.name}_{stamp}_{drawn:05d}.png"
                self.say(f"screenshot: {self.screenshot(path)}")
            if frames_limit is not None and drawn >= frames_limit:
                if screenshot is not None:
                    shot = self.screenshot(screenshot)
                self.window.swap()
                break
            self.window.swap()
            timer.lap("present")
        elapsed = self.clock() - started
        return self.result(drawn, elapsed, shot)

    def result(self, drawn: int, elapsed: float, shot: str | None) -> RunResult:
        i = self.state.selected
        report = [{"key": r.index, "t": r.t, "lateness": r.lateness, "miss": r.miss}
                  for r in self.view.motions[i].key_report]
        return RunResult(frames=drawn, sim_time=self.sim_time,
                         fps=drawn / elapsed if elapsed > 0 else 0.0,
                         live=self.live_state(), screenshot=shot, mode=self.state.mode,
                         dirty=self.dirty, quit=self.state.quit, selected=i,
                         selected_keys=sorted(self.state.selected_keys),
                         camera=self.cameras.describe(), show_ui=self.state.show_ui,
                         playback_time=self.playback.time, playing=self.playback.playing,
                         undo=self.history.undo_label, key_report=report,
                         view=self.scaled.describe(), start_tier=self.scaled.start_tier,
                         sim_ratio=self.sim_clock.ratio,
                         recordings=self.recorder.log.entries, messages=list(self.state.said),
                         panels={} if self.ui is None else
                         {name: list(r) for name, r in self.ui.window_rects.items()},
                         key_labels=[] if self.ui is None else list(self.ui.labels))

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
            "name": car.name, "time": car.time, "x": car.x, "y": car.y, "heading": car.psi,
            "speed": car.speed,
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
