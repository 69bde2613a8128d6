"""Defects found using the window as an animator would, each held by a session that
drives the real window under Xvfb with xdotool (:mod:`tests.app_session`)."""

from __future__ import annotations

import math

import pytest

from realtime.app.cameras import CameraRig
from realtime.app.edit import Document
from realtime.app.pick import key_heights, screen_points
from realtime.app.solving import solve_tracks
from realtime.model.scene import load_scene
from realtime.model.take import load_take
from realtime.render.frames import MotionFrames
from tests.app_session import SIZE, session, solved, timeline_span
from tests.render_scenes import TOP_CAMERA, straight_scene, write_scene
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


def test_the_top_view_centres_its_vehicle_above_the_timeline(xvfb, tmp_path):
    """The timeline covers the window's lower rows: the top view puts the followed
    vehicle in the middle of the rows that show, not of the whole window (where it sat
    at the timeline's edge, with what lies behind it hidden)."""
    import numpy as np
    from PIL import Image

    scene = straight_scene(tmp_path / "scene")
    steps = [["key", "space", "Home"], ["key", "F12"], ["key", "Escape"]]
    report = session(xvfb, scene, steps, ["--camera", "top"], tmp_path / "run.json",
                     cwd=tmp_path)
    assert report["quit"] and report["camera"].startswith("top")
    shot, = (tmp_path / "screenshots").glob("*.png")
    image = np.asarray(Image.open(shot).convert("RGB"), int)
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    body = (r > 120) & (r > 2 * g) & (r > 2 * b)  # the red car seen from above
    shown = SIZE[1] - 250  # the rows above the timeline
    rows = np.flatnonzero(body[:shown, 300:500].sum(axis=1) >= 12)
    assert len(rows) > 30, "the car is not in view"
    # Its rear axle in the middle of the rows that show, its body ahead (up the screen).
    assert shown / 2 - 100 < rows.mean() < shown / 2 + 30, (rows.min(), rows.max())


def test_a_narrow_window_keeps_the_frame_slider_usable(xvfb, tmp_path):
    """At 800 pixels the transport row leaves the frame slider no room: it takes a row of
    its own, and a click on it scrubs there."""
    scene = straight_scene(tmp_path / "scene")
    steps = [["key", "space", "Home"],
             ["mousemove", "--window", "WINDOW", "700", "395"], ["click", "1"],
             ["key", "Escape"]]
    report = session(xvfb, scene, steps, [], tmp_path / "run.json")
    assert report["quit"] and report["playing"] is False
    # The slider spans the window (8 to 792) and the timeline (to frame 102: the car
    # rests at its last key a little after the key's time): 700 is frame 90.
    frame = (700 - 8) / (792 - 8) * timeline_span(scene) * 24
    assert (frame - 3) / 24 <= report["playback_time"] <= (frame + 3) / 24, \
        (frame, report["playback_time"])


def test_a_key_dragged_in_the_following_top_view_stays_under_the_mouse(xvfb, tmp_path):
    """The top view follows the selected vehicle, which stands on its first key at the
    take's start: dragging that key moved the vehicle, the camera with it and the ground
    under the mouse, so the key ran away from the mouse (tens of metres). The camera
    holds still while a drag goes on."""
    scene = straight_scene(tmp_path / "scene")
    x, y = SIZE[0] // 2, (SIZE[1] - 250) // 2  # the car: in the middle of the rows above
    # The top view's height over this take, and the metres 100 of its pixels span.
    loaded = load_scene(scene)
    doc = Document(loaded.take, (loaded.tracks[0].rig,), (str(loaded.tracks[0].rig_path),))
    top = CameraRig([], MotionFrames(solve_tracks(doc, loaded.terrain)).positions()).top
    metres = 100 * 2 * top.height * math.tan(math.radians(top.fov_deg) / 2) / SIZE[1]
    move = lambda x, y: ["mousemove", "--window", "WINDOW", str(x), str(y)]  # noqa: E731
    steps = [["key", "space", "Home"], ["key", "e"], move(x, y), ["mousedown", "1"],
             *[move(x, y - 10 * n) for n in range(1, 11)], ["mouseup", "1"],
             ["key", "ctrl+s"], ["key", "Escape"], ["key", "Escape"]]
    report = session(xvfb, scene, steps, ["--camera", "top"], tmp_path / "run.json")
    assert report["quit"] and report["undo"] == "move keys" and not report["dirty"]
    key = load_take(scene / "take.take.json").tracks[0].keys[0]
    assert key.y == pytest.approx(metres, rel=0.15) and abs(key.x) < 0.2, (key.x, key.y)


