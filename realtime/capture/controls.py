"""Driver controls over time: what a controls file holds and what scripted drives replay.

A controls file is a CSV with the header ``t,throttle,brake,steer,handbrake,reverse``:
times in seconds (strictly increasing, from 0), throttle and brake in 0..1, steer in
-1..1 (+1 = full left), handbrake and reverse 0 or 1. Between rows the last row holds
(sample and hold). No GL and no window: ``run.py record`` and the tests drive a
:class:`realtime.capture.drive.LiveVehicle` from it exactly as the window does.
"""

from __future__ import annotations

import bisect
import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from realtime.capture.csvrows import number_rows
from realtime.errors import FileFormatError
from realtime.model.fields import read_text

CONTROL_COLUMNS = ("t", "throttle", "brake", "steer", "handbrake", "reverse")
MAX_ROWS = 1_000_000


@dataclass(frozen=True)
class DriverInput:
    """One frame's controls (the fields ``LiveVehicle.step`` reads)."""

    throttle: float = 0.0
    brake: float = 0.0
    steer: float = 0.0
    handbrake: bool = False
    reverse: bool = False
    reset: bool = False


@dataclass(frozen=True)
class ControlTrack:
    """Controls as sample-and-hold rows: ``times`` (s, increasing) and one input per row."""

    times: tuple[float, ...]
    inputs: tuple[DriverInput, ...]

    @property
    def duration(self) -> float:
        return self.times[-1] if self.times else 0.0

    def at(self, t: float) -> DriverInput:
        """The row in force at time t (the first row before it)."""
        i = bisect.bisect_right(self.times, t) - 1
        return self.inputs[max(i, 0)]

    @staticmethod
    def of(rows: Sequence[tuple[float, DriverInput]]) -> ControlTrack:
        return ControlTrack(tuple(float(t) for t, _ in rows), tuple(c for _, c in rows))


def parse_controls(text: str, path: str | Path = "<controls>") -> ControlTrack:
    """Read the CSV ``text`` (see :func:`_parse_controls`); a malformed CSV is a clear error."""
    try:
        return _parse_controls(text, path)
    except csv.Error as exc:
        raise FileFormatError(path, None, f"not a readable CSV: {exc}") from None


def _parse_controls(text: str, path: str | Path = "<controls>") -> ControlTrack:
    """Read a controls CSV; errors name the file, the line and the column."""
    reader = csv.reader(io.StringIO(text))
    try:
        header = next(reader)
    except StopIteration:
        raise FileFormatError(path, "line 1", "empty file; expected the header "
                              + ",".join(CONTROL_COLUMNS)) from None
    header = [h.strip() for h in header]
    if header != list(CONTROL_COLUMNS):
        raise FileFormatError(path, "line 1", f"header must be {','.join(CONTROL_COLUMNS)}, "
                              f"got {','.join(header)!r}")
    times: list[float] = []
    inputs: list[DriverInput] = []
    for line, values in number_rows(reader, CONTROL_COLUMNS, path, MAX_ROWS):
        t, throttle, brake, steer, handbrake, reverse = values
        where = f"line {line}"
        if t < 0 or (times and t <= times[-1]):
            raise FileFormatError(path, f"{where}: t", f"times must increase from 0, got {t:g}"
                                  + (f" after {times[-1]:g}" if times else ""))
        for name, value, low in (("throttle", throttle, 0.0), ("brake", brake, 0.0),
                                 ("steer", steer, -1.0)):
            if not low <= value <= 1.0:
                raise FileFormatError(path, f"{where}: {name}",
                                      f"must lie in [{low:g}, 1], got {value:g}")
        for name, value in (("handbrake", handbrake), ("reverse", reverse)):
            if value not in (0.0, 1.0):
                raise FileFormatError(path, f"{where}: {name}", f"must be 0 or 1, got {value:g}")
        times.append(t)
        inputs.append(DriverInput(throttle, brake, steer, bool(handbrake), bool(reverse)))
    if not times:
        raise FileFormatError(path, "line 2", "no rows after the header")
    return ControlTrack(tuple(times), tuple(inputs))


def load_controls(path: str | Path) -> ControlTrack:
    return parse_controls(read_text(path), path)


def controls_to_csv(track: ControlTrack) -> str:
    lines = [",".join(CONTROL_COLUMNS)]
    for t, c in zip(track.times, track.inputs, strict=True):
        lines.append(f"{t:.6g},{c.throttle:.6g},{c.brake:.6g},{c.steer:.6g},"
                     f"{int(c.handbrake)},{int(c.reverse)}")
    return "\n".join(lines) + "\n"
