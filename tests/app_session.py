"""Driving the real window program from outside: real X input (xdotool, XTEST) into the real
window, each event waited for until the program says it has taken it in.

The program runs with ``--trace FILE`` (:mod:`realtime.app.trace`): one line per drawn
frame with the key, button and wheel events it has received so far and where it saw the
mouse. After each xdotool step :func:`session` waits until the trace shows that step's
events (or the mouse where the step put it), then for :data:`SETTLE_FRAMES` more frames,
so a slow or loaded machine (the software rasteriser at a few frames a second) cannot
lose a drag or a key to a fixed sleep. ``["sleep", S]`` steps are real time, for drives;
``["leave"]`` moves the mouse out of the window (to the screen's far corner).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from tests.render_scenes import REPO

SIZE = (800, 600)
FIRST_FRAMES = 8  # drawn before the first step: the solve, shaders, panels laid out
SETTLE_FRAMES = 3  # after a step's events arrive: panel requests act on the next frame
MIN_GAP_S = 0.5  # between steps: two clicks never merge into a double-click
WAIT_S = 120.0  # for one step to be taken in, on a loaded machine
OPTIONS_WITH_VALUE = {"--window", "--delay", "--repeat", "--screen", "--clearmodifiers-delay"}
SCROLL_BUTTONS = {"4", "5", "6", "7"}


@dataclass(frozen=True)
class Expect:
    """What the trace must show once a step is taken in: counts at least these, and the
    mouse at ``cursor`` (window pixels) if given."""

    keys: int = 0
    buttons: int = 0
    scrolls: int = 0
    cursor: tuple[float, float] | None = None
    leaves: int = 0

    def met(self, line: dict) -> bool:
        if line["keys"] < self.keys or line["buttons"] < self.buttons \
                or line["scrolls"] < self.scrolls or line["leaves"] < self.leaves:
            return False
        return self.cursor is None or (abs(line["cursor"][0] - self.cursor[0]) < 0.5
                                       and abs(line["cursor"][1] - self.cursor[1]) < 0.5)


def expect_after(step: list[str], line: dict) -> Expect:
    """The trace ``step`` must lead to, from the trace ``line`` before it."""
    command = step[0]
    args, options, i = [], {}, 1
    while i < len(step):
        if step[i].startswith("--"):
            takes = step[i] in OPTIONS_WITH_VALUE
            options[step[i]] = step[i + 1] if takes else ""
            i += 2 if takes else 1
        else:
            args.append(step[i])
            i += 1
    keys, buttons, scrolls = line["keys"], line["buttons"], line["scrolls"]
    cursor = None
    if command == "leave":
        return Expect(keys, buttons, scrolls, None, line["leaves"] + 1)
    if command in ("key", "keydown", "keyup"):
        # Each key of each combination (ctrl+z: two keys) goes down and, for "key", up.
        pressed = sum(len(combo.split("+")) for combo in args)
        keys += pressed * (2 if command == "key" else 1)
    elif command in ("mousedown", "mouseup"):
        if args[0] in SCROLL_BUTTONS:
            scrolls += 1 if command == "mousedown" else 0
        else:
            buttons += 1
    elif command == "click":
        repeat = int(options.get("--repeat", "1"))
        if args[0] in SCROLL_BUTTONS:
            scrolls += repeat
        else:
            buttons += 2 * repeat
    elif command == "mousemove":
        assert "--window" in options, f"{step}: move within the window (--window WINDOW)"
        cursor = (float(args[0]), float(args[1]))
    else:
        raise AssertionError(f"{step}: no way to tell when the program has taken it in")
    return Expect(keys, buttons, scrolls, cursor, line["leaves"])


class Trace:
    """The program's trace file, read as it grows."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._offset = 0
        self._partial = ""
        self.last: dict | None = None

    def read(self) -> dict | None:
        """The newest complete line (None before the first frame)."""
        if not self.path.exists():
            return self.last
        with open(self.path, encoding="utf-8") as f:
            f.seek(self._offset)
            text = f.read()
            self._offset = f.tell()
        lines = (self._partial + text).split("\n")
        self._partial = lines.pop()
        for line in reversed(lines):
            if line.strip():
                self.last = json.loads(line)
                break
        return self.last