def test_save_as_new_rig_writes_beside_the_scene_and_never_over_a_file(xvfb, tmp_path):
    """The Rig tab's "save as new rig": with no name it says to type one (it did nothing);
    a bare name becomes NAME.rig.toml in the scene's folder (it went to wherever the
    program was started); a second save to that name is refused, not written over."""
    from realtime.model.rig import load_rig

    scene = straight_scene(tmp_path / "scene", own_rig=True)
    move = lambda x, y: ["mousemove", "--window", "WINDOW", str(x), str(y)]  # noqa: E731
    # The Rig tab's end in a 1024x768 window, scrolled down: the name field and button.
    field, button = (787, 472), (938, 472)
    steps = [["key", "space"], move(775, 211), ["click", "1"],  # the Rig tab
             move(860, 400), ["click", "--repeat", "30", "5"],  # scrolled to its end
             move(*button), ["click", "1"],  # no name yet
             move(*field), ["click", "1"], ["key", "v", "a", "n"],
             move(*button), ["click", "1"],  # saved
             move(*button), ["click", "1"],  # again: refused
             move(400, 300), ["key", "Escape"]]
    report = session(xvfb, scene, steps, ["--camera", "above", "--size", "1024x768"],
                     tmp_path / "run.json", cwd=tmp_path)
    assert report["quit"] and not report["dirty"]
    saved = scene / "van.rig.toml"
    said = report["messages"]
    assert said[0] == "type a file name for the new rig first", said
    assert said[1] == f"rig saved as {saved}", said
    assert said[2].startswith(f"{saved} exists: pick another name"), said
    assert load_rig(saved) == load_rig(scene / "sedan.rig.toml")
    assert not (tmp_path / "van").exists() and not (tmp_path / "van.rig.toml").exists()


def test_esc_does_not_throw_away_an_autosave_offered_back(xvfb, tmp_path):
    """After a crash the program offers the autosave back. Esc (the dialog's Cancel)
    deleted it at once, the lost work with it; now the question waits for Y or N."""
    from realtime.app import edit

    scene = straight_scene(tmp_path / "scene")
    loaded = load_scene(scene)
    doc = Document(loaded.take, (loaded.tracks[0].rig,), (str(loaded.tracks[0].rig_path),))
    edit.write_autosave(edit.move_keys(doc, 0, [1], 3.0, 0.0).apply(doc), loaded.take_path)
    steps = [["mousemove", "--window", "WINDOW", "400", "200"],
             ["key", "Escape"],  # says what Y and N do; the autosave stays
             ["key", "y"], ["key", "ctrl+s"], ["key", "Escape"]]
    report = session(xvfb, scene, steps, [], tmp_path / "run.json")
    assert "Y recovers the unsaved autosave, N discards it" in report["messages"]
    assert report["undo"] == "recover autosave" and not report["dirty"] and report["quit"]
    assert load_take(loaded.take_path).tracks[0].keys[1].x == 3.0


