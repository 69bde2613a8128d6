"""Path and key overlays of every track, rebuilt only where something changed.

Welding and simplifying the lines of 21 long paths takes far longer than a frame, so an
edit must not rebuild them all. Each track's lines are cached against the motion and
keys they were drawn from. The focus track (the selected one) lives in
its own line layer (``edit``, with the selection rings), so dragging its keys rebuilds
that one layer; the other tracks' layers are rebuilt only when one of them changes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from realtime.model.motion import Motion
from realtime.model.take import DriverKey
from realtime.render import overlays

Segments = tuple[np.ndarray, np.ndarray]
EMPTY: Segments = (np.zeros((0, 2, 3)), np.zeros((0, 2, 4)))


def track_lines(keys: Sequence[DriverKey], motion: Motion, color: Sequence[float],
                alpha: float, show_paths: bool, show_keys: bool) -> tuple[Segments, Segments]:
    """(intent path, feasible path + key gizmos) segments of one track."""
    intent, over = EMPTY, []
    if show_paths:
        intent, feasible = overlays.path_segments(motion, alpha)
        over.append(feasible)
    if show_keys:
        tint = (*[0.55 + 0.45 * c for c in color], alpha)
        over.append(overlays.key_gizmos(keys, motion, tint))
    return intent, overlays.merge(over) if over else EMPTY


class OverlayCache:
    """Per-track overlay segments and which of them the renderer's layers hold."""

    def __init__(self, renderer: object) -> None:
        self.renderer = renderer
        self._parts: dict[int, tuple[tuple, tuple[Segments, Segments], int]] = {}
        self._main: tuple | None = None
        self._serial = 0
        self.rebuilt_main = 0  # how often the other tracks' layers were rebuilt (tests)

    def _part(self, i: int, keys, motion, color, alpha, paths, keys_on):
        stamp = (keys, motion, alpha, paths, keys_on)
        cached = self._parts.get(i)
        if cached is not None:
            (k0, m0, *rest0), (k1, m1, *rest1) = cached[0], stamp
            if k0 is k1 and m0 is m1 and rest0 == rest1:  # keys and motion by identity
                return cached
        self._serial += 1
        entry = (stamp, track_lines(keys, motion, color, alpha, paths, keys_on), self._serial)
        self._parts[i] = entry
        return entry

    def refresh(self, keys: Sequence[Sequence[DriverKey]], motions: Sequence[Motion],
                colors: Sequence[Sequence[float]], selected: int | None, focus: int | None,
                show_paths: bool, show_keys: bool, extra: Segments = EMPTY) -> None:
        """Put every track on screen; ``focus`` goes to the ``edit`` layer with ``extra``."""
        parts = [self._part(i, keys[i], motions[i], colors[i],
                            1.0 if selected in (None, i) else 0.45, show_paths, show_keys)
                 for i in range(len(motions))]
        main = tuple((i, p[2]) for i, p in enumerate(parts) if i != focus)
        if main != self._main:
            others = [p[1] for i, p in enumerate(parts) if i != focus]
            self.renderer.set_lines("intent", *overlays.merge([o[0] for o in others]))
            self.renderer.set_lines("overlay", *overlays.merge([o[1] for o in others]))
            self._main = main
            self.rebuilt_main += 1
        edit = [extra]
        if focus is not None:
            edit += list(parts[focus][1])
        self.renderer.set_lines("edit", *overlays.merge(edit))
