"""A short soak of the interactive program (the long one: ``scripts/soak.py --frames
20000``, see the README): playing and driving in a real window, resident memory and the
count of every kind of GL object stay flat after warm-up."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_short_soak_keeps_memory_and_gl_objects_flat(xvfb):
    env = {**os.environ, "DISPLAY": xvfb, "PYTHONPATH": str(ROOT)}
    args = ["--frames", "240", "--chunk", "80", "--warmup", "160", "--size", "160x90"]
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "soak.py"), *args],
                          capture_output=True, text=True, cwd=ROOT, env=env, timeout=240)
    lines = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    summary = lines[-1]
    assert summary["frames"] == 240, proc.stderr
    assert {r["mode"] for r in lines[1:-1]} == {"play", "drive"}
    assert summary["growth"] < 0.05, summary
    assert summary["objects_growing"] == [], summary
    assert lines[0]["buffer"] > 0 and lines[0]["texture"] > 0  # the probe sees objects
    assert proc.returncode == 0, proc.stderr
