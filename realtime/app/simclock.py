"""Fixed simulation steps that keep up with the wall clock, or say plainly that they cannot.

Each displayed frame adds its wall time to an accumulator; the frame then runs as many
fixed steps as fit, so simulated time follows the wall clock at any frame rate (a
recorded drive lines up with the tracks that played during it). Only a stall longer
than ``max_lag`` (a window drag, a file dialog) is dropped beyond that, and a frame runs
at most ``max_steps`` steps; what is dropped shows in :attr:`SimClock.ratio` (simulated
over wall time for the last few seconds), which the HUD reports when it falls below 1.
"""

from __future__ import annotations

from collections import deque

FIXED_DT = 1.0 / 120.0
MAX_LAG = 1.0  # seconds: a longer stall is not caught up
MAX_STEPS = 120  # steps per displayed frame at most (a spiral guard)
RATIO_WINDOW = 3.0  # seconds of frames behind the ratio
KEEPS_UP = 0.98  # a ratio above this counts as real time


class SimClock:
    """Accumulator of wall time into fixed steps, and how far behind real time it runs."""

    def __init__(self, step: float = FIXED_DT, max_lag: float = MAX_LAG,
                 max_steps: int = MAX_STEPS) -> None:
        self.step = float(step)
        self.max_lag = float(max_lag)
        self.max_steps = int(max_steps)
        self.accumulator = 0.0
        self.dropped = 0.0  # wall seconds never simulated
        self._history: deque[tuple[float, float]] = deque()  # (wall, simulated) per frame

    def advance(self, frame_dt: float) -> int:
        """Fixed steps to run for a frame that took ``frame_dt`` seconds of wall time."""
        frame_dt = max(float(frame_dt), 0.0)
        self.accumulator += frame_dt
        excess = self.accumulator - min(self.max_lag, self.step * self.max_steps)
        if excess > 0:
            self.accumulator -= excess
            self.dropped += excess
        steps = min(int((self.accumulator + 1e-12) / self.step), self.max_steps)
        self.accumulator -= steps * self.step
        self._record(frame_dt, steps * self.step)
        return steps

    def _record(self, wall: float, simulated: float) -> None:
        history = self._history
        history.append((wall, simulated))
        total = sum(w for w, _ in history)
        while len(history) > 1 and total - history[0][0] > RATIO_WINDOW:
            total -= history.popleft()[0]

    @property
    def ratio(self) -> float:
        """Simulated / wall time over the last few seconds (1.0 = real time)."""
        wall = sum(w for w, _ in self._history)
        if wall <= 0:
            return 1.0
        simulated = sum(s for _, s in self._history)
        # What sits in the accumulator is simulated on the next frame, not lost.
        return min(1.0, (simulated + self.accumulator) / wall)

    @property
    def keeps_up(self) -> bool:
        return self.ratio >= KEEPS_UP
