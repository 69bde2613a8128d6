"""Real time in the window: simulated time keeps up with the wall clock; the software tier."""

from __future__ import annotations

import json

import pytest

from realtime.app.simclock import FIXED_DT, SimClock
from tests.render_scenes import straight_scene
from tests.test_app_window import run_app


def test_slow_frames_still_simulate_their_whole_wall_time():
    clock = SimClock()
    steps = sum(clock.advance(0.3) for _ in range(10))  # 3.3 fps
    assert steps * FIXED_DT + clock.accumulator == pytest.approx(3.0)
    assert clock.ratio == pytest.approx(1.0) and clock.keeps_up


def test_a_stall_longer_than_the_lag_limit_is_dropped_and_reported():
    clock = SimClock(max_lag=1.0)
    clock.advance(1 / 60)
    steps = clock.advance(2.5)
    assert steps * FIXED_DT <= 1.0 + 1e-9
    assert clock.dropped == pytest.approx(1.5, abs=FIXED_DT)
    assert clock.ratio < 0.6 and not clock.keeps_up
    for _ in range(400):  # a few seconds of good frames and it keeps up again
        clock.advance(1 / 60)
    assert clock.keeps_up


def test_window_starts_in_the_software_tier_and_keeps_real_time(xvfb, tmp_path):
    scene = straight_scene(tmp_path / "scene")
    report = tmp_path / "run.json"
    proc = run_app([str(scene), "--drive", "car", "--controls", "0:throttle=1",
                    "--frames-limit", "40", "--size", "320x240", "--report", str(report)], xvfb)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(report.read_text())
    assert result["start_tier"] == "software", result
    # From there the governor may move up a tier: a 320x240 view is cheap even on llvmpipe.
    width, height = (int(v) for v in result["view"].split()[0].split("x"))
    assert 160 <= width <= 320 and 120 <= height <= 240
    # Wall-clock frames: the simulation covered the run's wall time (to a step or two).
    elapsed = result["frames"] / result["fps"]
    assert result["sim_time"] == pytest.approx(elapsed, rel=0.1, abs=0.1)
    assert result["sim_ratio"] > 0.95
