"""More of the program as a user drives it, under Xvfb with real X events: bending a path
segment by dragging it, Backspace during a drive, and an ease handle on the timing curve.

Mouse and keys go through xdotool (XTEST); the drive ends the way a window manager closes
a window (a WM_DELETE_WINDOW message), so the report holds the live car as it was.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np
import pytest

from realtime.app.edit import Document
from realtime.app.pick import bezier_samples, key_heights, screen_points
from realtime.app.solving import solve_tracks
from realtime.model.scene import load_scene
from realtime.model.take import load_take
from realtime.render.camera import View
from tests.app_session import SIZE, session
from tests.render_scenes import TOP_CAMERA, write_scene

S_CURVE = [{"t": 0.0, "x": 0.0, "y": 0.0, "heading_deg": 0.0},
           {"t": 4.0, "x": -8.0, "y": 24.0, "heading_deg": 0.0}]


def path_points(keys, count: int = 201) -> np.ndarray:
    """(count, 2) points along the first segment's Bezier, u from 0 to 1."""
    return bezier_samples(keys, count)[0][0]


def camera_view(scene: Path) -> View:
    cam = load_scene(scene).cameras[0]
    return View(cam.position, cam.target, fov_deg=cam.fov_deg)


def test_dragging_a_path_segment_bends_it_through_the_mouse(xvfb, tmp_path):
    """Grab the S-bend's middle and pull it 4 m along +Y: the handles on the keys' forward
    axes change length so the path passes near where the mouse let go; keys stay put."""
    scene = write_scene(tmp_path / "scene", [{"name": "car", "keys": S_CURVE}], TOP_CAMERA)
    loaded = load_scene(scene)
    doc = Document(loaded.take, (loaded.tracks[0].rig,), (str(loaded.tracks[0].rig_path),))
    motion = solve_tracks(doc, None)[0]
    z = float(key_heights(doc.tracks[0].keys, motion).mean())
    mid = path_points(doc.tracks[0].keys)[100]
    target = (mid[0], mid[1] + 4.0)
    view = camera_view(scene)
    (x0, y0), (x1, y1) = screen_points(view, [[*mid, z], [*target, z]], *SIZE).round().astype(int)
    steps = [["key", "h"], ["key", "e"],  # panels away, edit mode
             ["mousemove", "--window", "WINDOW", str(x0), str(y0)], ["mousedown", "1"],
             ["mousemove", "--window", "WINDOW", str(x0), str((y0 + y1) // 2)],
             ["mousemove", "--window", "WINDOW", str(x1), str(y1)], ["mouseup", "1"],
             ["key", "ctrl+s"], ["key", "Escape"], ["key", "Escape"]]
    report = session(xvfb, scene, steps, ["--camera", "above"], tmp_path / "run.json")
    assert report["undo"] == "bend path" and not report["dirty"] and report["quit"]
    keys = load_take(scene / "take.take.json").tracks[0].keys
    for key, given in zip(keys, S_CURVE, strict=True):  # keys and headings stay
        assert (key.t, key.x, key.y, key.heading_deg) == (given["t"], given["x"], given["y"],
                                                         given["heading_deg"])
    assert keys[0].tan_out is not None and keys[1].tan_in is not None
    # The bent path runs through the point the mouse let go of (the nearest path point).
    miss = np.hypot(*(path_points(keys) - target).T).min()
    before = path_points(doc.tracks[0].keys)
    assert miss < 0.5 < np.hypot(*(before - target).T).min()


# -- closing the window as a window manager does ---------------------------------------------


class _ClientMessage(ctypes.Structure):
    _fields_ = [("type", ctypes.c_int), ("serial", ctypes.c_ulong), ("send_event", ctypes.c_int),
                ("display", ctypes.c_void_p), ("window", ctypes.c_ulong),
                ("message_type", ctypes.c_ulong), ("format", ctypes.c_int),
                ("data", ctypes.c_long * 5)]


class _Event(ctypes.Union):
    _fields_ = [("xclient", _ClientMessage), ("pad", ctypes.c_long * 24)]


def close_window(display: str, window: int) -> None:
    """Send WM_DELETE_WINDOW to ``window`` (what a title bar's close button does)."""
    x11 = ctypes.cdll.LoadLibrary("libX11.so.6")
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x11.XInternAtom.restype = ctypes.c_ulong
    x11.XInternAtom.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int]
    x11.XSendEvent.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.c_int, ctypes.c_long,
                               ctypes.c_void_p]
    x11.XFlush.argtypes = x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    dpy = x11.XOpenDisplay(display.encode())
    assert dpy, f"cannot open X display {display}"
    event = _Event()
    event.xclient.type = 33  # ClientMessage
    event.xclient.window = window
    event.xclient.message_type = x11.XInternAtom(dpy, b"WM_PROTOCOLS", 0)
    event.xclient.format = 32
    event.xclient.data[0] = x11.XInternAtom(dpy, b"WM_DELETE_WINDOW", 0)
    x11.XSendEvent(dpy, window, 0, 0, ctypes.byref(event))
    x11.XFlush(dpy)
    x11.XCloseDisplay(dpy)


