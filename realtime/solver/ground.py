"""Ground stage (the GD rig): place the zero-plane vehicle on the terrain.

Contract used by the pipeline: :func:`ground_stage` takes every vehicle's zero-rig pose
``x, y, psi`` of shape (V, F) and returns a :class:`GroundPose` of (V, F, ...) arrays.
On flat ground (``terrain is None``) the result is the zero rig lifted to wheel height.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from realtime.solver.rigarrays import RigArrays
from realtime.solver.transforms import rot_z


@dataclass(frozen=True)
class GroundPose:
    """The chassis on the ground, before secondary motion. Shapes (V, F, ...)."""

    position: np.ndarray  # (V, F, 3) vehicle origin (rear-axle centre, wheel height), world
    rotation: np.ndarray  # (V, F, 3, 3) chassis axes in world (columns: right, forward, up)
    wheel_center: np.ndarray  # (V, F, 4, 3) wheel centres in world, suspension included
    suspension: np.ndarray  # (V, F, 4) offset along the chassis up axis from rest (m), + = up
    contact: np.ndarray  # (V, F, 4, 3) ground contact points in world
    off_terrain: np.ndarray  # (V, F, 4) bool: no terrain under this wheel


def ground_stage(rigs: RigArrays, x: np.ndarray, y: np.ndarray, psi: np.ndarray,
                 terrain: object | None = None) -> GroundPose:
    """Ground stage for all vehicles; ``terrain=None`` is the flat zero plane."""
    if terrain is not None:
        raise NotImplementedError("terrain ground detection lands with the terrain issue")
    return flat_ground(rigs, x, y, psi)


def flat_ground(rigs: RigArrays, x: np.ndarray, y: np.ndarray, psi: np.ndarray) -> GroundPose:
    v, f = x.shape
    rotation = rot_z(psi)
    position = np.stack([x, y, np.broadcast_to(rigs.wheel_radius[:, 2:3], (v, f))], axis=-1)
    wheel_center = position[:, :, None, :] + np.einsum("vfij,vwj->vfwi", rotation, rigs.wheel_rest)
    contact = wheel_center.copy()
    contact[..., 2] = 0.0
    return GroundPose(
        position=position,
        rotation=rotation,
        wheel_center=wheel_center,
        suspension=np.zeros((v, f, 4)),
        contact=contact,
        off_terrain=np.zeros((v, f, 4), dtype=bool),
    )
