"""A whole scene solved: every track of a :class:`~realtime.model.scene.Scene` on one timeline."""

from __future__ import annotations

from realtime.model.motion import Motion
from realtime.model.scene import Scene
from realtime.solver import solve_many


def solve_scene(scene: Scene) -> list[Motion]:
    """Every track of the scene solved on its terrain, one motion per track, in track order."""
    return solve_many(scene.rigs, scene.keys, terrain=scene.terrain, fps=scene.fps,
                      names=[t.name for t in scene.tracks])
