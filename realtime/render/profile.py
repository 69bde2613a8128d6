"""Per-pass frame timing: CPU wall time between laps, each lap closed by ``ctx.finish()``.

A :class:`PassTimer` is off by default and then costs nothing (no ``finish``, so the GL
driver keeps overlapping work). Turned on (benchmarks, ``--profile``), each ``lap(name)``
waits for the GPU (or llvmpipe's raster threads) to finish what was issued and charges
the time since the previous lap to ``name``: the split of one frame by pass.
"""

from __future__ import annotations

import statistics
import time
from collections import defaultdict

import moderngl

PASSES = ("update", "upload", "shadow", "vehicles", "terrain", "sky", "overlays", "post",
          "panels", "present", "read-back")


class PassTimer:
    """Laps of one frame, kept over many frames for medians."""

    def __init__(self, ctx: moderngl.Context | None = None, enabled: bool = False) -> None:
        self.ctx = ctx
        self.enabled = enabled
        self.frames: list[dict[str, float]] = []
        self._current: dict[str, float] = defaultdict(float)
        self._last = 0.0

    def start(self) -> None:
        """Begin a frame (the previous one, if any laps were taken, is kept)."""
        if not self.enabled:
            return
        if self._current:
            self.frames.append(dict(self._current))
        self._current = defaultdict(float)
        if self.ctx is not None:
            self.ctx.finish()
        self._last = time.perf_counter()

    def lap(self, name: str) -> None:
        """Charge the time since the last lap (after finishing the GL work) to ``name``."""
        if not self.enabled:
            return
        if self.ctx is not None:
            self.ctx.finish()
        now = time.perf_counter()
        self._current[name] += (now - self._last) * 1000.0
        self._last = now

    def stop(self) -> None:
        self.start()
        self._current = defaultdict(float)

    def medians(self) -> dict[str, float]:
        """Median milliseconds per pass over the kept frames (0 for a pass never lapped)."""
        names = [n for n in PASSES if any(n in f for f in self.frames)]
        names += sorted({n for f in self.frames for n in f} - set(names))
        return {n: statistics.median(f.get(n, 0.0) for f in self.frames) for n in names}

    def reset(self) -> None:
        self.frames.clear()
        self._current = defaultdict(float)
