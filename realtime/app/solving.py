"""The app's solves: every track at start, then only the tracks an edit touched.

The window program solves and hands motions to the view (the view never solves). After
an edit only the edited vehicles re-solve, ground included, on the take's timeline; given
their motions before the edit, only the frames whose zero-rig pose the edit moved go
through the ground stage again (``previous`` of :func:`realtime.solver.solve_many`).
"""

from __future__ import annotations

from collections.abc import Sequence

from realtime.app.edit import Document
from realtime.model.motion import Motion
from realtime.model.rig import Rig


def solve_tracks(doc: Document, terrain: object | None, indices: Sequence[int] | None = None,
                 frames: int | None = None,
                 previous: Sequence[tuple[Rig, Motion] | None] | None = None) -> list[Motion]:
    """Motions of tracks ``indices`` (default: all), frames 0..frames-1 (default: the take's);
    ``previous``: per chosen track, its rig and motion before the edit (or None)."""
    import realtime

    chosen = range(len(doc.tracks)) if indices is None else list(indices)
    if not chosen:
        return []
    tracks = [doc.tracks[i] for i in chosen]
    return realtime.solve_many([doc.rigs[i] for i in chosen], [t.keys for t in tracks],
                               terrain=terrain, fps=doc.take.fps,
                               frames=doc.take.frame_count if frames is None else frames,
                               names=[t.name for t in tracks], previous=previous)
