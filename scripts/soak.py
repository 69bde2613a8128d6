"""Soak: the interactive program plays, drives, records and edits for many frames; memory
and GL names must stay flat.

    xvfb-run -a python scripts/soak.py --frames 20000 [--scene scenes/default]

Runs :class:`realtime.app.loop.App` in a real (Xvfb) window with a fixed frame step of
1/60 s on a copy of the scene (its take file is saved into, so the shipped one is left
alone), in chunks that cycle through the program's four modes, selecting the next vehicle
each cycle, after a warm-up in every mode:

- **play**: the take plays.
- **drive**: the selected vehicle is driven live from a control script (throttle,
  steering both ways, braking) while the others play.
- **record**: the record action arms the vehicle at the playhead, the count-down plays,
  the same script drives the recording (fitted into keys as it goes, journaled beside
  the take) and the record action stops it: the drive becomes the track's next take,
  saved with the take file and the journal removed.
- **edit**: edit mode, then through the panels' and hotkeys' requests: scrub, insert a
  key at the playhead, move it (previewed, then committed), retime it, turn it, reset its
  handles, undo four times, redo four times, delete it, undo the delete, save; autosaves
  run in between (every ``--autosave-s`` wall seconds while there is unsaved work).

Every action goes in as a :class:`~realtime.app.actions.Request` that the frame loop's
``update()`` applies, as a key press or a panel button would. After each chunk it records
the resident memory and how many GL buffers, textures, framebuffers, vertex arrays and
programs exist (``glIs*`` over every name handed out). Prints one line per chunk and a
JSON summary; exit code 1 when memory grew more than 5 % after warm-up, a GL object count
grew, or a recording or an edit cycle did not end as it should.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

PAGE = os.sysconf("SC_PAGE_SIZE")
KINDS = ("buffer", "texture", "framebuffer", "vertex_array", "program")
MODES = ("play", "drive", "record", "edit")


def resident_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE / 1e6


def live_objects(ctx) -> dict[str, int]:
    """How many GL objects of each kind exist: every name up to the next free one, asked
    with ``glIs*`` (PyOpenGL, on the window's current context)."""
    from OpenGL import GL

    buf = ctx.buffer(reserve=16)
    tex = ctx.texture((2, 2), 4)
    fbo = ctx.framebuffer(color_attachments=[tex])
    prog = ctx.program(vertex_shader="#version 330\nin vec2 p; void main() "
                       "{ gl_Position = vec4(p, 0, 1); }",
                       fragment_shader="#version 330\nout vec4 c; void main() { c = vec4(1); }")
    vao = ctx.vertex_array(prog, [(buf, "2f", "p")])
    tops = {"buffer": (buf.glo, GL.glIsBuffer), "texture": (tex.glo, GL.glIsTexture),
            "framebuffer": (fbo.glo, GL.glIsFramebuffer),
            "vertex_array": (vao.glo, GL.glIsVertexArray), "program": (prog.glo, GL.glIsProgram)}
    for obj in (vao, prog, fbo, tex, buf):
        obj.release()
    ctx.finish()
    return {kind: sum(bool(test(i)) for i in range(1, top + 64)) for kind, (top, test)
            in tops.items()}


def copy_scene(scene_path: str, into: Path) -> Path:
    """The scene folder copied under ``into`` with its sibling folders (the shipped rigs
    name their models as ``../../models/...``), so saves never touch the original."""
    folder = Path(scene_path).resolve()
    if folder.is_file():
        folder = folder.parent
    for sibling in folder.parent.iterdir():
        if sibling.is_dir():
            shutil.copytree(sibling, into / sibling.name)
    return into / folder.name


class Driver:
    """Feeds the app requests between frames and runs it, counting what each cycle did."""

    def __init__(self, app, autosave_path: Path) -> None:
        self.app = app
        self.autosave_path = autosave_path
        self.recordings = 0
        self.edit_cycles = 0
        self.autosaves = 0
        self.failures: list[str] = []
        self.frames = 0

    def run(self, n: int, *requests) -> None:
        if n <= 0:
            return
        self.app.pending.extend(requests)
        result = self.app.run(n, None, 1 / 60)
        self.frames += result.frames

    def play(self, n: int) -> None:
        from realtime.app.actions import Act, Request

        self.run(n, Request(Act.SET_MODE, "play"))

    def drive(self, n: int, vehicle: int) -> None:
        from realtime.app.actions import Act, Request

        self.run(n, Request(Act.SELECT_VEHICLE, vehicle), Request(Act.SET_MODE, "drive"))

    def record(self, n: int, vehicle: int) -> None:
        """Arm, count down, record, stop: one more take on disk, no journal left."""
        from realtime.app.actions import Act, Request
        from realtime.capture.journal import journal_path
        from realtime.model.take import load_take

        app = self.app
        take_path = app.scene.take_path
        before = len(app.recorder.log.entries)
        self.run(n - 1, Request(Act.SET_MODE, "play"), Request(Act.SELECT_VEHICLE, vehicle),
                 Request(Act.RECORD))
        if app.state.mode != "record" or app.recorder.session is None:
            self.failures.append(f"record: not recording after arming (mode {app.state.mode})")
        self.run(1, Request(Act.RECORD))
        if len(app.recorder.log.entries) != before + 1:
            self.failures.append("record: the recording did not become a take (count-down "
                                 "longer than the chunk?)")
            return
        done = app.recorder.log.entries[-1]
        saved = load_take(take_path).track(done["track"])
        if saved.active_take != done["take"] or journal_path(take_path).exists():
            self.failures.append(f"record: take {done['take']} of {done['track']} not saved "
                                 "or its journal left behind")
        self.recordings += 1  # the run report keeps the newest two drives' samples only

    def edit(self, n: int, vehicle: int) -> None:
        """One edit cycle; the take on disk ends with one more key on the vehicle."""
        from realtime.app import edit
        from realtime.app.actions import Act, Request
        from realtime.app.viewport import PanelEdit
        from realtime.model.take import load_take

        app = self.app
        i = vehicle % len(app.scene.tracks)
        track_keys = len(app.history.doc.tracks[i].keys)
        motion = app.view.motions[i]
        times = [k.t for k in app.history.doc.tracks[i].keys]
        # Between the two keys furthest apart: room to insert, move and retime.
        gaps = [(b - a, a) for a, b in zip(times, times[1:], strict=False)]
        gap, start = max(gaps) if gaps else (0.0, times[0])
        frame = int(round((start + gap / 2) * motion.fps)) if gaps else motion.frame_count // 2

        def selected() -> tuple[int, ...]:
            return tuple(sorted(app.state.selected_keys))

        def key(k: int):
            return app.history.doc.tracks[i].keys[k]

        steps = [
            lambda: [Request(Act.SET_MODE, "play"), Request(Act.SELECT_VEHICLE, i),
                     Request(Act.SET_MODE, "edit"), Request(Act.SCRUB, frame)],
            lambda: [Request(Act.INSERT_KEY)],
            lambda: [PanelEdit(edit.move_keys(app.history.doc, i, selected(), 0.5, -0.3),
                               final=False)],
            lambda: [PanelEdit(edit.move_keys(app.history.doc, i, selected(), 0.5, -0.3))],
            lambda: [PanelEdit(edit.retime_keys(app.history.doc, i, selected(), 0.05,
                                                motion.fps))],
            lambda: [PanelEdit(edit.edit_key(app.history.doc, i, selected()[0], "turn key",
                                             heading_deg=key(selected()[0]).heading_deg + 4))],
            lambda: [Request(Act.RESET_HANDLES)],
            lambda: [Request(Act.UNDO)] * 4,
            lambda: [Request(Act.REDO)] * 4,
            lambda: [Request(Act.DELETE_KEY)],
            lambda: [Request(Act.UNDO)],
            lambda: [Request(Act.SAVE)],
        ]
        every = max(1, n // len(steps))
        used = 0
        for step_n, step in enumerate(steps):
            if step_n == len(steps) - 1 and self.autosave_path.exists():
                self.autosaves += 1  # the unsaved edits were autosaved meanwhile
            try:
                requests = step()
            except (IndexError, ValueError) as exc:  # nothing selected: insert failed
                self.failures.append(f"edit step {step_n}: {exc} ({app.state.message})")
                requests = []
            count = every if step_n < len(steps) - 1 else max(1, n - used)
            self.run(count, *requests)
            used += count
        keys_now = len(app.history.doc.tracks[i].keys)
        saved = load_take(app.scene.take_path).tracks[i]
        if keys_now != track_keys + 1 or len(saved.keys) != keys_now or app.dirty:
            self.failures.append(f"edit: {track_keys} -> {keys_now} keys, {len(saved.keys)} "
                                 f"saved, dirty {app.dirty} ({app.state.message})")
        self.edit_cycles += 1

    def chunk(self, mode: str, n: int, vehicle: int) -> None:
        if mode == "play":
            self.play(n)
        elif mode == "drive":
            self.drive(n, vehicle)
        elif mode == "record":
            self.record(n, vehicle)
        else:
            self.edit(n, vehicle)


def soak(scene_path: str, frames: int, chunk: int, size: tuple[int, int], warmup: int,
         target_fps: float, countdown: float, autosave_s: float) -> dict:
    import realtime.app.loop as loop
    from realtime.app.edit import autosave_path
    from realtime.app.input import ControlScript
    from realtime.model.scene import load_scene
    from realtime.render.context import open_window

    work = Path(tempfile.mkdtemp(prefix="soak."))
    try:
        scene = load_scene(copy_scene(scene_path, work))
        window = open_window(*size, "soak", vsync=False)
        seconds = (frames + warmup) / 60.0 + 10
        entries = []
        t = 0.0
        pattern = ["throttle=1", "throttle=0.6,steer=1", "throttle=0.6,steer=-1", "brake=1"]
        while t < seconds:
            entries.append(f"{t:g}:{pattern[int(t / 2) % len(pattern)]}")
            t += 2.0
        script = ControlScript.parse("; ".join(entries), "soak script")
        loop.AUTOSAVE_S = autosave_s
        app = loop.App(window, scene, script=script, ui=True, target_fps=target_fps)
        app.recorder.countdown = countdown
        driver = Driver(app, autosave_path(scene.take_path))
        rows = []
        try:
            # Warm-up: every mode once, the governor settles on its tier, kernels compile.
            for n_mode, mode in enumerate(MODES):
                driver.chunk(mode, max(1, warmup // len(MODES)), n_mode)
            driver.play(1)
            driver.frames = 0
            rows.append({"frames": 0, "rss_mb": round(resident_mb(), 1), "mode": "warm-up",
                         **live_objects(app.ctx)})
            print(json.dumps(rows[-1]), flush=True)
            index = 0
            while driver.frames < frames:
                n = min(chunk, frames - driver.frames)
                mode = MODES[index % len(MODES)]
                driver.chunk(mode, n, 1 + index // len(MODES))
                rows.append({"frames": driver.frames, "rss_mb": round(resident_mb(), 1),
                             "mode": mode, **live_objects(app.ctx)})
                print(json.dumps(rows[-1]), flush=True)
                index += 1
        finally:
            app.close()
            window.close()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    warm = rows[0]
    growth = (rows[-1]["rss_mb"] - warm["rss_mb"]) / warm["rss_mb"]
    climbing = sorted(k for k in KINDS if rows[-1][k] > warm[k])
    return {"frames": driver.frames, "rss_warm_mb": warm["rss_mb"],
            "rss_end_mb": rows[-1]["rss_mb"], "rss_max_mb": max(r["rss_mb"] for r in rows),
            "growth": growth, "objects_growing": climbing,
            "objects_end": {k: rows[-1][k] for k in KINDS},
            "recordings": driver.recordings, "edit_cycles": driver.edit_cycles,
            "autosaves": driver.autosaves, "failures": driver.failures}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scene", default="scenes/default")
    parser.add_argument("--frames", type=int, default=20000)
    parser.add_argument("--chunk", type=int, default=1000)
    parser.add_argument("--size", default="320x180")
    parser.add_argument("--warmup", type=int, default=2000,
                        help="frames before measuring, shared by the four modes")
    parser.add_argument("--target-fps", type=float, default=1.0,
                        help="the governor's target (default 1: it settles on the top tier, "
                        "so tier changes under a loaded machine do not count as growth)")
    parser.add_argument("--countdown", type=float, default=3.0,
                        help="the recording count-down in seconds (the program's is 3)")
    parser.add_argument("--autosave-s", type=float, default=5.0,
                        help="wall seconds between autosaves of unsaved edits (the "
                        "program's is 60)")
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    summary = soak(args.scene, args.frames, args.chunk, (width, height), args.warmup,
                   args.target_fps, args.countdown, args.autosave_s)
    print(json.dumps(summary))
    ok = summary["growth"] < 0.05 and not summary["objects_growing"] and not summary["failures"]
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
