"""Recording in the real window: Shift+R arms, the count-down plays the take up to the
start, the held keys drive the car, Shift+R stops; the saved take file holds the drive as
a new take beside the old one, and it solves back to the drive."""

from __future__ import annotations

import numpy as np
import pytest

from realtime.capture.fitreport import fit_report
from realtime.capture.journal import journal_path
from realtime.capture.keyfit import FitSettings, Samples
from realtime.model.scene import load_scene
from realtime.model.take import load_take
from tests.app_session import session
from tests.render_scenes import STRAIGHT, straight_scene


def test_record_a_take_in_the_window(xvfb, tmp_path):
    scene = straight_scene(tmp_path / "scene")
    steps = [
        ["key", "space", "Home"],  # pause at the start of the take
        ["key", "shift+r"],  # arm there: a 3 s count-down (the take waits at its start)
        ["sleep", "3.5"],  # the count-down is over: the held keys drive
        ["keydown", "w"],
        ["sleep", "3"],
        ["keydown", "a"],
        ["sleep", "1.5"],
        ["keyup", "a"],
        ["sleep", "1"],
        ["keyup", "w"],
        ["key", "shift+r"],  # stop: the take is fitted and saved
        ["key", "shift+n"],  # a second vehicle beside the first, selected
        ["key", "space", "Home"],
        ["key", "shift+r"],  # record it while the first plays its new take
        ["sleep", "3.5"],
        ["keydown", "w"],
        ["sleep", "3"],
        ["keyup", "w"],
        ["key", "shift+r"],
        ["key", "Escape"],  # quits: nothing unsaved
    ]
    report = session(xvfb, scene, steps, ["--camera", "above"], tmp_path / "run.json")
    assert report["quit"] and not report["dirty"]
    assert len(report["recordings"]) == 2
    recording = report["recordings"][0]
    saved = load_take(scene / "take.take.json")
    track = saved.tracks[0]
    # The chase is built one car at a time: the added vehicle has its own recorded take.
    assert len(saved.tracks) == 2 and report["recordings"][1]["track"] == saved.tracks[1].name
    assert [r.source for r in saved.tracks[1].takes] == ["hand", "drive"]  # parked, driven
    assert saved.tracks[1].keys[-1].t - saved.tracks[1].keys[0].t > 2.0
    assert [r.source for r in track.takes] == ["hand", "drive"]
    assert track.active_take == 2 == recording["take"]
    assert [k.x for k in track.takes[0].keys] == [k["x"] for k in STRAIGHT]  # kept
    assert not journal_path(scene / "take.take.json").exists()
    drive = recording["drive"]
    samples = Samples.of(*(np.asarray(drive[n]) for n in ("time", "x", "y", "psi", "speed")),
                         np.asarray(drive["limit_flags"]), np.asarray(drive["steer"]))
    assert samples.time[-1] - samples.time[0] > 2.0  # it drove
    assert np.hypot(samples.x[-1] - samples.x[0], samples.y[-1] - samples.y[0]) > 2.0
    loaded = load_scene(scene)
    result = fit_report(loaded.tracks[0].rig, list(track.keys), samples, fps=loaded.fps)
    tolerance = FitSettings().tolerance
    assert result.intent_position_error <= tolerance + 1e-6
    assert result.max_position_error <= tolerance + 1e-3, result.summary()


def test_adding_a_vehicle_is_one_undoable_edit(tmp_path):
    from realtime.app import edit

    scene = load_scene(straight_scene(tmp_path / "scene", own_rig=True))  # the save writes it
    doc = edit.Document(scene.take, tuple(t.rig for t in scene.tracks),
                        tuple(str(t.rig_path) for t in scene.tracks))
    history = edit.History(doc)
    cmd = edit.add_vehicle(doc, scene.take_path, 0, 3.0, 4.0, 90.0, 1.5)
    history.do(cmd)
    added = history.doc.tracks[-1]
    assert len(history.doc.tracks) == 2 and added.name != doc.tracks[0].name
    assert (added.keys[0].x, added.keys[0].y, added.keys[0].t) == (3.0, 4.0, 1.5)
    assert (scene.take_path.parent / added.rig).resolve() == scene.tracks[0].rig_path.resolve()
    history.undo()
    assert history.doc == doc
    history.redo()
    edit.save_document(history.doc, scene.take_path)
    assert load_take(scene.take_path).tracks[1] == added
    assert scene.tracks[0].rig_path.parent == scene.take_path.parent


def test_the_run_report_keeps_the_drive_samples_of_the_newest_recordings_only():
    import json

    from realtime.app.input import ControlScript
    from realtime.app.recordmode import DRIVE_CHANNELS, RecordingLog
    from realtime.capture.drive import LiveVehicle
    from realtime.model.rig import load_rig
    from tests.render_scenes import RIGS

    rig = load_rig(RIGS / "sedan.rig.toml")
    log = RecordingLog(kept=2)
    sizes = []
    drives = []
    for take in range(2, 12):  # ten recordings of 5 s each
        car = LiveVehicle(rig, (0.0, 0.0, 0.0))
        script = ControlScript.parse("0:throttle=1; 2:throttle=0.4,steer=0.5")
        for i in range(600):
            car.step(script.at(i / 120.0), 1.0 / 120.0)
        drives.append(car.trajectory())
        log.add("car", take, 7, drives[-1])
        sizes.append(len(json.dumps(log.entries, indent=1)))
    assert [e["take"] for e in log.entries] == list(range(2, 12))  # every recording listed
    assert ["drive" in e for e in log.entries] == [False] * 8 + [True] * 2
    for entry, drive in zip(log.entries, drives, strict=True):
        assert entry["samples"] == len(drive.time) > 500
        assert entry["seconds"] == pytest.approx(drive.time[-1] - drive.time[0])
        assert entry["distance"] > 10.0  # it drove
    newest = log.entries[-1]["drive"]
    assert set(newest) == set(DRIVE_CHANNELS)
    assert newest["x"] == drives[-1].x.tolist()
    # The report stops growing by a drive's samples once the newest two are held.
    assert sizes[-1] - sizes[2] < 0.02 * sizes[1]
