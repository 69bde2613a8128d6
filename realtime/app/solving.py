"""The app's solves: every track at start, then only the tracks an edit touched.

The window program solves and hands motions to the view (the view never solves). After
an edit only the edited vehicles re-solve, ground included, on the take's timeline; given
their motions before the edit, only the frames whose zero-rig pose the edit moved go
through the ground stage again (``previous`` of :func:`realtime.solver.solve_many`), at
most ``GROUND_BUDGET`` of them in the frame of the edit (the playhead's first), the rest
over the next frames (:func:`finish_pending`).
"""

from __future__ import annotations

from collections.abc import Sequence

from realtime.app.edit import Document
from realtime.model.motion import Motion
from realtime.model.rig import Rig

GROUND_BUDGET = 160  # ground frames an edit's re-solve may take in one displayed frame


def finish_pending(doc: Document, terrain: object | None, motions: Sequence[Motion],
                   playhead: int | None = None) -> dict[int, Motion]:
    """One more step of every re-solve in progress: {track: its motion, further on}."""
    waiting = [i for i, m in enumerate(motions) if m.ground_pending is not None]
    solved = solve_tracks(doc, terrain, waiting, previous=[(doc.rigs[i], motions[i])
                                                          for i in waiting],
                          budget=GROUND_BUDGET, playhead=playhead)
    return dict(zip(waiting, solved, strict=True))


def solve_tracks(doc: Document, terrain: object | None, indices: Sequence[int] | None = None,
                 frames: int | None = None,
                 previous: Sequence[tuple[Rig, Motion] | None] | None = None,
                 budget: int | None = None, playhead: int | None = None) -> list[Motion]:
    """Motions of tracks ``indices`` (default: all), frames 0..frames-1 (default: the take's);
    ``previous``: per chosen track, its rig and motion before the edit (or None); with it,
    ``budget`` caps the ground frames solved now (the playhead's always among them) and a
    motion whose ``ground_pending`` is set is finished by solving it again (see
    :func:`realtime.solver.solve_many`)."""
    import realtime

    chosen = range(len(doc.tracks)) if indices is None else list(indices)
    if not chosen:
        return []
    tracks = [doc.tracks[i] for i in chosen]
    return realtime.solve_many([doc.rigs[i] for i in chosen], [t.keys for t in tracks],
                               terrain=terrain, fps=doc.take.fps,
                               frames=doc.take.frame_count if frames is None else frames,
                               names=[t.name for t in tracks], previous=previous,
                               ground_budget=budget, playhead=playhead)
