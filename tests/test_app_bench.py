"""``run.py bench app`` times a fixed stretch of the drive: the same simulated frames at
any frame rate, so a faster build is not timed on an earlier stretch of the drive."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CASE = """
import argparse, json, sys
from realtime.bench.app import window_case
from realtime.model.scene import load_scene
scene = load_scene("scenes/default")
out = []
for size, scale, wall in json.loads(sys.argv[1]):
    args = argparse.Namespace(frames=12, warmup=6, drive=None, target_fps=60.0, frame_dt=None,
                              wall_clock=wall, scale=scale)
    row = window_case(scene, tuple(size), args)
    out.append({k: row[k] for k in ("sim", "split_sim", "median", "frames", "ratio", "state",
                                    "split", "split_state")})
print(json.dumps(out))
"""


def _cases(xvfb: str, cases: list) -> list[dict]:
    env = dict(os.environ, DISPLAY=xvfb)
    proc = subprocess.run([sys.executable, "-c", CASE, json.dumps(cases)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=1500)  # (may compile)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_runs_at_different_frame_rates_time_the_same_simulated_frames(xvfb):
    fast, slow, wall = _cases(xvfb, [[[320, 180], 0.5, False], [[960, 540], 1.0, False],
                                     [[320, 180], 0.5, True]])
    # A small window at half scale and a large one at full scale: different frame rates.
    assert slow["median"] > fast["median"]
    assert "480x270" not in fast["state"] and "960x540 (100%)" in slow["state"]
    # The same frames of the drive: simulated time and the live car's position, bit for
    # bit, in the timed run and in the per-pass split's run.
    assert fast["frames"] == slow["frames"] == 12
    assert fast["sim"] == slow["sim"] == fast["split_sim"] == slow["split_sim"]
    times = [s[0] for s in fast["sim"]]
    assert times == pytest.approx([(6 + k) / 60 for k in range(1, 13)], abs=1e-9)
    assert len({(s[1], s[2]) for s in fast["sim"]}) == 12  # the car moves every frame
    assert fast["ratio"] is None and set(fast["split"]) >= {"terrain", "vehicles", "post"}
    # On the wall clock the timed frames are those in the same simulated stretch.
    times = [s[0] for s in wall["sim"]]
    assert 6 / 60 < times[0] <= 6 / 60 + 0.25 and times[-1] >= 18 / 60 - 1e-9
    assert all(t < 18 / 60 - 1e-9 for t in times[:-1]) and wall["ratio"] > 0
    # The governor is free there; the per-pass split's drive holds the view where it ended.
    assert wall["split_state"] == wall["state"]
