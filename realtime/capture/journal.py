"""The recording journal: raw samples flushed beside the take while a drive is recorded.

``NAME.take.json.journal`` is JSON lines. The first line says what is being recorded
(track, rig, punch-in range, fit settings); every further line holds a block of samples
``[t, x, y, psi, speed, limit_flags]``. Blocks are written, flushed and synced to disk at
least every ``flush_interval`` seconds of recording, so a crash or a kill loses at most
that much. The journal is removed once the take is saved; one that is still there on the
next start is an unfinished recording, which :func:`read_journal` reads back (a last
line cut short by the crash is ignored).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from realtime.errors import FileFormatError
from realtime.model.fields import read_bytes

JOURNAL_SUFFIX = ".journal"
FLUSH_INTERVAL = 0.5  # s of recording between syncs: a kill loses less than a second
MAX_JOURNAL_BYTES = 512 * 1024 * 1024


def journal_path(take_path: str | Path) -> Path:
    take_path = Path(take_path)
    return take_path.with_name(take_path.name + JOURNAL_SUFFIX)


@dataclass
class JournalHeader:
    """What the recording is: enough to turn its samples into a take."""

    track: str
    rig: str  # rig file, relative to the take's folder (as in the take)
    start: float = 0.0  # take time the recording starts at
    punch_out: float | None = None  # keys after this time are kept (a punch-in)
    new_track: bool = False  # the track did not exist before this recording
    started: str = ""  # ISO-8601 time the recording started
    settings: dict = field(default_factory=dict)  # FitSettings fields

    def to_dict(self) -> dict:
        return {"format": 1, "kind": "recording", "track": self.track, "rig": self.rig,
                "start": self.start, "punch_out": self.punch_out,
                "new_track": self.new_track, "started": self.started,
                "settings": self.settings}


class JournalWriter:
    """Appends samples to the journal; ``flush`` syncs when the interval has passed."""

    def __init__(self, path: str | Path, header: JournalHeader,
                 flush_interval: float = FLUSH_INTERVAL) -> None:
        self.path = Path(path)
        self.flush_interval = flush_interval
        self._pending: list[list[float]] = []
        self._last_flush_t: float | None = None
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._file = os.fdopen(fd, "w", encoding="utf-8")
        self._file.write(json.dumps(header.to_dict()) + "\n")
        self._sync()

    def append(self, t: float, x: float, y: float, psi: float, speed: float,
               flags: int) -> None:
        """Queue one sample and flush if ``flush_interval`` of recording has passed."""
        self._pending.append([t, x, y, psi, speed, int(flags)])
        if self._last_flush_t is None:
            self._last_flush_t = t
        if t - self._last_flush_t >= self.flush_interval:
            self.flush()

    def flush(self) -> None:
        if self._pending:
            self._file.write(json.dumps({"s": self._pending}) + "\n")
            self._last_flush_t = self._pending[-1][0]
            self._pending = []
            self._sync()

    def _sync(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self, remove: bool = False) -> None:
        """Flush and close; ``remove`` deletes the journal (the take is saved)."""
        if not self._file.closed:
            self.flush()
            self._file.close()
        if remove:
            self.path.unlink(missing_ok=True)


@dataclass
class Journal:
    """A journal read back: its header and samples (N, 6) t, x, y, psi, speed, flags."""

    path: Path
    header: JournalHeader
    samples: np.ndarray
    truncated: bool  # the last line was cut short (a crash while writing)


def read_journal(path: str | Path) -> Journal:
    """Read a journal; a last line cut short is dropped, anything else wrong is an
    error naming the line."""
    path = Path(path)
    if not os.path.isfile(path):
        raise FileFormatError(path, None, "no recording journal here (or not a regular file)")
    lines = read_bytes(path, MAX_JOURNAL_BYTES).split(b"\n")
    truncated = False
    if lines and lines[-1] == b"":
        lines.pop()
    records = []
    for number, raw in enumerate(lines, start=1):
        try:
            records.append(json.loads(raw.decode("utf-8")))
        except (ValueError, RecursionError):  # bad UTF-8 or JSON, numbers too long
            if number == len(lines):
                truncated = True
                break
            raise FileFormatError(path, f"line {number}", "not a JSON record") from None
    if not records or not isinstance(records[0], dict) or records[0].get("kind") != "recording":
        raise FileFormatError(path, "line 1", "expected the journal header")
    head = records[0]
    try:
        punch_out = head.get("punch_out")
        header = JournalHeader(
            track=str(head["track"]), rig=str(head["rig"]), start=float(head["start"]),
            punch_out=None if punch_out is None else float(punch_out),
            new_track=bool(head.get("new_track", False)),
            started=str(head.get("started", "")), settings=dict(head.get("settings") or {}))
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise FileFormatError(path, "line 1", f"bad journal header: {exc}") from None
    blocks = []
    for number, record in enumerate(records[1:], start=2):
        rows = record.get("s") if isinstance(record, dict) else None
        try:
            block = np.asarray(rows, dtype=float)
        except (TypeError, ValueError):
            block = None
        if block is None or block.ndim != 2 or block.shape[1] != 6 \
                or not np.all(np.isfinite(block)):
            raise FileFormatError(path, f"line {number}", "expected a block of samples "
                                  "[t, x, y, psi, speed, flags]")
        blocks.append(block)
    samples = np.concatenate(blocks) if blocks else np.zeros((0, 6))
    if len(samples) > 1:
        keep = np.concatenate([[True], np.diff(samples[:, 0]) > 0])
        samples = samples[keep]
    return Journal(path, header, samples, truncated)
