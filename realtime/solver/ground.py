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
from the triangles they hit), ``"sampled"`` (brute force, for comparison: the maximum over
``samples`` rays per wheel, one Embree call per fixed-point round), ``"adaptive"`` (per
round one Embree call for a coarse pattern, then up to two that add rays only inside the
intervals whose bound could still raise the wheel: experimental, it misses bumps narrower
than the coarse spacing). ``"auto"`` picks grid for heightfields, mesh otherwise.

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

from realtime.solver.ground_kernels import ground_frames, seed_points, wheel_frames
from realtime.solver.rigarrays import RigArrays
from realtime.terrain import Terrain

GROUND_METHODS = ("auto", "grid", "mesh", "sampled", "adaptive")
SEED_SAMPLES = (3, 2)  # seed rays per wheel (along, across) for the mesh walk
BRUTE_SAMPLES = (9, 3)  # rays per wheel for the brute-force method
ADAPTIVE_SAMPLES = (9, 3)  # coarse rays per wheel (along, across) for the adaptive method
ADAPTIVE_REFINE = ((2, 5), (2, 5))  # per refinement call: intervals per wheel, rays in each
ADAPTIVE_TOL = 0.001  # m: refine an interval only if it could raise the wheel this much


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
                 method: str = "auto", samples: tuple[int, int] | None = None) -> GroundPose:
    """Ground stage for all vehicles; ``terrain=None`` is the flat zero plane.

    x, y, psi: (V, F) zero-rig pose. ``wheel_yaw`` (V, F, 4): optional per-wheel steer
    relative to the heading, turning each footprint with its wheel.
    """
    return ground_detect(rigs, x, y, psi, terrain, wheel_yaw=wheel_yaw, method=method,
                         samples=samples)[0]


def ground_detect(rigs: RigArrays, x: np.ndarray, y: np.ndarray, psi: np.ndarray,
                  terrain: Terrain | None, *, wheel_yaw: np.ndarray | None = None,
                  method: str = "auto", samples: tuple[int, int] | None = None,
                  rounds: int = 8, tolerance: float = 1e-4) -> tuple[GroundPose, GroundStats]:
    """:func:`ground_stage` plus its :class:`GroundStats` (for benchmarks)."""
    x, y, psi = (np.asarray(a, dtype=float) for a in (x, y, psi))
    if terrain is None:
        return flat_ground(rigs, x, y, psi), GroundStats("flat", 0, 0, 0)
    if method not in GROUND_METHODS:
        raise ValueError(f"unknown ground method {method!r}; expected one of {GROUND_METHODS}")
    if method == "auto":
        method = "grid" if terrain.is_heightfield else "mesh"
    if method == "grid" and not terrain.is_heightfield:
        raise ValueError("ground method 'grid' needs a heightfield terrain")
    v, f = x.shape
    steered = wheel_yaw is not None
    yaw = np.asarray(wheel_yaw, dtype=float).reshape(v, f, 4) if steered else np.zeros((1, 1, 4))
    px, py, hx, hy, wx, wy, fx, fy, follows, held = wheel_frames(
        np.ascontiguousarray(x), np.ascontiguousarray(y), np.ascontiguousarray(psi), yaw,
        steered, rigs.wheel_rest)
    frame = (px, py, hx, hy, wx, wy, fx, fy)
    if method in ("sampled", "adaptive"):
        return _sampled(terrain, method, samples, rigs, v, f, *frame, rounds, tolerance)
    return _compiled(terrain, method, samples, rigs, v, f, *frame, follows, held, rounds,
                     tolerance)


