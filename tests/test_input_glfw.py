"""The glfw poller end to end: real X key events (XTEST) on a real glfw window -> Controls.

The test runs the window part in a child Python process on the session's Xvfb server
(this file run as a script), so glfw's global state and the key events never touch
another test's window or display.
"""

from __future__ import annotations

import ctypes
import json
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
KEYSYM = {"w": 0x77, "a": 0x61, "r": 0x72, "space": 0x20}


def test_poller_reads_real_key_presses(xvfb):
    env = {**os.environ, "DISPLAY": xvfb, "PYTHONPATH": str(REPO)}
    env.pop("WAYLAND_DISPLAY", None)
    done = subprocess.run([sys.executable, __file__], env=env, capture_output=True, text=True,
                          timeout=60, cwd=REPO)
    assert done.returncode == 0, done.stderr
    r = json.loads(done.stdout.strip().splitlines()[-1])
    neutral = dict(throttle=0.0, brake=0.0, steer=0.0, handbrake=False, reverse=False,
                   reset=False, record=False)
    assert r["idle"] == neutral
    assert r["w"] == neutral | {"throttle": 1.0}
    steer = r["w+a steer"]
    assert 0 < steer[0] < steer[1] < steer[2] < 1  # eased, to the left
    off = r["keyboard off"]  # e.g. while a UI text field has focus: keys are ignored
    assert off["throttle"] == 0.0 and 0 <= off["steer"] < steer[2]  # and steering eases back
    assert r["released"]["throttle"] == 0.0 and r["released"]["steer"] < steer[2]
    assert r["r tapped"]["reverse"] and r["after tap"]["reverse"]  # a tap toggles the gear
    assert r["space"]["handbrake"] and r["space"]["reverse"]
    assert r["gamepad"] is None and r["gamepad scan"] is None  # no joystick here


# -- the child process: a glfw window on the test's Xvfb display -------------------------


def _scenario() -> dict:
    import glfw

    from realtime.app.input import GlfwInputPoller

    glfw.init_hint(glfw.PLATFORM, glfw.PLATFORM_X11)
    if not glfw.init():
        raise SystemExit("glfw could not start on the X display")
    glfw.window_hint(glfw.CLIENT_API, glfw.NO_API)
    window = glfw.create_window(160, 120, "input test", None, None)
    glfw.focus_window(window)
    x11, xtst = ctypes.CDLL("libX11.so.6"), ctypes.CDLL("libXtst.so.6")
    x11.XKeysymToKeycode.argtypes = [ctypes.c_void_p, ctypes.c_ulong]
    x11.XFlush.argtypes = [ctypes.c_void_p]
    xtst.XTestFakeKeyEvent.argtypes = [ctypes.c_void_p, ctypes.c_uint, ctypes.c_int,
                                       ctypes.c_ulong]
    conn = glfw.get_x11_display()

    def settle() -> None:
        for _ in range(5):
            glfw.poll_events()
            time.sleep(0.01)

    def key(name: str, down: bool) -> None:
        xtst.XTestFakeKeyEvent(conn, x11.XKeysymToKeycode(conn, KEYSYM[name]), int(down), 0)
        x11.XFlush(conn)
        settle()

    settle()
    poller = GlfwInputPoller(window, rescan_s=0.5)
    dt = 1.0 / 60.0
    out: dict = {"idle": vars(poller.poll(dt))}
    key("w", True)
    out["w"] = vars(poller.poll(dt))
    key("a", True)
    out["w+a steer"] = [poller.poll(dt).steer for _ in range(3)]
    out["keyboard off"] = vars(poller.poll(dt, keyboard=False))
    key("a", False)
    key("w", False)
    poller.poll(dt)  # sticky keys: a released key reads pressed once more
    out["released"] = vars(poller.poll(dt))
    key("r", True)
    key("r", False)  # pressed and released between two frames
    out["r tapped"] = vars(poller.poll(dt))
    out["after tap"] = vars(poller.poll(dt))
    key("space", True)
    out["space"] = vars(poller.poll(dt))
    key("space", False)
    out["gamepad"] = poller.gamepad_name
    out["gamepad scan"] = poller.gamepad_state(1.0)
    glfw.destroy_window(window)
    glfw.terminate()
    return out


if __name__ == "__main__":
    print(json.dumps(_scenario()))
