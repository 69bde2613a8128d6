"""Recording in the real window: Shift+R arms, the count-down plays the take up to the
start, the held keys drive the car, Shift+R stops; the saved take file holds the drive as
a new take beside the old one, and it solves back to the drive."""

from __future__ import annotations

import numpy as np

from realtime.capture.fitreport import fit_report
from realtime.capture.journal import journal_path
from realtime.capture.keyfit import FitSettings, Samples
from realtime.model.scene import load_scene
from realtime.model.take import load_take
from tests.render_scenes import STRAIGHT, straight_scene
from tests.test_app_edit_session import session, xvfb  # noqa: F401  (the fixture)


def test_record_a_take_in_the_window(xvfb, tmp_path):  # noqa: F811
    scene = straight_scene(tmp_path / "scene")
    steps = [
        ["key", "space", "Home"],  # pause at the start of the take
        ["key", "shift+r"],  # arm there: a 3 s count-down (the take waits at its start)
        ["sleep", "2"],
        ["keydown", "w"],
        ["sleep", "3"],
        ["keydown", "a"],
        ["sleep", "1.5"],
        ["keyup", "a"],
        ["sleep", "1"],
        ["keyup", "w"],
        ["key", "shift+r"],  # stop: the take is fitted and saved
        ["key", "Escape"],  # quits: nothing unsaved
    ]
    report = session(xvfb, scene, steps, ["--camera", "above"], tmp_path / "run.json")
    assert report["quit"] and not report["dirty"]
    assert len(report["recordings"]) == 1
    recording = report["recordings"][0]
    track = load_take(scene / "take.take.json").tracks[0]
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