def _compiled(terrain, method, samples, rigs, v, f, px, py, hx, hy, wx, wy, fx, fy, follows,
              held, rounds, tolerance) -> tuple[GroundPose, GroundStats]:
    """Grid and mesh: the fixed point per frame in :func:`ground_frames`."""
    n = v * f
    rays = calls = 0
    radius, half_width = rigs.wheel_radius, rigs.wheel_width / 2
    if method == "mesh":
        along, across = samples or SEED_SAMPLES
        local = np.empty((n * 4 * along * across, 3), dtype=np.float32)
        ox, oy, _ = terrain.scene_offset
        seed_points(wx, wy, fx, fy, f, radius, half_width, along, across, 0.8, ox, oy, local)
        seeds = terrain.cast_down_ids_local(local).reshape(n * 4, -1)
        rays, calls = len(local), 1
        ptr, idx, edge = terrain.adjacency
        stamp, stack, reached, mark = terrain.walk_scratch(2 * n * 4 * rounds)  # 2 passes
        data = (terrain.triangles, terrain.edge_neighbours, ptr, idx, edge, seeds, stamp, stack,
                reached)
    else:
        hf = terrain.heightfield
        data = (hf.heights, hf.origin[0], hf.origin[1], hf.spacing[0], hf.spacing[1])
        mark = 0
    position, rotation = np.empty((n, 3)), np.empty((n, 3, 3))
    centre, suspension = np.empty((n, 4, 3)), np.empty((n, 4))
    contact, found = np.empty((n, 4, 3)), np.empty((n, 4), dtype=np.bool_)
    used = np.zeros(n, dtype=np.int64)
    mean0 = np.empty(n)
    fallback = np.full(n, np.nan)

    def solve(frames, mark):
        return ground_frames(frames, f, held, follows, data, mark, wx, wy, fx, fy, radius,
                             half_width, rigs.wheel_rest, px, py, hx, hy,
                             rigs.suspension_travel, fallback, rounds, tolerance, position,
                             rotation, centre, suspension, contact, found, used, mean0)

    mark = solve(np.arange(n), mark)
    if not used.all():  # no wheel on terrain: the plane at the edge height under the car
        fallback[:] = _edge_plane(terrain, px, py, np.repeat(radius[:, 2], f))
        solve(np.flatnonzero(used == 0), mark)
    pose = GroundPose.from_frames(v, f, position, rotation, centre, suspension, contact, found)
    return pose, GroundStats(method, rays, calls, int(used.max()))


def _sampled(terrain, method, samples, rigs, v, f, px, py, hx, hy, wx, wy, fx, fy, rounds,
             tolerance) -> tuple[GroundPose, GroundStats]:
    """Brute force: one Embree call per round for the frames still moving."""
    n = v * f
    rest = np.repeat(rigs.wheel_rest, f, axis=0)  # (N, 4, 3)
    radius = np.repeat(rigs.wheel_radius, f, axis=0)
    half_width = np.repeat(rigs.wheel_width, f, axis=0) / 2
    travel = np.repeat(rigs.suspension_travel, f)
    kind = _AdaptiveFinder if method == "adaptive" else _ContactFinder
    finder = kind(terrain, samples, fx, fy, radius, half_width)

    centre = np.zeros((n, 4, 3))
    contact = np.zeros((n, 4, 3))
    found = np.zeros((n, 4), dtype=bool)
    suspension = np.zeros((n, 4))
    position = np.zeros((n, 3))
    rotation = np.zeros((n, 3, 3))
    fallback = None
    active = np.arange(n)
    done_rounds = 0
    for _ in range(rounds):
        done_rounds += 1
        z, ok, cpt = finder.evaluate(active, wx[active], wy[active])
        rows = (active, slice(None))
        found[rows], contact[rows] = ok, cpt
        want = np.stack([wx[active], wy[active], z], axis=-1)
        if fallback is None:
            fallback = _edge_plane(terrain, px, py, radius[:, 2])
        want = _fill_missing(want, ok, rest[active], fallback[active])
        pos, rot, susp, wheel = _fit_chassis(want, px[active], py[active], hx[active],
                                             hy[active], rest[active], travel[active])
        position[active], rotation[active], suspension[active] = pos, rot, susp
        centre[active] = wheel
        shift = np.hypot(wheel[..., 0] - wx[active], wheel[..., 1] - wy[active]).max(axis=1)
        wx[active], wy[active] = wheel[..., 0], wheel[..., 1]
        active = active[shift > tolerance]
        if len(active) == 0:
            break
    missing = ~found
    below = centre.copy()
    below[..., 2] -= radius
    contact[missing] = below[missing]
    pose = GroundPose.from_frames(v, f, position, rotation, centre, suspension, contact, found)
    return pose, GroundStats(method, finder.rays, finder.calls, done_rounds)


