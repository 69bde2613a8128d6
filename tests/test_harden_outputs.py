"""Outputs never land outside their target or over the wrong thing, and multi-file
outputs appear whole or not at all, even when the writer is killed (SIGKILL) mid-way."""

from __future__ import annotations

import dataclasses
import json
import os
import random
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from test_export_common import read_gltf, synthetic_scene

from realtime.errors import RealtimeError
from realtime.export.bake import ExportScene, VehicleExport
from realtime.export.chan import read_chan, write_chan
from realtime.export.csv import write_csv
from realtime.export.gltf import write_gltf
from realtime.model.atomic import check_target, safe_file_name, write_atomic

KILL_TRIALS = int(os.environ.get("REALTIME_KILL_TRIALS", "12"))  # per writer


@pytest.fixture(scope="module")
def scenes():
    return synthetic_scene(count=1, frames=6), synthetic_scene(count=2, frames=9)


def named(scene: ExportScene, name: str) -> ExportScene:
    v = scene.vehicles[0]
    motion = dataclasses.replace(v.motion, name=name)
    return ExportScene(name=scene.name, fps=scene.fps, source=scene.source,
                       vehicles=(VehicleExport(motion, v.body, v.wheels, v.color),))


def test_device_and_fifo_targets_are_refused(tmp_path):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    for target in (Path("/dev/null"), fifo):
        with pytest.raises(RealtimeError, match="device, FIFO or socket"):
            check_target(target)
    assert fifo.exists() and not fifo.is_file()
    with pytest.raises(RealtimeError, match="root folder"):
        check_target("/", folder=True)


def test_solve_out_onto_a_fifo_leaves_it(tmp_path, scenes):
    fifo = tmp_path / "motion.csv"
    os.mkfifo(fifo)
    with pytest.raises(RealtimeError, match="device, FIFO"):
        write_csv([scenes[0].vehicles[0].motion], fifo)
    assert not fifo.is_file()


@pytest.mark.parametrize("bad", ["..", ".", "a/../../b", "x" * 400, "\udcff", "", "con\0x"])
def test_user_names_become_plain_file_names(bad):
    name = safe_file_name(bad)
    assert name and name not in (".", "..") and "/" not in name and "\0" not in name
    assert len(name.encode("utf-8")) <= 200