def test_a_key_clicked_on_the_dope_sheet_can_be_deleted_at_once(xvfb, tmp_path):
    """A key selected on the dope sheet in play mode: X did nothing (delete works in
    edit mode, which only a click in the view entered), silently. A click on the dope
    sheet enters edit mode as one in the view does, and an edit key pressed in play
    mode says where it works."""
    scene = straight_scene(tmp_path / "scene")
    # the dope sheet: 0 s at x=42, the timeline's end at x=383, the car's row at y=480
    x = str(round(42 + 4.0 / timeline_span(scene) * (383 - 42)))
    steps = [["mousemove", "--window", "WINDOW", "400", "200"],
             ["key", "g"],  # play mode: says that grabbing works in edit mode
             ["mousemove", "--window", "WINDOW", x, "480"], ["click", "1"],  # key 1 (4 s)
             ["key", "x"], ["key", "ctrl+s"], ["key", "Escape"], ["key", "Escape"]]
    report = session(xvfb, scene, steps, [], tmp_path / "run.json")
    assert report["messages"][0] == "G (grab) works in edit mode: E first (or click a key)"
    assert report["undo"] == "delete keys" and not report["dirty"] and report["quit"]
    assert len(load_take(scene / "take.take.json").tracks[0].keys) == 1


# 24 m from rest in 2 s: far more than the sedan's 4.5 m/s^2, it reaches its last key late
RUSHED = [{"t": 0.0, "x": 0.0, "y": 0.0, "heading_deg": 0.0},
          {"t": 2.0, "x": 0.0, "y": 24.0, "heading_deg": 0.0}]


def _solved(scene):
    loaded, motions = solved(scene)
    return loaded, motions[0]


def test_a_late_vehicle_plays_on_until_it_rests_at_its_last_key(xvfb, tmp_path):
    """Keyed faster than it can go, the car reaches its last key long after the key's
    time: the timeline runs on until it rests there (End goes to that frame), instead of
    ending at the key's time with the car frozen halfway; the key report says how late."""
    scene = write_scene(tmp_path / "scene", [{"name": "car", "keys": RUSHED}], TOP_CAMERA)
    loaded, motion = _solved(scene)
    assert motion.frame_count > loaded.take.frame_count + 48, "the car is not late"
    report = session(xvfb, scene, [["key", "space", "End"], ["key", "Escape"]],
                     ["--camera", "above"], tmp_path / "run.json")
    assert report["quit"] and not report["playing"]
    assert report["playback_time"] == pytest.approx((motion.frame_count - 1) / 24)
    last = report["key_report"][-1]
    assert 2.0 < last["lateness"] < 3.0, "reached late, not never"
    assert last["miss"] < 0.05, "the car rests on its last key"
    assert abs(motion.speed[-1]) < 1e-9 and abs(motion.zero_xy[-1, 1] - 24.0) < 0.05


def test_a_key_dragged_so_the_car_is_on_time_shortens_the_timeline(xvfb, tmp_path):
    """The late car's last key dragged 20 m nearer: it is on time now, so the timeline
    ends at that key again (the playhead at the end comes along); saving keeps the key's
    time (the take stores keys, never the solved length)."""
    scene = write_scene(tmp_path / "scene", [{"name": "car", "keys": RUSHED}], TOP_CAMERA)
    loaded, motion = _solved(scene)
    keys = loaded.take.tracks[0].keys
    z = float(key_heights(keys, motion)[1])
    (x, y0), (_, y1) = screen_points(camera_view(scene), [[0.0, 24.0, z], [0.0, 4.0, z]],
                                     *SIZE).round().astype(int)
    move = lambda x, y: ["mousemove", "--window", "WINDOW", str(x), str(y)]  # noqa: E731
    steps = [["key", "h"], ["key", "space", "End", "e"], move(x, y0), ["mousedown", "1"],
             *[move(x, y0 + (y1 - y0) * n // 8) for n in range(1, 9)], ["mouseup", "1"],
             ["key", "ctrl+s"], ["key", "Escape"], ["key", "Escape"]]
    report = session(xvfb, scene, steps, ["--camera", "above"], tmp_path / "run.json")
    assert report["quit"] and report["undo"] == "move keys" and not report["dirty"]
    saved = load_take(scene / "take.take.json")
    last = saved.tracks[0].keys[-1]
    assert last.t == 2.0 and abs(last.y - 4.0) < 1.0 and abs(last.x) < 0.3, last
    _, on_time = _solved(scene)
    assert on_time.frame_count <= saved.frame_count + 1 < motion.frame_count
    assert report["playback_time"] == pytest.approx((on_time.frame_count - 1) / 24)
    assert report["key_report"][-1]["lateness"] < 0.05
