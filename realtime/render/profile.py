"""Per-pass frame timing: CPU wall time between laps, each lap closed by ``ctx.finish()``.

A :class:`PassTimer` is off by default and then costs nothing (no ``finish``, so the GL
driver keeps overlapping work). Turned on (benchmarks, ``--profile``), each ``lap(name)``
waits for the GPU (or llvmpipe's raster threads) to finish what was issued and charges
the time since the previous lap to ``name``: the split of one frame by pass. Each lap
also charges the process's CPU time (every thread: Python, the driver and llvmpipe's raster
threads), which a machine shared with other work inflates far less than the wall time.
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
        self.cpu_frames: list[dict[str, float]] = []
        self._cpu: dict[str, float] = defaultdict(float)
        self._last = 0.0
        self._last_cpu = 0.0

    def start(self) -> None:
        """Begin a frame (the previous one, if any laps were taken, is kept)."""
        if not self.enabled:
            return
        if self._current:
            self.frames.append(dict(self._current))
            self.cpu_frames.append(dict(self._cpu))
        self._current = defaultdict(float)
        self._cpu = defaultdict(float)
        if self.ctx is not None:
            self.ctx.finish()
        self._last = time.perf_counter()
        self._last_cpu = time.process_time()

    def lap(self, name: str) -> None:
        """Charge the time since the last lap (after finishing the GL work) to ``name``."""
        if not self.enabled:
            return
        if self.ctx is not None:
            self.ctx.finish()
        now, cpu = time.perf_counter(), time.process_time()
        self._current[name] += (now - self._last) * 1000.0
        self._cpu[name] += (cpu - self._last_cpu) * 1000.0
        self._last, self._last_cpu = now, cpu

    def stop(self) -> None:
        self.start()
        self._current = defaultdict(float)
        self._cpu = defaultdict(float)

    def medians(self, cpu: bool = False) -> dict[str, float]:
        """Median milliseconds per pass over the kept frames (0 for a pass never lapped);
        ``cpu``: CPU milliseconds of the process (all threads) instead of wall time."""
        frames = self.cpu_frames if cpu else self.frames
        names = [n for n in PASSES if any(n in f for f in frames)]
        names += sorted({n for f in frames for n in f} - set(names))
        return {n: statistics.median(f.get(n, 0.0) for f in frames) for n in names}

    def reset(self) -> None:
        self.frames.clear()
        self.cpu_frames.clear()
        self._current = defaultdict(float)
        self._cpu = defaultdict(float)
