"""``run.py bench edit``: from an edit command to the updated frame's solved motion.

21 vehicles on the rough course (its three tracks, seven times each, side by side). Each
sample applies one command through the history (a key drag, a retime, a rig change),
re-solves only the edited vehicle, ground included, puts its motion back among the
others and reads the frame's pose for all vehicles: what the program does between a
mouse move and the redrawn frame (the edited vehicle's path and key lines welded for
drawing included), less the GL upload. Prints median and 95th percentile of the whole and
of the solver's work alone, whose target is one 60 Hz frame (16.7 ms), and that work's CPU
time (on a shared machine the wall-time tail is mostly other programs' turns).

The edited vehicle re-solves as the app does it (:mod:`realtime.app.solving`): from its
motion before the edit, at most ``GROUND_BUDGET`` ground frames (the playhead's among
them) in the edit's frame and the rest over the next frames, timed as "rest"; where the
edit changes the timeline's length (a vehicle slowed until it is late), the others follow
it in the same solve.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from realtime.app import edit
from realtime.app.overlaycache import track_lines
from realtime.app.rigpanel import set_field
from realtime.app.solving import GROUND_BUDGET, finish_pending, resolve_edit, solve_tracks
from realtime.model.scene import load_scene
from realtime.render import overlays
from realtime.render.frames import MotionFrames
from realtime.render.overlays import line_levels
from realtime.solver.zerocache import forget

ROOT = Path(__file__).resolve().parents[2]
FRAME_MS = 1000.0 / 60.0
COPIES = 7


def bench_document(scene_path: Path) -> tuple[edit.Document, object]:
    """21 tracks: the scene's tracks side by side, each on its own rig file."""
    scene = load_scene(scene_path)
    tracks, rigs, files = [], [], []
    for copy in range(COPIES):
        offset = 1.2 * (copy - COPIES // 2)
        for track, scene_track in zip(scene.take.tracks, scene.tracks, strict=True):
            keys = tuple(replace(k, x=k.x + offset) for k in track.keys)
            tracks.append(replace(track, name=f"{track.name}_{copy}", keys=keys))
            rigs.append(scene_track.rig)
            files.append(f"{scene_track.rig_path}#{copy}")
    take = replace(scene.take, tracks=tuple(tracks))
    return edit.Document(take, tuple(rigs), tuple(files)), scene.terrain


def edit_for(kind: str, doc: edit.Document, rng: np.random.Generator) -> edit.Command:
    i = int(rng.integers(len(doc.tracks)))
    keys = doc.tracks[i].keys
    k = int(rng.integers(1, len(keys)))
    if kind == "key drag":
        return edit.move_keys(doc, i, [k], float(rng.uniform(-0.5, 0.5)),
                              float(rng.uniform(-0.5, 0.5)))
    if kind == "retime":
        return edit.retime_keys(doc, i, [k], float(rng.uniform(-0.3, 0.3)), doc.take.fps)
    rig = doc.rigs[i]
    speed = float(rng.uniform(30.0, 90.0))
    return edit.change_rig(doc, doc.rig_files[i], set_field(rig, "limits", "max_speed_kmh",
                                                            speed))


@dataclass
class Timings:
    """Per edit (ms): the whole path to the frame, the solver's work, and with ``--compare``
    the full re-solve of the edited vehicle (every frame through the ground stage) and the
    largest distance between the two answers' bodies (m)."""

    totals: list[float] = field(default_factory=list)
    solves: list[float] = field(default_factory=list)
    solve_cpu: list[float] = field(default_factory=list)  # the solve's CPU time (thread)
    rest: list[float] = field(default_factory=list)  # finishing the ground, next frames
    steps: list[int] = field(default_factory=list)  # displayed frames those took
    full: list[float] = field(default_factory=list)
    apart: float = 0.0


def time_edits(kind: str, repeats: int, doc: edit.Document, terrain: object,
               motions: list, compare: bool = False) -> Timings:
    """Timings of ``repeats`` edits; edits accumulate like a user's drags do. The edited
    vehicle re-solves as the app does it: given its motion before the edit, only the frames
    the edit moved go through the ground stage again, at most ``GROUND_BUDGET`` of them (the
    playhead's among them) in the edit's frame and the rest over the next frames."""
    history = edit.History(doc)
    rng = np.random.default_rng(3)
    frames = MotionFrames(list(motions))
    out = Timings()
    for n in range(repeats):
        start = time.perf_counter()
        before = history.doc
        touched = history.do(edit_for(kind, history.doc, rng))
        solve_start, cpu_start = time.perf_counter(), time.thread_time()
        earlier = [(before.rigs[i], motions[i]) for i in touched]
        playhead = n % frames.frame_count
        changed = resolve_edit(history.doc, terrain, motions, touched, earlier, GROUND_BUDGET,
                               playhead)
        solved, cpu_end = time.perf_counter(), time.thread_time()
        for i, motion in changed.items():
            motions[i] = motion
        frames = frames.updated(changed)
        frames.pose(playhead)
        for i in touched:  # the edited vehicle's path and key lines, welded for drawing
            intent, over = track_lines(history.doc.tracks[i].keys, motions[i], (1, 1, 1),
                                       1.0, True, True)
            line_levels(*overlays.merge([intent, over]))
        end = time.perf_counter()
        out.totals.append((end - start) * 1e3)
        out.solves.append((solved - solve_start) * 1e3)
        out.solve_cpu.append((cpu_end - cpu_start) * 1e3)
        rest_start, steps = time.perf_counter(), 0
        while any(m.ground_pending is not None for m in motions):
            for i, motion in finish_pending(history.doc, terrain, motions, playhead).items():
                motions[i] = motion
            steps += 1
        out.rest.append((time.perf_counter() - rest_start) * 1e3)
        out.steps.append(steps)
        solved_motions = [motions[i] for i in touched]
        if compare:  # the same edit solved in full, for the figures and the agreement
            forget()  # from scratch: no zero rig remembered
            full_start = time.perf_counter()
            full = solve_tracks(history.doc, terrain, touched)
            out.full.append((time.perf_counter() - full_start) * 1e3)
            for a, b in zip(full, solved_motions, strict=True):
                out.apart = max(out.apart, float(np.abs(a.body - b.body).max()))
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=60, help="timed edits per kind")
    parser.add_argument("--scene", default=str(ROOT / "scenes" / "rough"),
                        help="scene whose tracks are copied to 21 vehicles")
    parser.add_argument("--compare", action="store_true",
                        help="also time each edit re-solved in full (every frame through the "
                             "ground stage) and report how far the two answers lie apart")


