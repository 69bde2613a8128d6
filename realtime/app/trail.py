"""The live car's trail: where it drove in the last seconds, drawn on the ground.

Rebuilding the whole trail every frame (welding, simplification, culling chunks) cost a
few milliseconds of Python per frame. The trail is kept in two layers instead: the older
part (``live``) is rebuilt about once a second, and only the newest stretch since then
(``live_tip``, at most a second of samples) is rewritten every frame, as one polyline
without simplification. Both take every ``STEP``-th sample of the drive (samples at
fixed indices, so the older part does not shift between rebuilds), lifted ``LIFT`` above
the ground under each point.
"""

from __future__ import annotations

import numpy as np

TRAIL_COLOR = (0.35, 1.0, 0.45, 0.95)
TRAIL_SAMPLES = 2400  # how far back the trail reaches: 20 s of 120 Hz samples
STEP = 4  # every 4th sample (30 Hz) is a point of the trail
REBUILD_SAMPLES = 120  # the older part is rebuilt once the newest stretch is this long
LIFT = 0.1


class LiveTrail:
    """Two line layers of a renderer that show a live car's recent path."""

    def __init__(self, renderer, terrain=None) -> None:
        self.renderer = renderer
        self.terrain = terrain
        self.car = None  # the car the older part was built for
        self.cut = -1  # sample index where the older part ends and the newest stretch begins
        self.count = 0  # the car's sample count at the last update

    def _points(self, car, start: int, stop_at_newest: bool = True) -> np.ndarray:
        """Trail points from sample ``start`` (a multiple of STEP) on, with the newest."""
        xy = car.positions(start, STEP)
        n = car.sample_count
        if stop_at_newest and n - 1 > start and (n - 1 - start) % STEP:
            xy = np.concatenate([xy, car.positions(n - 1)])
        if self.terrain is None:
            z = np.zeros(len(xy))
        else:
            z = self.terrain.edge_height(xy[:, 0], xy[:, 1])
        return np.c_[xy, z + LIFT]

    def update(self, car) -> None:
        """Show ``car``'s trail as of its latest sample."""
        n = car.sample_count
        if car is not self.car or n < self.count or n - 1 - self.cut >= REBUILD_SAMPLES:
            self.car = car
            self.cut = (max(n - 1, 0) // STEP) * STEP
            first = -(-max(self.cut - TRAIL_SAMPLES, 0) // STEP) * STEP
            old = self._points(car, first, stop_at_newest=False)[: (self.cut - first) // STEP + 1]
            if len(old) > 1:
                segs = np.stack([old[:-1], old[1:]], axis=1)
                self.renderer.set_lines("live", segs, np.tile(TRAIL_COLOR, (len(segs), 1)))
            else:
                self._clear("live")
        self.count = n
        self.renderer.set_polyline("live_tip", self._points(car, self.cut), TRAIL_COLOR)

    def _clear(self, layer: str) -> None:
        self.renderer.set_lines(layer, np.zeros((0, 2, 3)), np.zeros((0, 2, 4)))

    def clear(self) -> None:
        """No trail (driving stopped)."""
        self._clear("live")
        self._clear("live_tip")
        self.car, self.cut, self.count = None, -1, 0
