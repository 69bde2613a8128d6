"""The app's solves: every track at start, then only the tracks an edit touched.

The window program solves and hands motions to the view (the view never solves). The
timeline is the whole document's default range, as ``run.py solve`` and ``render`` have
it: up to the latest key and on until every vehicle has come to rest at its last key (a
late vehicle plays on, never cut off mid-manoeuvre). After an edit only the edited
vehicles re-solve, ground included, on that timeline (every track still sets its length:
:func:`realtime.solver.solve_many` with ``only``), so each motion is the one a solve of
the whole document gives; where the edit changed the timeline's length (a late vehicle
now rests sooner or later), the other tracks follow it (:func:`resolve_edit`). Given
their motions before the edit, only the frames whose zero-rig pose the edit moved go
through the ground stage again (``previous``), at most ``GROUND_BUDGET`` of them in the
frame of the edit (the playhead's first), the rest over the next frames
(:func:`finish_pending`).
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


def resolve_edit(doc: Document, terrain: object | None, motions: Sequence[Motion],
                 touched: Sequence[int], earlier: Sequence[tuple[Rig, Motion]],
                 budget: int | None = GROUND_BUDGET,
                 playhead: int | None = None) -> dict[int, Motion]:
    """The motions an edit changed, {track: motion}: those of ``touched`` (``earlier``:
    per touched track, its rig and motion before the edit) and, where the timeline's
    length changed, every other track's too (``motions``: every track's before the edit),
    cut shorter or run on at rest at its last key. Those keep their ground answer on
    every frame they had (their zero rig is remembered: a look-up), so only new frames go
    through the ground stage."""
    touched = list(touched)
    if not touched:
        return {}
    solved = dict(zip(touched, solve_tracks(doc, terrain, touched, previous=earlier,
                                            budget=budget, playhead=playhead), strict=True))
    length = solved[touched[0]].frame_count
    others = [i for i in range(len(doc.tracks))
              if i not in solved and motions[i].frame_count != length]
    if others:
        earlier_others = [(doc.rigs[i], motions[i]) for i in others]
        again = solve_tracks(doc, terrain, others, previous=earlier_others, budget=budget,
                             playhead=playhead)
        solved.update(zip(others, again, strict=True))
    return solved


def solve_tracks(doc: Document, terrain: object | None, indices: Sequence[int] | None = None,
                 frames: int | None = None,
                 previous: Sequence[tuple[Rig, Motion] | None] | None = None,
                 budget: int | None = None, playhead: int | None = None) -> list[Motion]:
    """Motions of tracks ``indices`` (default: all), frames 0..frames-1 (default: the whole
    document's range, see the module's docstring), each the one a solve of every track
    gives; ``previous``: per chosen track, its rig and motion before the edit (or None);
    with it, ``budget`` caps the ground frames solved now (the playhead's always among
    them) and a motion whose ``ground_pending`` is set is finished by solving it again (see
    :func:`realtime.solver.solve_many`)."""
    import realtime

    chosen = None if indices is None else list(indices)
    if chosen is not None and not chosen:
        return []
    return realtime.solve_many(list(doc.rigs), [t.keys for t in doc.tracks],
                               terrain=terrain, fps=doc.take.fps, frames=frames,
                               names=[t.name for t in doc.tracks], previous=previous,
                               ground_budget=budget, playhead=playhead, only=chosen)
