"""What the window shows stays readable as a user works: late keys' labels never cover
one another, panels stay clear of the timeline, a key that cannot act says why, and
nothing a hover or a drag drew stays behind once it is over.

Each test drives the real window under Xvfb with xdotool (:mod:`tests.app_session`) and
reads the program's report (where it laid out panels and labels, what it said) or the
screenshots F12 saved.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
from PIL import Image

from tests.app_session import SIZE, session, timeline_span
from tests.render_scenes import REPO, straight_scene
from tests.test_app_edit_session import key_pixel

TIMELINE_H = 250  # realtime.app.timeline.Timeline.HEIGHT
MESSAGE_H = 26  # realtime.app.ui.MESSAGE_H: the message strip above the timeline


def _overlap(a, b) -> bool:
    return min(a[2], b[2]) > max(a[0], b[0]) and min(a[3], b[3]) > max(a[1], b[1])


def test_late_key_labels_in_the_top_view_do_not_overlap(xvfb, tmp_path):
    """The sedan's hairpin keys 1 and 2 lie a few pixels apart in the top view: their
    labels, each beside its key, would cover each other; laid out, they do not."""
    scene = tmp_path / "default"
    shutil.copytree(REPO / "scenes" / "default", scene)
    width, height = 1024, 700
    steps = [["key", "space", "Home"], ["key", *["Right"] * 30],  # paused at frame 30
             ["key", "Escape"]]
    report = session(xvfb, scene, steps, ["--camera", "top", "--size", f"{width}x{height}"],
                     tmp_path / "run.json")
    assert report["quit"] and report["playback_time"] == 30 / 24
    labels = report["key_labels"]
    assert [label["text"].split(":")[0] for label in labels] == ["key 1", "key 2"], labels
    rects = [label["rect"] for label in labels]
    # Where each would go beside its key (12 px right, its top 20 px above): they collide.
    home = [(x + 12, y - 20, x + 12 + r[2] - r[0], y - 20 + r[3] - r[1])
            for (x, y), r in ((label["anchor"], label["rect"]) for label in labels)]
    assert _overlap(home[0], home[1]), "the keys are not close enough to test the layout"
    assert not _overlap(rects[0], rects[1]), rects
    floor = height - TIMELINE_H - MESSAGE_H
    for label, rect in zip(labels, rects, strict=True):
        x, y = label["anchor"]
        row = rect[3] - rect[1]
        assert 0 <= rect[0] and rect[2] <= width and 0 <= rect[1] and rect[3] <= floor
        # Still beside its own key: within a couple of rows of it, on either side.
        assert rect[0] - 40 <= x <= rect[2] + 40 and rect[1] - 3 * row <= y <= rect[3] + 3 * row


def test_panels_stay_clear_of_the_timeline(xvfb, tmp_path):
    """Clicked (brought to the front), dragged down by its title bar and with a key's
    fields open, no panel reaches into the message strip or the timeline."""
    scene = straight_scene(tmp_path / "scene")
    kx, ky = key_pixel(scene, 0, 1, "above")
    move = lambda x, y: ["mousemove", "--window", "WINDOW", str(x), str(y)]  # noqa: E731
    steps = [move(150, 190), ["click", "1"],  # the Scene panel's vehicle list
             move(150, 22), ["mousedown", "1"], move(150, 200), move(150, 420),
             ["mouseup", "1"],  # its title bar dragged down over the timeline
             move(kx, ky), ["click", "1"],  # a key: its fields fill the Vehicle panel
             ["key", "Escape"], ["key", "Escape"]]
    report = session(xvfb, scene, steps, ["--camera", "above"], tmp_path / "run.json")
    assert report["quit"] and report["selected_keys"] == [1]
    panels = report["panels"]
    floor = SIZE[1] - TIMELINE_H - MESSAGE_H
    assert panels["Timeline"][1] == SIZE[1] - TIMELINE_H
    assert set(panels) >= {"HUD", "Scene", "Vehicle", "Timeline"}, panels
    for name, (*_, bottom) in panels.items():
        if name != "Timeline":
            assert bottom <= floor + 0.5, f"{name} reaches down to {bottom}, the floor is {floor}"
    assert panels["Scene"][1] > 100, "the drag moved the Scene panel down (as far as it may)"


def test_e_while_driving_edits_and_a_key_that_cannot_act_says_why(xvfb, tmp_path):
    scene = straight_scene(tmp_path / "scene")
    steps = [["mousemove", "--window", "WINDOW", "400", "200"],
             ["key", "Return"],  # drive
             ["key", "ctrl+z"],  # no undo while driving: says so
             ["key", "e"],  # leaves the drive for edit mode
             ["key", "Escape"],  # play
             ["key", "shift+r"],  # arm a recording (the count-down)
             ["key", "e"],  # no edit while recording: says so
             ["key", "Escape"],  # cancels the recording in its count-down
             ["key", "Escape"]]  # quits
    report = session(xvfb, scene, steps, [], tmp_path / "run.json")
    assert report["quit"] and not report["dirty"] and report["mode"] == "play"
    said = report["messages"]
    assert "Ctrl+Z (undo) does nothing during driving: Enter stops driving first" in said
    assert any(m.startswith("stopped driving: edit mode") for m in said), said
    assert "E (edit) does nothing during recording: Shift+R stops recording first" in said
    assert "recording cancelled during the count-down" in said


def _shots(folder: Path) -> list[np.ndarray]:
    files = sorted(folder.glob("*.png"), key=lambda p: int(p.stem.rsplit("_", 1)[1]))
    return [np.asarray(Image.open(p).convert("RGB"), np.int16) for p in files]


def test_no_tooltip_or_plot_coordinates_stay_after_a_drag_or_when_the_mouse_leaves(
        xvfb, tmp_path):
    """Retime the last key on the dope sheet: while dragging a tooltip gives its time, and
    once released nothing of it stays (nor the plot's mouse coordinates); the timing
    curve's coordinates, shown while hovered, go when the mouse leaves the window."""
    scene = straight_scene(tmp_path / "scene")
    # The dope sheet in an 800x600 window: 0 s at x=42, the timeline's end at x=383, the
    # car's row y=480; key 1 (4 s) dragged to 3.5 s.
    t_to_x = lambda t: round(42 + t / timeline_span(scene) * (383 - 42))  # noqa: E731
    key, to = (t_to_x(4.0), 480), (t_to_x(3.5), 480)
    move = lambda x, y: ["mousemove", "--window", "WINDOW", str(x), str(y)]  # noqa: E731
    steps = [["key", "space", "Home"], move(*key), ["mousedown", "1"], move(t_to_x(3.75), 480),
             move(*to), ["key", "F12"],  # 0: dragging
             ["mouseup", "1"], ["key", "F12"],  # 1: released, the mouse still there
             move(400, 150), ["key", "F12"],  # 2: the mouse over the 3D view
             move(600, 480), ["key", "F12"],  # 3: over the timing curve
             ["leave"], ["key", "F12"],  # 4: out of the window
             ["key", "Escape"],  # leaves edit mode (the click on the dope sheet entered it)
             ["key", "Escape"], ["key", "n"]]  # quit without saving
    report = session(xvfb, scene, steps, ["--camera", "above"], tmp_path / "run.json",
                     cwd=tmp_path)
    assert report["quit"] and report["undo"] == "retime keys"
    shots = _shots(tmp_path / "screenshots")
    assert len(shots) == 5
    timeline = (slice(SIZE[1] - TIMELINE_H + 30, SIZE[1]), slice(0, SIZE[0]))

    def changed(a: np.ndarray, b: np.ndarray, box=timeline, away: tuple | None = None) -> int:
        diff = np.abs(a[box] - b[box]).max(axis=2) > 40
        if away is not None:  # not near the mouse (a hovered point is drawn larger)
            ys, xs = np.mgrid[box[0], box[1]]
            diff &= np.hypot(xs - away[0], ys - away[1]) > 14
        return int(diff.sum())

    tip = (slice(to[1] + 6, to[1] + 30), slice(to[0] + 14, to[0] + 120))
    assert changed(shots[0], shots[1], tip) > 50, "a tooltip gives the key's time while dragged"
    assert changed(shots[1], shots[2], away=to) == 0, "something of the drag stayed drawn"
    assert changed(shots[3], shots[2]) > 20, "the curve shows its coordinates while hovered"
    assert changed(shots[4], shots[2]) == 0, "the curve's coordinates stayed after the mouse left"


def test_a_late_key_label_keeps_off_the_panels(xvfb, tmp_path):
    """Key 1 retimed (typed in the Keys tab) so early the car reaches it late: its label
    (how late) whose place beside the key lies under the HUD is moved where it shows."""
    scene = straight_scene(tmp_path / "scene")
    kx, ky = key_pixel(scene, 0, 1, "above")
    move = lambda x, y: ["mousemove", "--window", "WINDOW", str(x), str(y)]  # noqa: E731
    steps = [["key", "space", "Home"], move(kx, ky), ["click", "1"],
             move(565, 257), ["click", "1"],  # the key's time field in the Keys tab
             ["key", "ctrl+a"], ["key", "3", "period", "5", "Return"],
             move(kx, ky + 150), ["key", "Escape"], ["key", "Escape"], ["key", "n"]]
    report = session(xvfb, scene, steps, ["--camera", "above"], tmp_path / "run.json")
    assert report["quit"] and report["undo"] == "retime keys"
    label, = report["key_labels"]
    late = report["key_report"][1]  # reached: the timeline runs on until the car rests
    assert 0.3 < late["lateness"] < 1.0, late
    assert label["text"] == f"key 1: {late['lateness']:.2f} s late, {late['miss']:.2f} m off"
    x, y = label["anchor"]
    home = (x + 12, y - 20, x + 12 + label["rect"][2] - label["rect"][0],
            y - 20 + label["rect"][3] - label["rect"][1])
    assert _overlap(home, report["panels"]["HUD"]), "beside its key it would be under the HUD"
    x0, y0, x1, y1 = label["rect"]
    inner = (x0 + 1, y0 + 1, x1 - 1, y1 - 1)  # touching a panel's edge is not under it
    for name, rect in report["panels"].items():
        assert not _overlap(inner, rect), f"the label is under the {name} panel"


def test_panels_stay_clear_of_the_timeline_in_a_small_window(xvfb, tmp_path):
    scene = straight_scene(tmp_path / "scene")
    width, height = 640, 480
    steps = [["mousemove", "--window", "WINDOW", "320", "100"], ["key", "Escape"]]
    report = session(xvfb, scene, steps, ["--size", f"{width}x{height}"], tmp_path / "run.json")
    floor = height - TIMELINE_H - MESSAGE_H
    for name, (*_, bottom) in report["panels"].items():
        if name != "Timeline":
            assert bottom <= floor + 0.5, f"{name} reaches down to {bottom}, the floor is {floor}"


def test_a_click_on_the_camera_list_over_the_view_is_the_lists(xvfb, tmp_path):
    """The scene cameras' list drops out of the Scene panel over the 3D view: picking a
    camera there must not also reach the view (in edit mode a click on empty ground
    clears the selected keys)."""
    from tests.render_scenes import STRAIGHT, TOP_CAMERA, write_scene

    cameras = "".join(TOP_CAMERA.replace('"above"', f'"cam{n}"') for n in range(9))
    scene = write_scene(tmp_path / "scene", [{"name": "car", "keys": STRAIGHT}], cameras)
    move = lambda x, y: ["mousemove", "--window", "WINDOW", str(x), str(y)]  # noqa: E731
    # In a 1024x768 window the list opens under the "view" field at y=352, a row of 21
    # pixels a camera; cam6 lies below the Scene panel (which ends at y=483).
    steps = [["key", "space", "e", "a"], move(117, 352), ["click", "1"],
             move(117, 365 + 21 * 6 + 10), ["click", "1"],
             ["key", "Escape"], ["key", "Escape"]]
    report = session(xvfb, scene, steps, ["--camera", "cam0", "--size", "1024x768"],
                     tmp_path / "run.json")
    assert report["camera"] == "scene:cam6", report["camera"]
    assert report["selected_keys"] == [0, 1], "the click reached the view as well"
