"""Solver output packed for drawing: every vehicle's per-frame transforms as (V, F, ...) arrays.

The renderer never computes motion: it indexes these arrays with a frame number and
uploads the result. Every motion spans the same frames (the solver gives every vehicle
one timeline, on until the last comes to rest): a shorter one held at its last frame would
freeze a body still swaying on its springs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from realtime.model.motion import Motion


@dataclass(frozen=True)
class FramePose:
    """What one frame draws, for V vehicles."""

    body: np.ndarray  # (V, 4, 4)
    chassis: np.ndarray  # (V, 4, 4)
    wheels: np.ndarray  # (V, 4, 4, 4)
    limit_flags: np.ndarray  # (V,) int


class MotionFrames:
    """Stacked motions; :meth:`pose` gives one frame for all vehicles with no Python loop."""

    def __init__(self, motions: list[Motion]) -> None:
        if not motions:
            raise ValueError("MotionFrames needs at least one motion")
        self.motions = list(motions)
        self.fps = float(motions[0].fps)
        self.frame_count = motions[0].frame_count
        counts = sorted({m.frame_count for m in motions})
        if len(counts) > 1:
            raise ValueError(f"motions of {', '.join(map(str, counts))} frames: MotionFrames "
                             "needs one timeline")
        self.body = np.stack([m.body for m in motions])  # (V, F, 4, 4)
        self.chassis = np.stack([m.chassis for m in motions])
        self.wheels = np.stack([m.wheels for m in motions])  # (V, F, 4, 4, 4)
        self.limit_flags = np.stack([m.limit_flags.astype(np.int64) for m in motions])

    def replace(self, index: int, motion: Motion) -> MotionFrames:
        """One vehicle's motion swapped in place (an edit's re-solve on the same timeline;
        where its length changed, every motion changed: build a new stack)."""
        if motion.frame_count != self.frame_count:
            raise ValueError(f"a motion of {motion.frame_count} frames into a stack of "
                             f"{self.frame_count}: a new timeline needs a new stack")
        self.motions[index] = motion
        self.body[index] = motion.body
        self.chassis[index] = motion.chassis
        self.wheels[index] = motion.wheels
        self.limit_flags[index] = motion.limit_flags
        return self

    def updated(self, changed: dict[int, Motion]) -> MotionFrames:
        """Re-solved vehicles' motions ({index: motion}) swapped in place, or a new stack
        where the timeline's length changed (every motion is then among them)."""
        if any(m.frame_count != self.frame_count for m in changed.values()):
            motions = list(self.motions)
            for i, motion in changed.items():
                motions[i] = motion
            return MotionFrames(motions)
        for i, motion in changed.items():
            self.replace(i, motion)
        return self

    def clamp(self, frame: int) -> int:
        return int(min(max(frame, 0), self.frame_count - 1))

    def pose(self, frame: int) -> FramePose:
        f = self.clamp(frame)
        return FramePose(self.body[:, f], self.chassis[:, f], self.wheels[:, f],
                         self.limit_flags[:, f])

    def positions(self) -> np.ndarray:
        """(V * F, 3) every vehicle origin over the take, for framing cameras."""
        return self.chassis[:, :, :3, 3].reshape(-1, 3)