class _ContactFinder:
    """Brute-force wheel-centre heights over footprints, for any subset of the (N, 4) wheels."""

    def __init__(self, terrain: Terrain, samples: tuple[int, int] | None,
                 fx, fy, radius, half_width) -> None:
        self.terrain = terrain
        self.fx, self.fy, self.r, self.hw = fx, fy, radius, half_width
        self.samples = samples or BRUTE_SAMPLES
        self.rays = 0
        self.calls = 0

    def _cast(self, sx: np.ndarray, sy: np.ndarray):
        self.rays += sx.size
        self.calls += 1
        return self.terrain.cast_down(sx, sy)

    def evaluate(self, rows: np.ndarray, wx: np.ndarray, wy: np.ndarray):
        """Centre heights (k, 4), found mask and contact points (k, 4, 3) for ``rows``."""
        fx, fy, r, hw = self.fx[rows], self.fy[rows], self.r[rows], self.hw[rows]
        best = self._brute(wx, wy, fx, fy, r, hw)
        ok = np.isfinite(best[..., 0])
        d, u = best[..., 1], best[..., 2]
        cpt = np.stack([wx + d * fx + u * fy, wy + d * fy - u * fx, best[..., 3]], axis=-1)
        return np.where(ok, best[..., 0], 0.0), ok, cpt

    def _brute(self, wx, wy, fx, fy, r, hw) -> np.ndarray:
        d, u = _pattern(*self.samples, r, hw, 1.0)
        sx = wx[..., None] + d * fx[..., None] + u * fy[..., None]
        sy = wy[..., None] + d * fy[..., None] - u * fx[..., None]
        hits = self._cast(sx, sy)
        top = self.terrain.bounds[1, 2] + 1.0
        h = (top - hits.t).reshape(sx.shape)
        value = np.where(hits.hit.reshape(sx.shape),
                         h + np.sqrt(np.maximum(r[..., None] ** 2 - d**2, 0.0)), -np.inf)
        k = np.argmax(value, axis=-1)[..., None]
        pick = [np.take_along_axis(a, k, -1)[..., 0] for a in (value, d, u, h)]
        return np.stack(pick, axis=-1)


