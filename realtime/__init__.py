"""Real-time driving and recording tool for animating CG vehicles.

Scripts use the three top-level calls::

    import realtime
    scene = realtime.load_scene("scenes/default")
    motions = realtime.solve_many(scene.rigs, scene.keys, terrain=scene.terrain, fps=scene.fps)
"""

from realtime.model.scene import load_scene

__all__ = ["load_scene", "solve", "solve_many"]


def __getattr__(name: str):
    # The solver pulls in numba; import it only when a script asks for it.
    if name in ("solve", "solve_many"):
        from realtime import solver

        return getattr(solver, name)
    raise AttributeError(name)
