"""The ``--frames`` grammar every command shares: ``A-B`` (inclusive) or one frame ``N``.

Frames are whole numbers from 0; spaces around the numbers and the dash are allowed.
"""

from __future__ import annotations

import re

from realtime.errors import RealtimeError

FRAME_RANGE = re.compile(r"^\s*(\d+)\s*(?:-\s*(\d+)\s*)?$")


def parse_frame_range(text: str | None, frame_count: int) -> range:
    """``"A-B"`` or ``"N"`` -> those frames, checked against the take's ``0..frame_count-1``;
    ``None`` -> every frame of the take."""
    last = frame_count - 1
    if text is None:
        return range(0, frame_count)
    match = FRAME_RANGE.match(text)
    if not match:
        raise RealtimeError(f"--frames {text!r}: expected A-B (e.g. 0-{last}) or one frame "
                            "number N")
    start = int(match.group(1))
    end = int(match.group(2)) if match.group(2) is not None else start
    if start > end:
        raise RealtimeError(f"--frames {text!r}: the first frame {start} is after the last {end}")
    if end > last:
        raise RealtimeError(f"--frames {text!r}: outside the take's frames 0-{last}")
    return range(start, end + 1)
