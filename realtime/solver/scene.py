"""A whole scene solved: every track of a :class:`~realtime.model.scene.Scene` on one timeline."""

from __future__ import annotations

from realtime.model.motion import Motion
from realtime.model.scene import Scene
from realtime.solver import solve_many
from realtime.solver.intent import check_track_keys


def solve_scene(scene: Scene) -> list[Motion]:
    """Every track of the scene solved on its terrain, one motion per track, in track order.

    A track whose keys the solver cannot take raises ValueError naming it and the key."""
    for track in scene.tracks:
        check_track_keys(track.keys, f"track {track.name!r}")
    return solve_many(scene.rigs, scene.keys, terrain=scene.terrain, fps=scene.fps,
                      names=[t.name for t in scene.tracks])


def default_frame_count(scene: Scene) -> int:
    """The default frame range's length: on until every vehicle rests at its last key.

    ``render``, ``export``, ``solve``, ``farm plan`` and ``verify`` all default to this
    range, so a farm job covers the same frames a single-machine render writes."""
    return max(m.frame_count for m in solve_scene(scene))