def test_backspace_during_a_drive_resets_the_car_and_the_take_time(xvfb, tmp_path):
    """Drive ahead, press Backspace, stand: the car is back where the drive began and the
    take's time went back with it, so the live car and the other tracks stay in step."""
    long_take = [{"t": 0.0, "x": 0.0, "y": 0.0, "heading_deg": 0.0},
                 {"t": 60.0, "x": 0.0, "y": 120.0, "heading_deg": 0.0}]
    other = [dict(k, x=k["x"] + 5.0) for k in long_take]
    scene = write_scene(tmp_path / "scene", [{"name": "car", "keys": long_take},
                                             {"name": "van", "keys": other}], TOP_CAMERA)
    steps = [["key", "space", "Home"],  # pause at the take's start: the car stands there
             ["key", "Return"],  # drive it from there (the take plays on meanwhile)
             ["keydown", "w"], ["sleep", "3"], ["keyup", "w"],
             ["key", "BackSpace"]]
    report = session(xvfb, scene, steps, ["--camera", "above"], tmp_path / "run.json",
                     after=close_window)  # still driving
    live = report["live"]
    assert report["mode"] == "drive" and live is not None, report
    assert (live["x"], live["y"], live["heading"]) == pytest.approx(live["start"], abs=1e-9)
    assert live["max_abs_speed"] == 0.0, "the drive's recording started again at the reset"
    # The live car's clock and the take's time agree: both went back to the drive's start
    # and have run on together since (the drive itself took several seconds).
    assert live["time"] == pytest.approx(report["playback_time"], abs=1e-6)
    assert report["playback_time"] < report["sim_time"] - 2.0


def test_dragging_an_ease_handle_on_the_timing_curve(xvfb, tmp_path):
    """Select the last key, drag its ease-in handle on the timing curve to the left: a
    stronger ease into the stop, saved; the car slows earlier and still arrives on time."""
    keys = [{"t": 0.0, "x": 0.0, "y": 0.0, "heading_deg": 0.0},
            {"t": 8.0, "x": 0.0, "y": 24.0, "heading_deg": 0.0}]
    scene = write_scene(tmp_path / "scene", [{"name": "car", "keys": keys}], TOP_CAMERA)
    size = (1024, 768)
    loaded = load_scene(scene)
    doc = Document(loaded.take, (loaded.tracks[0].rig,), (str(loaded.tracks[0].rig_path),))
    motion = solve_tracks(doc, None)[0]
    kx, ky = screen_points(camera_view(scene), [[0.0, 24.0, key_heights(
        doc.tracks[0].keys, motion)[1]]], *size)[0].round().astype(int)
    # The timing curve's plot in a 1024x768 window (the right half of the timeline, as
    # the screenshots show it): 0 s at x=569, 8 s at x=962; its top row of distance is
    # y=605 (the curve flattens into the stop at 24 m, so the handle sits there).
    t_to_x = lambda t: str(int(round(569 + t / 8.0 * (962 - 569))))  # noqa: E731
    handle = 8.0 - 8.0 / 3.0  # the plain curve's handle: a third of the gap before the key
    steps = [["mousemove", "--window", "WINDOW", str(kx), str(ky)], ["click", "1"],
             ["mousemove", "--window", "WINDOW", t_to_x(handle), "605"], ["mousedown", "1"],
             ["mousemove", "--window", "WINDOW", t_to_x(handle - 1.0), "605"],
             ["mousemove", "--window", "WINDOW", t_to_x(handle - 2.0), "605"], ["mouseup", "1"],
             ["key", "ctrl+s"], ["key", "Escape"], ["key", "Escape"]]
    report = session(xvfb, scene, steps, ["--camera", "above", "--size", "1024x768"],
                     tmp_path / "run.json")
    assert report["undo"] == "ease in" and not report["dirty"]
    saved = load_take(scene / "take.take.json").tracks[0].keys
    assert saved[1].ease_in == pytest.approx(0.58, abs=0.06)  # the handle 2 s further out
    assert (saved[1].t, saved[1].x, saved[1].y) == (8.0, 0.0, 24.0)
    eased = solve_tracks(Document(load_scene(scene).take, doc.rigs, doc.rig_files), None)[0]
    before = int(7.0 * 24)
    assert abs(eased.speed[before]) < abs(motion.speed[before])
    assert eased.key_report[1].lateness < 0.1