class _AdaptiveFinder(_ContactFinder):
    """Coarse rays per wheel in one Embree call, then refinement calls that add rays only
    inside the intervals between neighbouring samples (along the rolling direction) whose
    bound ``max(h_left, h_right) + sqrt(r^2 - d_min^2)`` could still raise the wheel by more
    than ``ADAPTIVE_TOL``: steps, bends and the neighbourhood of the deciding sample."""

    def __init__(self, terrain, samples, fx, fy, radius, half_width) -> None:
        super().__init__(terrain, samples or ADAPTIVE_SAMPLES, fx, fy, radius, half_width)
        self.refine = ADAPTIVE_REFINE
        self.tol = ADAPTIVE_TOL

    def _heights(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        self.rays += x.size
        self.calls += 1
        return self.terrain.cast_down_heights(x, y)

    def evaluate(self, rows: np.ndarray, wx: np.ndarray, wy: np.ndarray):
        shape = wx.shape
        fx, fy, r, hw = (a[rows].ravel() for a in (self.fx, self.fy, self.r, self.hw))
        px, py = wx.ravel(), wy.ravel()
        m = len(px)
        along, across = self.samples
        a = np.linspace(-1.0, 1.0, along) if along > 1 else np.zeros(1)
        c = np.linspace(-1.0, 1.0, across) if across > 1 else np.zeros(1)
        d = np.broadcast_to(r[:, None, None] * a, (m, len(c), len(a)))
        u = np.broadcast_to(hw[:, None, None] * c[:, None], d.shape)
        r2 = (r * r)[:, None, None]
        h = self._heights(px[:, None, None] + d * fx[:, None, None] + u * fy[:, None, None],
                          py[:, None, None] + d * fy[:, None, None] - u * fx[:, None, None]
                          ).reshape(d.shape)
        value = h + np.sqrt(np.maximum(r2 - d * d, 0.0))
        flat = value.reshape(m, -1)
        k = np.argmax(flat, axis=1)
        rm = np.arange(m)
        best = flat[rm, k]
        bd, bu, bh = (x.reshape(m, -1)[rm, k] for x in (d, u, h))
        # intervals between along-neighbours, (M, I)
        dl, dr = d[..., :-1].reshape(m, -1), d[..., 1:].reshape(m, -1)
        hl, hr = h[..., :-1].reshape(m, -1), h[..., 1:].reshape(m, -1)
        ul = u[..., :-1].reshape(m, -1)
        live = np.ones(dl.shape, dtype=bool)
        r2 = r2[:, :, 0]
        for count, rays in self.refine:
            near = np.where(dl * dr <= 0.0, 0.0, np.minimum(np.abs(dl), np.abs(dr)))
            bound = np.maximum(hl, hr) + np.sqrt(np.maximum(r2 - near * near, 0.0))
            bound = np.where(live, bound, -np.inf)
            kk = min(count, bound.shape[1])
            if kk < bound.shape[1]:
                sel = np.argpartition(-bound, kk - 1, axis=1)[:, :kk]
            else:
                sel = np.broadcast_to(np.arange(kk), (m, kk))
            dl, dr, hl, hr, ul, bound = (np.take_along_axis(x, sel, 1)
                                         for x in (dl, dr, hl, hr, ul, bound))
            need = bound > best[:, None] + self.tol  # (M, kk)
            if not need.any():
                break
            t = np.arange(1, rays + 1) / (rays + 1)
            nd = dl[..., None] + (dr - dl)[..., None] * t  # (M, kk, rays)
            nh = np.full(nd.shape, -np.inf)
            mi, ki = np.nonzero(need)
            sd, su = nd[mi, ki], ul[mi, ki][:, None]
            sfx, sfy = fx[mi, None], fy[mi, None]
            nh[mi, ki] = self._heights(px[mi, None] + sd * sfx + su * sfy,
                                       py[mi, None] + sd * sfy - su * sfx).reshape(sd.shape)
            nv = (nh + np.sqrt(np.maximum(r2[:, :, None] - nd * nd, 0.0))).reshape(m, -1)
            j = np.argmax(nv, axis=1)
            top = nv[rm, j]
            up = top > best
            best = np.where(up, top, best)
            nu = np.broadcast_to(ul[..., None], nd.shape)
            for old, new in ((bd, nd), (bu, nu), (bh, nh)):
                old[up] = new.reshape(m, -1)[rm, j][up]
            # the next level's intervals: between neighbours within each refined interval
            pd = np.concatenate([dl[..., None], nd, dr[..., None]], axis=-1)
            ph = np.concatenate([hl[..., None], nh, hr[..., None]], axis=-1)
            dl, dr = pd[..., :-1].reshape(m, -1), pd[..., 1:].reshape(m, -1)
            hl, hr = ph[..., :-1].reshape(m, -1), ph[..., 1:].reshape(m, -1)
            ul = np.repeat(ul, rays + 1, axis=1)
            live = np.repeat(need, rays + 1, axis=1)
        ok = np.isfinite(best)
        cpt = np.stack([px + bd * fx + bu * fy, py + bd * fy - bu * fx, bh], axis=-1)
        return (np.where(ok, best, 0.0).reshape(shape), ok.reshape(shape),
                cpt.reshape(shape + (3,)))


def _pattern(along: int, across: int, r: np.ndarray, hw: np.ndarray, span: float):
    """Footprint sample offsets (..., S): ``along`` x ``across`` in the wheel's frame."""
    a = np.linspace(-span, span, along) if along > 1 else np.zeros(1)
    c = np.linspace(-1.0, 1.0, across) if across > 1 else np.zeros(1)
    ga, gc = (g.ravel() for g in np.meshgrid(a, c, indexing="ij"))
    return r[..., None] * ga, hw[..., None] * gc


def _edge_plane(terrain: Terrain, px: np.ndarray, py: np.ndarray, rear_radius) -> np.ndarray:
    """Per frame, the rear-wheel-centre height offset on the plane the ground continues as
    beyond the terrain (its edge height under the vehicle origin ``px, py``)."""
    return terrain.edge_height(np.ravel(px), np.ravel(py)) + np.ravel(rear_radius)


def _fill_missing(want: np.ndarray, ok: np.ndarray, rest: np.ndarray,
                  fallback: np.ndarray) -> np.ndarray:
    """Give wheels with no terrain a centre height from the others (see module doc)."""
    if ok.all():
        return want
    q = want[..., 2] - rest[..., 2]
    count = ok.sum(axis=1, keepdims=True)
    mean = np.where(ok, q, 0.0).sum(axis=1, keepdims=True) / np.maximum(count, 1)
    # Three wheels: FL + RR = FR + RL on the net's plane, so a missing wheel is the sum of
    # its two neighbours minus the opposite one.
    total = np.where(ok, q, 0.0).sum(axis=1, keepdims=True)
    planar = total - 2.0 * q[:, ::-1]
    fill = np.where(count == 3, planar, np.where(count > 0, mean, fallback[:, None]))
    out = want.copy()
    out[..., 2] = np.where(ok, q, fill) + rest[..., 2]
    return out


def _fit_chassis(want, x, y, hx, hy, rest, travel):
    """Chassis pose, suspension and final wheel centres from desired centres (k, 4, 3)."""
    q = want.copy()
    q[..., 2] -= rest[..., 2]  # remove front/rear radius difference: level on flat ground
    normal = np.cross(q[:, 1] - q[:, 2], q[:, 0] - q[:, 3])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    nx, ny, nz = normal.T
    forward = np.stack([hx, hy, -(nx * hx + ny * hy) / nz], axis=1)
    forward /= np.linalg.norm(forward, axis=1, keepdims=True)
    right = np.cross(forward, normal)
    rotation = np.stack([right, forward, normal], axis=-1)
    placed = np.einsum("kij,kwj->kwi", rotation, rest)
    along = np.einsum("kwi,ki->kw", want - placed, normal)
    z = (along.mean(axis=1) - x * nx - y * ny) / nz
    suspension = along - (x * nx + y * ny + z * nz)[:, None]
    excess = np.maximum(suspension.max(axis=1) - travel, 0.0)
    z += excess / nz
    suspension = np.maximum(suspension - excess[:, None], -travel[:, None])
    position = np.stack([x, y, z], axis=1)
    wheel = position[:, None] + placed + suspension[..., None] * normal[:, None]
    return position, rotation, suspension, wheel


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
    rotation = np.zeros((n_v, n_f, 3, 3))
    position = np.empty((n_v, n_f, 3))
    wheel = np.empty((n_v, n_f, 4, 3))
    contact = np.empty((n_v, n_f, 4, 3))
    for v in range(n_v):
        for f in range(n_f):
            c, s = math.cos(psi[v, f]), math.sin(psi[v, f])
            r = rotation[v, f]
            r[0, 0], r[0, 1], r[1, 0], r[1, 1], r[2, 2] = c, -s, s, c, 1.0
            position[v, f, 0], position[v, f, 1], position[v, f, 2] = x[v, f], y[v, f], height[v]
            for w in range(4):
                wx = x[v, f] + c * rest[v, w, 0] - s * rest[v, w, 1]
                wy = y[v, f] + s * rest[v, w, 0] + c * rest[v, w, 1]
                wheel[v, f, w, 0], wheel[v, f, w, 1] = wx, wy
                wheel[v, f, w, 2] = height[v] + rest[v, w, 2]
                contact[v, f, w, 0], contact[v, f, w, 1], contact[v, f, w, 2] = wx, wy, 0.0
    return rotation, position, wheel, contact
