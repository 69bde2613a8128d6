"""The frame-time governor: the window's 3D resolution and quality tier from measured frames.

Each displayed frame the window hands :meth:`FrameGovernor.frame` its frame time. Every
``interval`` frames the governor compares the median of the recent frames with the
target (default 30 fps): over it, the internal resolution scale goes down (the 3D
cost goes with the pixel count, so by about the square root of the overshoot, aiming a
tenth under the target); under 70 % of it, it goes back up, towards the window's own
resolution. At the lowest scale a frame still too slow drops to the next cheaper tier;
at full scale with time to spare it climbs back one tier, after a longer wait, so it
does not flap. No GL here:
the window's :class:`realtime.render.quality.ViewTarget` reads ``size(window)`` and
``tier``.
"""

from __future__ import annotations

import math
import statistics
from collections import deque

from realtime.render.quality import TIERS, Tier

DEFAULT_TARGET_FPS = 30.0
MIN_SCALE = 0.5  # the internal resolution never goes below half the window's per axis
SCALE_STEP = 1.0 / 32.0  # scales are multiples of this, so the target is rarely rebuilt


class FrameGovernor:
    """Dynamic internal resolution and quality tier that hold a frame-time target."""

    def __init__(self, tier: Tier = TIERS[0], target_fps: float = DEFAULT_TARGET_FPS,
                 scale: float = 1.0, min_scale: float = MIN_SCALE, interval: int = 6,
                 window: int = 9) -> None:
        self.tier_index = TIERS.index(tier)
        self.min_scale = float(min_scale)
        self.scale = self._quantise(scale)
        self.interval = int(interval)
        self.recent: deque[float] = deque(maxlen=int(window))
        self.set_target_fps(target_fps)
        self._since_change = 0
        self._calm = 0  # adjustments in a row with time to spare at full scale
        self.frame_ms = 0.0  # median of the recent frames

    def set_target_fps(self, fps: float) -> None:
        if not fps > 0:
            raise ValueError(f"target fps {fps}: expected a positive number")
        self.target_fps = float(fps)
        self.target_ms = 1000.0 / self.target_fps

    @property
    def tier(self) -> Tier:
        return TIERS[self.tier_index]

    def size(self, window: tuple[int, int]) -> tuple[int, int]:
        """Internal 3D resolution for a window size."""
        return (max(16, round(window[0] * self.scale)), max(16, round(window[1] * self.scale)))

    def _quantise(self, scale: float) -> float:
        scale = min(max(scale, self.min_scale), 1.0)
        return max(self.min_scale, math.floor(scale / SCALE_STEP + 1e-9) * SCALE_STEP)

    def frame(self, frame_ms: float) -> bool:
        """Record one displayed frame's time; True when scale or tier changed."""
        self.recent.append(float(frame_ms))
        self._since_change += 1
        if self._since_change < self.interval or len(self.recent) < min(3, self.recent.maxlen):
            return False
        self._since_change = 0
        ms = self.frame_ms = statistics.median(self.recent)
        target = self.target_ms
        scale, tier = self.scale, self.tier_index
        if ms > target:
            if self.scale > self.min_scale:
                # Aim a tenth under the target, so noise does not push it straight back over.
                shrink = min(0.97, max(0.7, math.sqrt(0.9 * target / ms)))
                self.scale = self._quantise(self.scale * shrink)
            elif self.tier_index < len(TIERS) - 1:
                self.tier_index += 1
            self._calm = 0
        elif ms < target * 0.7:
            if self.scale < 1.0:
                grow = min(1.15, math.sqrt(target * 0.85 / ms))
                self.scale = self._quantise(self.scale * grow + SCALE_STEP * 0.5)
                self._calm = 0
            else:
                self._calm += 1
                if ms < target * 0.45 and self._calm >= 4 and self.tier_index > 0:
                    self.tier_index -= 1
                    self._calm = 0
        else:
            self._calm = 0
        changed = (scale, tier) != (self.scale, self.tier_index)
        if changed:
            self.recent.clear()  # judge the new setting on its own frames
        return changed

    def describe(self, window: tuple[int, int] | None = None) -> str:
        """``"896x504 (70%) software"``: the HUD's view of the governor."""
        pct = f"{round(self.scale * 100):d}%"
        if window is None:
            return f"{pct} {self.tier.name}"
        w, h = self.size(window)
        return f"{w}x{h} ({pct}) {self.tier.name}"
