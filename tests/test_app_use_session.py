"""Defects found using the window as an animator would, each held by a session that
drives the real window under Xvfb with xdotool (:mod:`tests.app_session`)."""

from __future__ import annotations

from realtime.app.pick import screen_points
from tests.app_session import SIZE, session
from tests.render_scenes import straight_scene
from tests.test_app_edit_window import camera_view


def test_a_straight_stretch_dragged_sideways_says_it_cannot_bend(xvfb, tmp_path):
    """Between two keys that face along it a stretch cannot leave its line (the handles
    lie on the keys' axes): a sideways drag puts nothing on the history and says what
    does bend it, instead of an undo step that changed nothing on screen."""
    scene = straight_scene(tmp_path / "scene")
    (x, y), = screen_points(camera_view(scene), [[0.0, 12.0, 0.1]], *SIZE).round().astype(int)
    steps = [["key", "h"], ["key", "space", "e"],  # panels away, paused, edit mode
             ["mousemove", "--window", "WINDOW", str(x), str(y)], ["mousedown", "1"],
             ["mousemove", "--window", "WINDOW", str(x + 40), str(y)],
             ["mousemove", "--window", "WINDOW", str(x + 80), str(y)], ["mouseup", "1"],
             ["key", "Escape"], ["key", "Escape"]]
    report = session(xvfb, scene, steps, ["--camera", "above"], tmp_path / "run.json")
    assert report["quit"] and not report["dirty"] and report["undo"] is None
    assert any(m.startswith("this stretch cannot bend that way") for m in report["messages"]), \
        report["messages"]
