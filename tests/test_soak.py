"""A short soak of the interactive program (the long one: ``scripts/soak.py --frames
20000``, see the README): playing, driving, recording and editing in a real window,
resident memory and the count of every kind of GL object stay flat after warm-up, every
recording becomes a saved take and every edit cycle (insert, move, retime, turn, reset,
undo, redo, delete, undo, save) leaves its key on disk."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_short_soak_keeps_memory_and_gl_objects_flat(xvfb):
    env = {**os.environ, "DISPLAY": xvfb, "PYTHONPATH": str(ROOT)}
    args = ["--frames", "320", "--chunk", "80", "--warmup", "320", "--size", "160x90",
            "--countdown", "0.5", "--autosave-s", "0.5"]
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "soak.py"), *args],
                          capture_output=True, text=True, cwd=ROOT, env=env, timeout=400)
    lines = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    assert lines, proc.stderr
    summary = lines[-1]
    assert summary["frames"] == 320, proc.stderr
    assert [r["mode"] for r in lines[1:-1]] == ["play", "drive", "record", "edit"]
    assert summary["failures"] == [], summary
    assert summary["recordings"] == 2 and summary["edit_cycles"] == 2  # warm-up + measured
    assert summary["growth"] < 0.05, summary
    assert summary["objects_growing"] == [], summary
    assert lines[0]["buffer"] > 0 and lines[0]["texture"] > 0  # the probe sees objects
    assert proc.returncode == 0, proc.stderr
    assert not (ROOT / "scenes" / "default" / "demo.take.json.autosave").exists()