class Program:
    """The window program under a private X server, its output kept in files."""

    def __init__(self, display: str, scene: Path, extra: list[str], report: Path,
                 cwd: Path = REPO) -> None:
        folder = report.parent
        self.env = {k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"}
        self.env.update(DISPLAY=display, PYTHONPATH=str(REPO))
        self.trace = Trace(folder / f"{report.stem}.trace")
        self.out_path, self.err_path = folder / f"{report.stem}.out", folder / f"{report.stem}.err"
        with open(self.out_path, "w") as out, open(self.err_path, "w") as err:
            self.process = subprocess.Popen(
                [sys.executable, str(REPO / "run.py"), str(scene), "--size",
                 f"{SIZE[0]}x{SIZE[1]}", "--report", str(report), "--trace",
                 str(self.trace.path), *extra], cwd=cwd, env=self.env, stdout=out, stderr=err)

    def output(self) -> str:
        return (self.out_path.read_text(errors="replace")[-2000:] + "\n"
                + self.err_path.read_text(errors="replace")[-4000:])

    def wait_for(self, what: str, ready: Callable[[dict], bool], timeout: float = WAIT_S
                 ) -> dict | None:
        """Poll the trace until ``ready(line)``; None if the program quit first."""
        deadline = time.monotonic() + timeout
        while True:
            line = self.trace.read()
            if line is not None and ready(line):
                return line
            if self.process.poll() is not None:
                return None
            if time.monotonic() > deadline:
                raise AssertionError(f"the program did not take in {what} within {timeout:g} s "
                                     f"(last trace line: {line}); its output:\n{self.output()}")
            time.sleep(0.05)

    def settle(self, what: str, line: dict) -> None:
        """Wait until the program has drawn SETTLE_FRAMES frames after ``line``."""
        self.wait_for(what, lambda now: now["frame"] >= line["frame"] + SETTLE_FRAMES)

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait()


def solved(scene: Path) -> tuple:
    """``(loaded scene, motions)``: the scene's tracks solved as the program solves them."""
    from realtime.app.edit import Document
    from realtime.app.solving import solve_tracks
    from realtime.model.scene import load_scene

    loaded = load_scene(scene)
    doc = Document(loaded.take, tuple(t.rig for t in loaded.tracks),
                   tuple(str(t.rig_path) for t in loaded.tracks))
    return loaded, solve_tracks(doc, loaded.terrain)


def timeline_span(scene: Path) -> float:
    """Seconds the program's timeline spans for ``scene`` (the time axes' and the frame
    slider's ends): its solved range, on until every vehicle rests at its last key."""
    loaded, motions = solved(scene)
    return (motions[0].frame_count - 1) / loaded.fps


def session(display: str, scene: Path, steps: list[list[str]], extra: list[str],
            report: Path, after: Callable[[str, int], None] | None = None,
            cwd: Path = REPO) -> dict:
    """Run the program in ``cwd`` (F12 saves its screenshots there), play ``steps``
    (xdotool argument lists; ``WINDOW`` is replaced by the window's id), each taken in
    before the next, then ``after(display, window)`` if given (for example closing the
    window), and wait for it to quit; returns its report."""
    program = Program(display, scene, extra, report, cwd)
    try:
        found = subprocess.run(["xdotool", "search", "--sync", "--onlyvisible", "--name",
                                "realtime - "], env=program.env, capture_output=True, text=True,
                               timeout=180)
        window = found.stdout.split()[0]
        program.wait_for(f"its first {FIRST_FRAMES} frames",
                         lambda line: line["frame"] >= FIRST_FRAMES)
        for step in steps:
            if step[0] == "sleep":
                time.sleep(float(step[1]))
                continue
            sent = time.monotonic()
            before = program.trace.read()
            assert before is not None, f"no trace before {step}; output:\n{program.output()}"
            expect = expect_after(step, before)
            args = [a.replace("WINDOW", window) for a in step]
            if step[0] == "leave":
                screen = subprocess.run(["xdotool", "getdisplaygeometry"], env=program.env,
                                        capture_output=True, text=True, check=True).stdout
                width, height = (int(v) for v in screen.split())
                args = ["mousemove", str(width - 1), str(height - 1)]
            subprocess.run(["xdotool", *args], env=program.env, check=True, timeout=30)
            what = f"xdotool {' '.join(step)} ({expect})"
            seen = program.wait_for(what, expect.met)
            if seen is None:
                break  # it quit (the step was its last, or it failed: checked below)
            program.settle(what, seen)
            time.sleep(max(0.0, MIN_GAP_S - (time.monotonic() - sent)))
        if after is not None:
            after(display, int(window))
        program.process.wait(timeout=180)
    finally:
        program.stop()
    assert program.process.returncode == 0, program.output()
    return json.loads(report.read_text())