@pytest.mark.parametrize("bad", ["..", "../..", "a/../b", "-", "x" * 300])
def test_chan_with_hostile_track_name_stays_inside_out(tmp_path, scenes, bad):
    out = tmp_path / "out" / "chan"
    out.parent.mkdir()
    files = write_chan(named(scenes[0], bad), out)
    inside = out.resolve()
    for f in files:
        assert inside in f.resolve().parents
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["chan"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_chan_refuses_a_folder_of_other_files(tmp_path, scenes):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(RealtimeError, match="no export.json"):
        write_chan(scenes[0], tmp_path)
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_gltf_pair_always_matches_and_old_bin_goes(tmp_path, scenes):
    target = tmp_path / "cars.gltf"
    write_gltf(scenes[0], target)
    write_gltf(scenes[1], target)
    doc, blob = read_gltf(target)
    assert len(blob) == doc["buffers"][0]["byteLength"]
    want = sorted(["cars.gltf", doc["buffers"][0]["uri"]])
    assert sorted(p.name for p in tmp_path.iterdir()) == want


def _kill_trials(tmp_path: Path, write, check, clean=None, trials: int = KILL_TRIALS) -> int:
    """Fork a child writing ``write(i)`` in a loop, SIGKILL it at a random moment,
    ``check()`` what is on disk; return how many kills landed while writing."""
    rng = random.Random(16)
    write(0)  # an old version on disk
    for trial in range(trials):
        pid = os.fork()
        if pid == 0:  # child: write forever, alternating contents
            try:
                i = 1
                while True:
                    write(i)
                    i += 1
            finally:
                os._exit(0)
        time.sleep(rng.uniform(0.0, 0.08))
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        check()
        write(trial)  # a rerun replaces cleanly, leftovers included
        check()
        if clean is not None:
            clean()
        leftovers = [p.name for p in tmp_path.rglob(".*tmp*")]
        assert leftovers == [], f"trial {trial}: temporaries left: {leftovers}"
    return trials


def test_killed_gltf_export_leaves_a_matching_pair(tmp_path, scenes):
    target = tmp_path / "cars.gltf"

    def check():
        doc, blob = read_gltf(target)
        assert len(blob) == doc["buffers"][0]["byteLength"]

    def clean():
        bins = sorted(p.name for p in tmp_path.glob("*.bin"))
        assert bins == [read_gltf(target)[0]["buffers"][0]["uri"]], f"stray buffers: {bins}"

    _kill_trials(tmp_path, lambda i: write_gltf(scenes[i % 2], target), check, clean)


def test_killed_chan_export_never_mixes_old_and_new(tmp_path, scenes):
    out = tmp_path / "chan"

    def check():
        manifest = json.loads((out / "export.json").read_text())
        lengths = {len(read_chan(out / n["file"])) for n in manifest["nodes"]}
        frames = manifest["frame_end"] - manifest["frame_start"] + 1
        assert lengths == {frames}, f"mixed export: {lengths} rows, manifest says {frames}"

    _kill_trials(tmp_path, lambda i: write_chan(scenes[i % 2], out), check)


def test_killed_save_keeps_old_or_new(tmp_path):
    target = tmp_path / "take.json"
    texts = ["old " * 1000, "new " * 200000]

    def check():
        assert target.read_text() in texts

    _kill_trials(tmp_path, lambda i: write_atomic(target, texts[i % 2]), check)


def test_killed_recording_journal_loses_at_most_a_second(tmp_path):
    """A recording killed at random: its journal reads back (a cut last line is dropped)
    and holds every sample up to at most FLUSH_INTERVAL (<= 1 s) before the kill."""
    import mmap
    import struct

    from realtime.capture.journal import (
        FLUSH_INTERVAL,
        JournalHeader,
        JournalWriter,
        read_journal,
    )

    assert FLUSH_INTERVAL <= 1.0
    rng = random.Random(6)
    shared = mmap.mmap(-1, 8)
    for trial in range(KILL_TRIALS):
        path = tmp_path / f"take{trial}.take.json.journal"
        shared[:8] = struct.pack("d", -1.0)
        pid = os.fork()
        if pid == 0:
            try:
                writer = JournalWriter(path, JournalHeader(track="car", rig="car.rig.toml"))
                i = 0
                while True:  # recording time runs at 240 samples a second, faster than real
                    t = i / 240.0
                    writer.append(t, t * 10.0, 0.0, 0.0, 10.0, 0)
                    shared[:8] = struct.pack("d", t)
                    i += 1
            finally:
                os._exit(0)
        time.sleep(rng.uniform(0.05, 0.3))
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        last = struct.unpack("d", shared[:8])[0]
        journal = read_journal(path)
        kept = journal.samples[-1, 0] if len(journal.samples) else 0.0
        assert last - kept <= FLUSH_INTERVAL + 1.0 / 240 + 1e-9, (trial, last, kept)
        times = journal.samples[:, 0]
        assert np.all(np.diff(times) > 0)
        np.testing.assert_allclose(journal.samples[:, 1], times * 10.0)


def _demo_copy(tmp_path: Path) -> Path:
    """The default scene's take and rigs in a folder of their own (saves go there)."""
    import shutil

    root = Path(__file__).resolve().parent.parent / "scenes"
    shutil.copytree(root / "default", tmp_path / "scenes" / "default")
    shutil.copytree(root / "models", tmp_path / "scenes" / "models")
    return tmp_path / "scenes" / "default"


def test_killed_editor_save_and_autosave_keep_each_file_old_or_new(tmp_path):
    """The editor's Ctrl+S (rigs, then the take) and its autosave, killed at random: every
    file reads back as the old version or the new one, never half of either."""
    from realtime.app import edit
    from realtime.model.rig import load_rig, rig_to_dict
    from realtime.model.scene import load_scene
    from realtime.model.take import load_take, take_to_dict

    scene = load_scene(_demo_copy(tmp_path))
    base = edit.Document(scene.take, tuple(t.rig for t in scene.tracks),
                         tuple(str(t.rig_path) for t in scene.tracks))
    rig_file = base.rig_files[0]
    faster = dataclasses.replace(base.rigs[0].limits, max_speed_kmh=77.0)
    changed = edit.History(base)
    changed.do(edit.move_keys(base, 0, range(len(base.tracks[0].keys)), 3.0, -2.0))
    changed.do(edit.change_rig(changed.doc, rig_file,
                               dataclasses.replace(base.rigs[0], limits=faster)))
    docs = (base, changed.doc)
    takes = [take_to_dict(d.take) for d in docs]
    rigs = [rig_to_dict(d.rig_of(rig_file)) for d in docs]
    take_path = scene.take_path
    autosave = edit.autosave_path(take_path)

    def write(i: int) -> None:
        doc = docs[i % 2]
        edit.write_autosave(doc, take_path)
        edit.save_document(doc, take_path)

    def check() -> None:
        assert take_to_dict(load_take(take_path)) in takes
        assert rig_to_dict(load_rig(rig_file)) in rigs
        if autosave.exists():  # written, not yet removed by the save that follows it
            saved = json.loads(autosave.read_text())
            assert saved["take"] in takes

    assert _kill_trials(take_path.parent, write, check) == KILL_TRIALS


def test_killed_recording_recovers_all_but_the_last_second(tmp_path):
    """The program's recording (:class:`Recording`: fitting keys as it drives, journaling
    beside the take), killed at random: the recovery turns the journal into a new take
    that reaches to within FLUSH_INTERVAL (<= 1 s) of where the car was at the kill."""
    import mmap
    import struct

    from realtime.app.input import Controls
    from realtime.capture.drive import LiveVehicle
    from realtime.capture.journal import FLUSH_INTERVAL, journal_path
    from realtime.capture.recording import Recording, recover_recording
    from realtime.model.scene import load_scene
    from realtime.model.take import load_take
    from realtime.solver.scene import solve_scene

    scene = load_scene(_demo_copy(tmp_path))
    motions = solve_scene(scene)
    track = scene.take.tracks[1]
    start = 2.0
    dt = 1 / 120

    def record(seconds: float | None, shared=None) -> None:
        motion = motions[1]
        car = LiveVehicle.from_motion(scene.tracks[1].rig, motion,
                                      int(start * motion.fps), terrain=scene.terrain)
        rec = Recording(scene.take_path, track.name, track.rig, car, car.time)
        steps = 0
        while seconds is None or rec.elapsed < seconds:
            steer = 0.6 if (steps // 120) % 2 else -0.6
            rec.step(Controls(throttle=0.7, steer=steer), dt)
            steps += 1
            if steps % 4 == 0:
                rec.frame()
            if shared is not None:
                shared[:8] = struct.pack("d", car.time)
        rec.discard()

    record(0.5)  # compile the kernels before forking
    rng = random.Random(7)
    shared = mmap.mmap(-1, 8)
    before = len(load_take(scene.take_path).track(track.name).takes)
    for trial in range(KILL_TRIALS):
        shared[:8] = struct.pack("d", -1.0)
        pid = os.fork()
        if pid == 0:
            try:
                record(None, shared)
            finally:
                os._exit(0)
        time.sleep(rng.uniform(0.3, 1.2))
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        last = struct.unpack("d", shared[:8])[0]
        assert last > start, "the child never recorded"
        recovered = recover_recording(scene.take_path)
        assert not journal_path(scene.take_path).exists()
        saved = load_take(scene.take_path).track(track.name)
        assert len(saved.takes) == max(before, 1) + trial + 1
        assert saved.takes[-1].source == "recovered"
        reached = start + recovered.seconds
        assert last - reached <= FLUSH_INTERVAL + dt + 1e-9, (trial, last, reached)
        # the keys reach as far: a drive that ends moving keys its last whole frame
        assert saved.keys[-1].t >= reached - 1 / scene.fps - 1e-9
