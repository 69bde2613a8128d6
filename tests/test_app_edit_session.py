"""The program as a user drives it: real X mouse and key events (xdotool) on the real window.

Each test starts the window program on a small scene under a private Xvfb server, moves
the mouse and presses keys with xdotool (XTEST, the same path as a real keyboard), each
one waited for until the program has taken it in (:mod:`tests.app_session`), lets the
program quit through its own keys, and reads what it saved and reported.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from realtime.app.edit import Document
from realtime.app.pick import key_points, screen_points
from realtime.app.solving import solve_tracks
from realtime.model.scene import load_scene
from realtime.model.take import load_take
from realtime.render.camera import View
from tests.app_session import SIZE, session, timeline_span
from tests.render_scenes import STRAIGHT, TOP_CAMERA, straight_scene, write_scene


def key_pixel(scene: Path, track: int, key: int, camera: str,
              size: tuple[int, int] = SIZE) -> tuple[int, int]:
    """Where the program draws a key's gizmo with a scene camera, from the same solve."""
    loaded = load_scene(scene)
    doc = Document(loaded.take, tuple(t.rig for t in loaded.tracks),
                   tuple(str(t.rig_path) for t in loaded.tracks))
    motion = solve_tracks(doc, loaded.terrain, [track])[0]
    cam = next(c for c in loaded.cameras if c.name == camera)
    view = View(cam.position, cam.target, fov_deg=cam.fov_deg)
    x, y = screen_points(view, key_points(doc.tracks[track].keys, motion)[key:key + 1],
                         *size)[0]
    return int(round(x)), int(round(y))


