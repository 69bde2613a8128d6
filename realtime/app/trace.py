"""The frame trace (``run.py --trace FILE``): one line per drawn frame saying what input
the program has taken in, for tools and tests that drive the window from outside.

Each line is a JSON object: ``frame`` (frames drawn so far), ``keys``, ``buttons`` and
``scrolls`` (window events received so far), ``leaves`` (times the mouse left the window; see
:class:`realtime.app.events.InputCounts`), ``cursor`` (the mouse in window pixels, as
that frame read it) and ``mode``. A frame's line is written once that frame has applied
its input and drawn, so a driver that sent an event waits until the counts include it,
then for a few more frames (panel requests take effect on the next frame), and knows the
program has acted on it rather than guessing with a sleep.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TextIO

from realtime.app.events import InputCounts, Mouse
from realtime.model.atomic import check_target


class FrameTrace:
    """Writes the trace file, one line per frame, each flushed as it is written."""

    def __init__(self, path: str | Path) -> None:
        self.path = check_target(path)
        self._file: TextIO | None = open(self.path, "w", encoding="utf-8", buffering=1)  # noqa: SIM115

    def frame(self, drawn: int, counts: InputCounts, mouse: Mouse, mode: str) -> None:
        if self._file is None:
            return
        self._file.write(json.dumps({
            "frame": drawn, "keys": counts.keys, "buttons": counts.buttons,
            "scrolls": counts.scrolls, "leaves": counts.leaves,
            "cursor": [round(mouse.x, 1), round(mouse.y, 1)],
            "mode": mode}) + "\n")

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
