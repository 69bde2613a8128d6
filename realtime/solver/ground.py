"""Ground stage (the GD rig): place the zero-plane vehicles on the terrain.

Contract used by the pipeline: :func:`ground_stage` takes every vehicle's zero-rig pose
``x, y, psi`` of shape (V, F) and returns a :class:`GroundPose` of (V, F, ...) arrays.
On flat ground (``terrain is None``) the result is the zero rig lifted to wheel height.

On a terrain (DESIGN step 5), per frame and wheel:

1. The wheel is a disc of its radius standing along its rolling direction, swept across
   the tyre width; its centre goes to ``max h(d) + sqrt(r^2 - d^2)`` over the footprint,
   evaluated exactly on the terrain's triangles (:mod:`realtime.terrain.footprint`), so
   it touches and never sinks, kerbs and sharp bumps included.
2. The four centres form the ground net. Its normal (cross product of the diagonals)
   is the chassis up axis; forward is the zero-rig heading projected vertically onto the
   net (the thesis's look-at constraint: seen from above, the heading never changes);
   the vehicle origin keeps the zero rig's x, y and sits where the suspension offsets
   average zero (the net's centre).
3. Each wheel's suspension offset along the up axis is what is left, clamped to the rig's
   travel: a wheel that would compress past its travel lifts the body instead (so it
   still never sinks); one that would droop past it hangs in the air.
4. A tilted chassis moves the wheels horizontally (a front wheel on a slope is nearer
   the rear axle seen from above), so the contact is found again where the wheels really
   are, until they stop moving (fixed point, typically 2-4 rounds on slopes, 1 on flat).

A wheel with nothing under it is flagged in ``off_terrain`` and takes its height from the
other wheels' net (three left: the plane through them; fewer: their mean). With no wheel
on the terrain the ground continues as a plane at the terrain's edge height
(:meth:`realtime.terrain.Terrain.edge_height` under the vehicle), so nothing is ever NaN
and a car driven off the edge rolls on at the height it left.

Finding the contacts: ``method="grid"`` (heightfields; no rays), ``"mesh"`` (one Embree
call per solve casts a few seed rays per wheel and frame, then the kernel walks the mesh
from the triangles they hit). ``"auto"`` picks grid for heightfields, mesh otherwise. The
brute-force ray finders that benchmarks and tests compare against are in
:mod:`realtime.solver.reference_ground`.

For grid and mesh the whole fixed point runs compiled, frame by frame: contacts, ground
net, chassis fit, until the wheels stop moving. Each frame starts from the wheels' offsets
off the zero rig predicted from the frames before, so most frames take one round (the
answer is the same from any start, within the tolerance). In later rounds the mesh walk
starts again from the same seeds, reaching as far as the wheel has moved. A frame posed
exactly as the one before it (a hold) takes that frame's answer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from realtime.solver.ground_kernels import ground_frames, wheel_frames
from realtime.solver.rigarrays import RigArrays
from realtime.terrain import Terrain
from realtime.terrain.footprint import seed_points

GROUND_METHODS = ("auto", "grid", "mesh")
SEED_SAMPLES = (3, 2)  # seed rays per wheel (along, across) for the mesh walk


@dataclass(frozen=True)
class GroundPose:
    """The chassis on the ground, before secondary motion. Shapes (V, F, ...)."""

    position: np.ndarray  # (V, F, 3) vehicle origin (rear-axle centre, wheel height), world
    rotation: np.ndarray  # (V, F, 3, 3) chassis axes in world (columns: right, forward, up)
    wheel_center: np.ndarray  # (V, F, 4, 3) wheel centres in world, suspension included
    suspension: np.ndarray  # (V, F, 4) offset along the chassis up axis from rest (m), + = up
    contact: np.ndarray  # (V, F, 4, 3) ground contact points in world
    off_terrain: np.ndarray  # (V, F, 4) bool: no terrain under this wheel

    @staticmethod
    def from_frames(v: int, f: int, position, rotation, centre, suspension, contact,
                    found) -> GroundPose:
        """From flat per-frame arrays (V * F, ...); ``found``: a wheel has terrain under it."""
        return GroundPose(
            position=position.reshape(v, f, 3),
            rotation=rotation.reshape(v, f, 3, 3),
            wheel_center=centre.reshape(v, f, 4, 3),
            suspension=suspension.reshape(v, f, 4),
            contact=contact.reshape(v, f, 4, 3),
            off_terrain=~found.reshape(v, f, 4),
        )


@dataclass(frozen=True)
class GroundStats:
    """What one ground stage cost: rays cast, Embree calls and fixed-point rounds."""

    method: str
    rays: int
    embree_calls: int
    rounds: int


def ground_stage(rigs: RigArrays, x: np.ndarray, y: np.ndarray, psi: np.ndarray,
                 terrain: Terrain | None = None, *, wheel_yaw: np.ndarray | None = None,
                 method: str = "auto", samples: tuple[int, int] | None = None,
                 reuse: tuple[GroundPose, np.ndarray] | None = None) -> GroundPose:
    """Ground stage for all vehicles; ``terrain=None`` is the flat zero plane.

    x, y, psi: (V, F) zero-rig pose. ``wheel_yaw`` (V, F, 4): optional per-wheel steer
    relative to the heading, turning each footprint with its wheel. ``reuse``: an earlier
    answer on the same terrain (V, F) and a (V, F) mask of the frames whose answer stands
    (their pose has not changed); only the others are solved, each starting from the
    frames before it as a full solve would (see :func:`~realtime.solver.ground_kernels.
    ground_frames`).
    """
    return ground_detect(rigs, x, y, psi, terrain, wheel_yaw=wheel_yaw, method=method,
                         samples=samples, reuse=reuse)[0]


def ground_detect(rigs: RigArrays, x: np.ndarray, y: np.ndarray, psi: np.ndarray,
                  terrain: Terrain | None, *, wheel_yaw: np.ndarray | None = None,
                  method: str = "auto", samples: tuple[int, int] | None = None,
                  rounds: int = 8, tolerance: float = 1e-4,
                  reuse: tuple[GroundPose, np.ndarray] | None = None,
                  ) -> tuple[GroundPose, GroundStats]:
    """:func:`ground_stage` plus its :class:`GroundStats` (for benchmarks)."""
    x, y, psi = (np.asarray(a, dtype=float) for a in (x, y, psi))
    if terrain is None:
        return flat_ground(rigs, x, y, psi), GroundStats("flat", 0, 0, 0)
    if method not in GROUND_METHODS:
        raise ValueError(f"unknown ground method {method!r}; expected one of {GROUND_METHODS} "
                         "(the brute-force finders are in realtime.solver.reference_ground)")
    if method == "auto":
        method = "grid" if terrain.is_heightfield else "mesh"
    if method == "grid" and not terrain.is_heightfield:
        raise ValueError("ground method 'grid' needs a heightfield terrain")
    v, f = x.shape
    geometry = frame_geometry(rigs, x, y, psi, wheel_yaw)
    return _compiled(terrain, method, samples, rigs, v, f, geometry, rounds, tolerance, reuse)


def frame_geometry(rigs: RigArrays, x: np.ndarray, y: np.ndarray, psi: np.ndarray,
                   wheel_yaw: np.ndarray | None) -> tuple:
    """Every frame's zero-rig pose and wheel footprints, flattened to N = V * F frames (see
    :func:`~realtime.solver.ground_kernels.wheel_frames`)."""
    v, f = x.shape
    steered = wheel_yaw is not None
    yaw = np.asarray(wheel_yaw, dtype=float).reshape(v, f, 4) if steered else np.zeros((1, 1, 4))
    return wheel_frames(np.ascontiguousarray(x), np.ascontiguousarray(y),
                        np.ascontiguousarray(psi), yaw, steered, rigs.wheel_rest)


def _compiled(terrain, method, samples, rigs, v, f, geometry, rounds, tolerance,
              reuse) -> tuple[GroundPose, GroundStats]:
    """Grid and mesh: the fixed point per frame in :func:`ground_frames`."""
    n = v * f
    wx, wy, fx, fy = geometry[4:8]
    rays = calls = 0
    radius, half_width = rigs.wheel_radius, rigs.wheel_width / 2
    out = _outputs(n, reuse)
    todo = np.arange(n) if reuse is None else np.flatnonzero(~np.ravel(reuse[1]))
    if method == "mesh":
        along, across = samples or SEED_SAMPLES
        local = np.empty((n * 4 * along * across, 3), dtype=np.float32)
        ox, oy, _ = terrain.scene_offset
        seed_points(wx, wy, fx, fy, f, radius, half_width, along, across, 0.8, ox, oy, local)
        if len(todo) == n:
            seeds = terrain.cast_down_ids_local(local).reshape(n * 4, -1)
        else:  # rays only under the frames to solve
            seeds = np.full((n * 4, along * across), -1, dtype=np.int32)
            rows = (4 * todo[:, None] + np.arange(4)).ravel()
            wanted = local.reshape(n * 4, along * across, 3)[rows].reshape(-1, 3)
            seeds[rows] = terrain.cast_down_ids_local(wanted).reshape(len(rows), -1)
            local = wanted
        rays, calls = len(local), 1
        ptr, idx, edge = terrain.adjacency
        stamp, stack, reached, mark = terrain.walk_scratch(2 * n * 4 * rounds)  # 2 passes
        data = (terrain.triangles, terrain.edge_neighbours, ptr, idx, edge, seeds, stamp, stack,
                reached)
    else:
        hf = terrain.heightfield
        data = (hf.heights, hf.origin[0], hf.origin[1], hf.spacing[0], hf.spacing[1])
        mark = 0
    rig = (radius, half_width, rigs.wheel_rest, rigs.suspension_travel)
    position, rotation, centre, suspension, contact, found, used, mean0 = out
    fallback = np.full(n, np.nan)
    mark = ground_frames(todo, f, geometry, rig, data, mark, fallback, rounds, tolerance, out)
    if not used.all():  # no wheel on terrain: the plane at the edge height under the car
        fallback[:] = edge_plane(terrain, geometry[0], geometry[1], np.repeat(radius[:, 2], f))
        ground_frames(np.flatnonzero(used == 0), f, geometry, rig, data, mark, fallback,
                      rounds, tolerance, out)
    pose = GroundPose.from_frames(v, f, position, rotation, centre, suspension, contact, found)
    return pose, GroundStats(method, rays, calls, int(used.max()))


def _outputs(n: int, reuse: tuple[GroundPose, np.ndarray] | None) -> tuple:
    """The kernel's output arrays for N frames, holding ``reuse``'s answer where it stands
    (marked as solved in one round; its first-round mean is unknown, NaN)."""
    if reuse is None:
        return (np.empty((n, 3)), np.empty((n, 3, 3)), np.empty((n, 4, 3)), np.empty((n, 4)),
                np.empty((n, 4, 3)), np.empty((n, 4), dtype=np.bool_),
                np.zeros(n, dtype=np.int64), np.empty(n))
    pose, keep = reuse
    keep = np.ravel(keep)
    if pose.position.shape[:2] != np.shape(reuse[1]) or keep.size != n:
        raise ValueError(f"reuse: a ground pose and mask for {n} frames, got "
                         f"{pose.position.shape[:2]} and {np.shape(reuse[1])}")
    return (pose.position.reshape(n, 3).copy(), pose.rotation.reshape(n, 3, 3).copy(),
            pose.wheel_center.reshape(n, 4, 3).copy(), pose.suspension.reshape(n, 4).copy(),
            pose.contact.reshape(n, 4, 3).copy(), ~pose.off_terrain.reshape(n, 4),
            keep.astype(np.int64), np.full(n, np.nan))


def edge_plane(terrain: Terrain, px: np.ndarray, py: np.ndarray, rear_radius) -> np.ndarray:
    """Per frame, the rear-wheel-centre height on the plane the ground continues as beyond
    the terrain (its edge height under the vehicle origin ``px, py``)."""
    return terrain.edge_height(np.ravel(px), np.ravel(py)) + np.ravel(rear_radius)


def flat_ground(rigs: RigArrays, x: np.ndarray, y: np.ndarray, psi: np.ndarray) -> GroundPose:
    v, f = x.shape
    rotation, position, wheel_center, contact = _flat_kernel(
        np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(y, dtype=float),
        np.ascontiguousarray(psi, dtype=float), rigs.wheel_rest, rigs.wheel_radius[:, 2].copy())
    return GroundPose(
        position=position,
        rotation=rotation,
        wheel_center=wheel_center,
        suspension=np.zeros((v, f, 4)),
        contact=contact,
        off_terrain=np.zeros((v, f, 4), dtype=bool),
    )


@njit(cache=True)
def _flat_kernel(x: np.ndarray, y: np.ndarray, psi: np.ndarray, rest: np.ndarray,
                 height: np.ndarray) -> tuple:
    """The zero plane: chassis Rz(psi) at wheel height, wheels at rest, contacts below."""
    n_v, n_f = x.shape
    rotation = np.empty((n_v, n_f, 3, 3))
    position = np.empty((n_v, n_f, 3))
    wheel = np.empty((n_v, n_f, 4, 3))
    contact = np.empty((n_v, n_f, 4, 3))
    for v in range(n_v):
        for f in range(n_f):
            c, s = math.cos(psi[v, f]), math.sin(psi[v, f])
            r = rotation[v, f]
            r[0, 0], r[0, 1], r[0, 2] = c, -s, 0.0
            r[1, 0], r[1, 1], r[1, 2] = s, c, 0.0
            r[2, 0], r[2, 1], r[2, 2] = 0.0, 0.0, 1.0
            position[v, f, 0], position[v, f, 1], position[v, f, 2] = x[v, f], y[v, f], height[v]
            for w in range(4):
                wx = x[v, f] + c * rest[v, w, 0] - s * rest[v, w, 1]
                wy = y[v, f] + s * rest[v, w, 0] + c * rest[v, w, 1]
                wheel[v, f, w, 0], wheel[v, f, w, 1] = wx, wy
                wheel[v, f, w, 2] = height[v] + rest[v, w, 2]
                contact[v, f, w, 0], contact[v, f, w, 1], contact[v, f, w, 2] = wx, wy, 0.0
    return rotation, position, wheel, contact