def test_drag_a_key_undo_redo_save(xvfb, tmp_path):
    scene = straight_scene(tmp_path / "scene")
    x, y = key_pixel(scene, 0, 1, "above")
    drag = 110  # pixels to the right: world +X under this camera
    steps = [
        ["mousemove", "--window", "WINDOW", str(x), str(y)],
        ["mousedown", "1"],
        ["mousemove", "--window", "WINDOW", str(x + drag // 2), str(y)],
        ["mousemove", "--window", "WINDOW", str(x + drag), str(y)],
        ["mouseup", "1"],
        ["key", "ctrl+z"],
        ["key", "ctrl+shift+z"],
        ["key", "ctrl+s"],
        ["key", "Escape"],  # leaves edit mode
        ["key", "Escape"],  # quits: nothing unsaved
    ]
    report = session(xvfb, scene, steps, ["--camera", "above"], tmp_path / "run.json")
    assert report["quit"] and not report["dirty"]
    assert report["undo"] == "move keys"
    saved = load_take(scene / "take.take.json").tracks[0].keys
    original = STRAIGHT[1]
    # 110 px at 40 m height with a 50 deg field of view on 600 px: about 6.8 m.
    assert 4.0 < saved[1].x - original["x"] < 9.0
    assert abs(saved[1].y - original["y"]) < 0.5
    assert saved[1].t == original["t"] and saved[0].x == STRAIGHT[0]["x"]
    assert not (scene / "take.take.json.autosave").exists()


def two_cars(folder: Path) -> Path:
    second = [dict(k, x=k["x"] + 6.0) for k in STRAIGHT]
    return write_scene(folder, [{"name": "car", "keys": STRAIGHT},
                                {"name": "van", "keys": second, "color": (0.1, 0.3, 0.9)}],
                       TOP_CAMERA)


HOTKEYS = [["key", "Tab"], ["key", "c", "c"], ["key", "space"], ["key", "e"],
           ["key", "Right"], ["key", "Right"]]


def check_hotkeys(report: dict) -> None:
    assert report["selected"] == 1, "Tab selects the next vehicle"
    assert report["camera"] == "top", "C twice in one burst: chase -> orbit -> top"
    assert report["playing"] is False, "Space pauses (E keeps it paused)"
    assert report["mode"] == "play" and report["quit"], "Esc left edit mode, then quit"


def test_every_hotkey_works_with_the_panels_hidden(xvfb, tmp_path):
    scene = two_cars(tmp_path / "scene")
    steps = [["mousemove", "--window", "WINDOW", "400", "300"],
             # Tab twice with the panels up must not give a text field the keyboard.
             ["key", "Tab"], ["key", "Tab"], ["key", "h"], *HOTKEYS,
             ["key", "Escape"], ["key", "Escape"]]
    report = session(xvfb, scene, steps, [], tmp_path / "run.json")
    check_hotkeys(report)
    assert report["show_ui"] is False


def test_no_ui_keeps_the_hotkeys(xvfb, tmp_path):
    scene = two_cars(tmp_path / "scene")
    steps = [["mousemove", "--window", "WINDOW", "400", "300"], *HOTKEYS,
             ["key", "Escape"], ["key", "Escape"]]
    report = session(xvfb, scene, steps, ["--no-ui"], tmp_path / "run.json")
    check_hotkeys(report)


def test_quitting_with_unsaved_work_asks_first(xvfb, tmp_path):
    scene = straight_scene(tmp_path / "scene")
    before = (scene / "take.take.json").read_text()
    steps = [["mousemove", "--window", "WINDOW", "400", "200"],
             ["key", "e"], ["key", "a"], ["key", "v"],  # edit: reverse into every key
             ["key", "Escape"],  # leaves edit mode
             ["key", "Escape"],  # asks: unsaved changes
             ["key", "Escape"],  # stays
             ["key", "Escape"],  # asks again
             ["key", "n"]]  # quits without saving
    report = session(xvfb, scene, steps, [], tmp_path / "run.json")
    assert report["quit"] and report["dirty"]
    assert report["undo"] == "toggle reverse"
    assert (scene / "take.take.json").read_text() == before


def test_typed_grab_and_rotate_then_insert_at_the_playhead(xvfb, tmp_path):
    """G X 5 Enter moves a key exactly 5 m along X; R 90 Enter turns it; I inserts."""
    scene = straight_scene(tmp_path / "scene")
    x, y = key_pixel(scene, 0, 1, "above")
    steps = [
        ["mousemove", "--window", "WINDOW", str(x), str(y)],
        ["click", "1"],  # selects the key, enters edit mode
        ["key", "g"], ["key", "x"], ["key", "5"], ["key", "Return"],
        ["key", "r"], ["key", "9", "0"], ["key", "Return"],
        ["key", "Home"], ["key", *["Right"] * 12],  # one burst: every press counts
        ["key", "i"],
        ["key", "ctrl+s"], ["key", "Escape"], ["key", "Escape"],
    ]
    report = session(xvfb, scene, steps, ["--camera", "above"], tmp_path / "run.json")
    assert report["quit"] and not report["dirty"]
    assert report["playback_time"] == pytest.approx(0.5)
    keys = load_take(scene / "take.take.json").tracks[0].keys
    assert len(keys) == 3
    assert keys[1].t == pytest.approx(0.5)
    moved = keys[2]
    assert (moved.x, moved.y) == pytest.approx((STRAIGHT[1]["x"] + 5.0, STRAIGHT[1]["y"]))
    assert moved.heading_deg == pytest.approx(90.0)


def test_lowering_max_speed_in_the_rig_panel_makes_the_car_arrive_later(xvfb, tmp_path):
    """Drag the Rig tab's max speed down with the mouse; the key report says the car is late."""
    slow = [dict(STRAIGHT[0]), dict(STRAIGHT[1], t=8.0)]  # 24 m in 8 s: on time at first
    scene = write_scene(tmp_path / "scene", [{"name": "car", "keys": slow}], TOP_CAMERA)
    loaded = load_scene(scene)
    doc = Document(loaded.take, (loaded.tracks[0].rig,), (str(loaded.tracks[0].rig_path),))
    assert solve_tracks(doc, None)[0].key_report[1].lateness < 0.05
    rig_file = loaded.tracks[0].rig_path
    rig_text = rig_file.read_text()
    # Where the panel puts the Rig tab and the max speed field in a 1024x768 window.
    steps = [["mousemove", "--window", "WINDOW", "775", "210"], ["click", "1"],
             ["mousemove", "--window", "WINDOW", "772", "490"], ["mousedown", "1"],
             ["mousemove", "--window", "WINDOW", "600", "490"],
             ["mousemove", "--window", "WINDOW", "300", "490"], ["mouseup", "1"],
             ["key", "Escape"], ["key", "n"]]  # asks about the unsaved change; no
    report = session(xvfb, scene, steps, ["--camera", "above", "--size", "1024x768"],
                     tmp_path / "run.json")
    assert report["undo"] == "set max speed" and report["dirty"] and report["quit"]
    assert report["key_report"][1]["lateness"] > 1.0, report["key_report"]
    assert rig_file.read_text() == rig_text, "the rig file is written only by a save"


def test_box_select_then_retime_on_the_dope_sheet(xvfb, tmp_path):
    scene = straight_scene(tmp_path / "scene")
    x, y = key_pixel(scene, 0, 1, "above", (1024, 768))
    # The dope sheet's time axis in a 1024x768 window: 0 s at x=42, the timeline's end
    # at x=493; the car's row at y=634 (the timeline is the bottom 250 pixels).
    span = timeline_span(scene)
    t_to_x = lambda t: str(int(round(42 + t / span * (493 - 42))))  # noqa: E731
    steps = [["key", "e"],
             ["mousemove", "--window", "WINDOW", str(x - 60), str(y - 50)], ["mousedown", "1"],
             ["mousemove", "--window", "WINDOW", str(x + 50), str(y + 50)], ["mouseup", "1"],
             ["mousemove", "--window", "WINDOW", t_to_x(4.0), "634"], ["mousedown", "1"],
             ["mousemove", "--window", "WINDOW", t_to_x(3.5), "634"],
             ["mousemove", "--window", "WINDOW", t_to_x(3.0), "636"], ["mouseup", "1"],
             ["key", "ctrl+s"], ["key", "Escape"], ["key", "Escape"]]
    report = session(xvfb, scene, steps, ["--camera", "above", "--size", "1024x768"],
                     tmp_path / "run.json")
    assert report["selected_keys"] == [1], "the box holds key 1 only"
    assert report["undo"] == "retime keys" and not report["dirty"]
    keys = load_take(scene / "take.take.json").tracks[0].keys
    assert len(keys) == 2 and (keys[1].x, keys[1].y) == (STRAIGHT[1]["x"], STRAIGHT[1]["y"])
    assert 2.8 < keys[1].t < 3.2
    assert keys[1].t * 24 == pytest.approx(round(keys[1].t * 24)), "snapped to a frame"


def test_dragging_a_handle_turns_the_key_and_sets_the_handle(xvfb, tmp_path):
    scene = straight_scene(tmp_path / "scene")
    x, y = key_pixel(scene, 0, 1, "above")
    loaded = load_scene(scene)
    cam = loaded.cameras[0]
    view = View(cam.position, cam.target, fov_deg=cam.fov_deg)
    # Key 1's automatic in-handle ends a third of the chord (8 m) behind it.
    hx, hy = screen_points(view, [[0.0, 16.0, 0.09]], *SIZE)[0]
    to = (int(hx) + 60, int(hy))
    steps = [["mousemove", "--window", "WINDOW", str(x), str(y)], ["click", "1"],
             ["mousemove", "--window", "WINDOW", str(int(hx)), str(int(hy))],
             ["mousedown", "1"], ["mousemove", "--window", "WINDOW", str(to[0] - 30), str(to[1])],
             ["mousemove", "--window", "WINDOW", str(to[0]), str(to[1])], ["mouseup", "1"],
             ["key", "ctrl+s"], ["key", "Escape"], ["key", "Escape"]]
    report = session(xvfb, scene, steps, ["--camera", "above"], tmp_path / "run.json")
    assert report["undo"] == "drag handle" and not report["dirty"]
    key = load_take(scene / "take.take.json").tracks[0].keys[1]
    assert (key.x, key.y) == (STRAIGHT[1]["x"], STRAIGHT[1]["y"]), "the key stays put"
    # The handle end went right of the key's axis: the key now faces left of +Y.
    assert 10.0 < key.heading_deg < 45.0
    assert key.tan_in is not None and 7.0 < key.tan_in < 11.0


def test_an_autosave_left_by_a_crash_is_offered_back(xvfb, tmp_path):
    from realtime.app import edit

    scene = straight_scene(tmp_path / "scene")
    loaded = load_scene(scene)
    doc = Document(loaded.take, (loaded.tracks[0].rig,), (str(loaded.tracks[0].rig_path),))
    lost_work = edit.move_keys(doc, 0, [1], 3.0, 0.0).apply(doc)
    edit.write_autosave(lost_work, loaded.take_path)  # what a crashed session left behind
    steps = [["mousemove", "--window", "WINDOW", "400", "200"],
             ["key", "y"],  # recover it
             ["key", "ctrl+s"], ["key", "Escape"]]
    report = session(xvfb, scene, steps, ["--no-ui"], tmp_path / "run.json")
    assert report["undo"] == "recover autosave" and not report["dirty"] and report["quit"]
    assert load_take(loaded.take_path).tracks[0].keys[1].x == STRAIGHT[1]["x"] + 3.0
    assert not edit.autosave_path(loaded.take_path).exists()