def _p95(values: list[float]) -> float:
    return float(np.percentile(values, 95))


def run(args: argparse.Namespace) -> int:
    doc, terrain = bench_document(Path(args.scene))
    motions = solve_tracks(doc, terrain)  # also compiles and warms every kernel
    frames = motions[0].frame_count
    print(f"edit: {len(doc.tracks)} vehicles x {frames} frames on {Path(args.scene).name}, "
          f"terrain {getattr(terrain, 'triangle_count', 0)} triangles; "
          f"{args.repeats} edits per kind")
    print(f"load average {os.getloadavg()[0]:.2f} (other work on the machine slows every row)")
    print("total: command, re-solve, frame stack and the edited vehicle's lines; solve: the "
          "solver's work alone (the target: inside one 60 Hz frame, 16.7 ms)")
    print("cpu p95: the solve's own CPU time (wall time less the time the shared machine ran "
          "other work meanwhile)")
    print(f"the rest of the ground (over {GROUND_BUDGET} frames) is finished over the next "
          "frames: 'rest' is that work in all, 'frames' how many displayed frames it took")
    head = (f"{'edit':>11} {'total med':>10} {'total p95':>10} {'solve med':>10} "
            f"{'solve p95':>10} {'cpu p95':>8} {'rest med':>9} {'frames':>6}")
    if args.compare:
        head += f" {'full med':>9} {'full p95':>9} {'apart m':>8}"
    print(head + f" {'target':>7}")
    ok = True
    for kind in ("key drag", "retime", "rig change"):
        time_edits(kind, 3, doc, terrain, list(motions), args.compare)  # warm this path
        t = time_edits(kind, args.repeats, doc, terrain, list(motions), args.compare)
        solve_med, solve_p95 = statistics.median(t.solves), _p95(t.solves)
        inside = "met" if solve_med <= FRAME_MS and solve_p95 <= FRAME_MS else "missed"
        ok &= inside == "met"
        row = (f"{kind:>11} {statistics.median(t.totals):>10.2f} {_p95(t.totals):>10.2f} "
               f"{solve_med:>10.2f} {solve_p95:>10.2f} {_p95(t.solve_cpu):>8.2f} "
               f"{statistics.median(t.rest):>9.2f} "
               f"{max(t.steps):>6}")
        if args.compare:
            row += f" {statistics.median(t.full):>9.2f} {_p95(t.full):>9.2f} {t.apart:>8.1e}"
        print(row + f" {inside:>7}")
    print("target met: the solve's median and p95 inside one 60 Hz frame" if ok else
          "target missed on this run (see load average)")
    return 0
