"""The window program under Xvfb: scripted live driving, screenshots, and the no-display path."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
from PIL import Image

from tests.render_scenes import REPO, straight_scene


def run_app(args: list[str], display: str | None, timeout: float = 240):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    if display is not None:
        env["DISPLAY"] = display
    return subprocess.run([sys.executable, str(REPO / "run.py"), *args], capture_output=True,
                          text=True, cwd=REPO, env=env, timeout=timeout)


def test_scripted_drive_ends_ahead_and_left_within_limits(xvfb, tmp_path):
    scene = straight_scene(tmp_path / "scene")
    report, shot = tmp_path / "run.json", tmp_path / "window.png"
    proc = run_app([str(scene), "--drive", "car", "--controls",
                    "0:throttle=1; 1.0:throttle=0.7,steer=1", "--frames-limit", "150",
                    "--fixed-dt", str(1 / 60), "--size", "320x240", "--report", str(report),
                    "--screenshot", str(shot)], xvfb)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(report.read_text())
    assert result["frames"] == 150
    assert math.isclose(result["sim_time"], 2.5, abs_tol=1 / 60)
    live = result["live"]
    x0, y0, psi0 = live["start"]
    dx, dy = live["x"] - x0, live["y"] - y0
    ahead = -math.sin(psi0) * dx + math.cos(psi0) * dy
    right = math.cos(psi0) * dx + math.sin(psi0) * dy
    assert ahead > 3.0, f"not ahead of the start: {ahead:.2f} m"
    assert right < -0.05, f"not left of the start line: {right:.2f} m to the right"
    assert live["heading"] > psi0, "steering left must turn the car counter-clockwise"
    assert live["max_abs_speed"] <= live["limit_speed"] + 1e-6
    assert live["max_abs_steer"] <= live["limit_steer"] + 1e-9
    image = np.asarray(Image.open(shot))
    assert image.shape == (240, 320, 3) and image.std() > 10, "blank window screenshot"


def test_no_display_says_so_and_renders_a_preview(tmp_path):
    scene = straight_scene(tmp_path / "scene")
    preview = tmp_path / "preview.png"
    proc = run_app([str(scene), "--screenshot", str(preview), "--size", "160x90"], None)
    assert proc.returncode == 0, proc.stderr
    assert "no display available" in proc.stderr
    assert str(preview) in proc.stdout
    assert np.asarray(Image.open(preview)).std() > 5
