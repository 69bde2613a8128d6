"""Reference ground finders: brute-force rays, to measure the compiled ground stage against.

Only benchmarks (``run.py bench ground``) and tests use these; the solver uses
:mod:`realtime.solver.ground`'s grid and mesh methods, which are exact. Here the contact
is the maximum of ``h + sqrt(r^2 - d^2)`` over rays cast at sample points of each wheel's
footprint, and the chassis is fitted in NumPy (:func:`fit_chassis`, the same fit as the
compiled ``_fit_frame``), one Embree call per fixed-point round:

- ``"sampled"``: ``samples`` rays per wheel (along, across; default 9 x 3);
- ``"adaptive"``: a coarse pattern, then up to two calls that add rays only inside the
  intervals whose bound could still raise the wheel (experimental: it misses bumps
  narrower than the coarse spacing).

Both sink into kerbs and bumps between their samples; that is what they are here to show.
"""

from __future__ import annotations

import numpy as np

from realtime.solver.ground import GroundPose, GroundStats, edge_plane, frame_geometry
from realtime.solver.layout import B_ACROSS, B_ALONG, B_CONTACT_Z, B_HEIGHT, BEST_SLOTS
from realtime.solver.rigarrays import RigArrays
from realtime.terrain import Terrain

REFERENCE_METHODS = ("sampled", "adaptive")
BRUTE_SAMPLES = (9, 3)  # rays per wheel for the brute-force method
ADAPTIVE_SAMPLES = (9, 3)  # coarse rays per wheel (along, across) for the adaptive method
ADAPTIVE_REFINE = ((2, 5), (2, 5))  # per refinement call: intervals per wheel, rays in each
ADAPTIVE_TOL = 0.001  # m: refine an interval only if it could raise the wheel this much


def reference_ground_detect(rigs: RigArrays, x: np.ndarray, y: np.ndarray, psi: np.ndarray,
                            terrain: Terrain, *, wheel_yaw: np.ndarray | None = None,
                            method: str = "sampled", samples: tuple[int, int] | None = None,
                            rounds: int = 8, tolerance: float = 1e-4
                            ) -> tuple[GroundPose, GroundStats]:
    """The ground stage with a brute-force finder: the same contract and outputs as
    :func:`realtime.solver.ground.ground_detect`, on a terrain."""
    if method not in REFERENCE_METHODS:
        raise ValueError(f"unknown reference ground method {method!r}; expected one of "
                         f"{REFERENCE_METHODS}")
    x, y, psi = (np.asarray(a, dtype=float) for a in (x, y, psi))
    v, f = x.shape
    px, py, hx, hy, wx, wy, fx, fy, _, _ = frame_geometry(rigs, x, y, psi, wheel_yaw)
    return _sampled(terrain, method, samples, rigs, v, f, px, py, hx, hy, wx, wy, fx, fy,
                    rounds, tolerance)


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
            fallback = edge_plane(terrain, px, py, radius[:, 2])
        want = _fill_missing(want, ok, rest[active], fallback[active])
        pos, rot, susp, wheel = fit_chassis(want, px[active], py[active], hx[active],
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
        ok = np.isfinite(best[..., B_HEIGHT])
        d, u = best[..., B_ALONG], best[..., B_ACROSS]
        cpt = np.stack([wx + d * fx + u * fy, wy + d * fy - u * fx, best[..., B_CONTACT_Z]],
                       axis=-1)
        return np.where(ok, best[..., B_HEIGHT], 0.0), ok, cpt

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
        best = np.empty((*value.shape[:-1], BEST_SLOTS))
        for slot, a in ((B_HEIGHT, value), (B_ALONG, d), (B_ACROSS, u), (B_CONTACT_Z, h)):
            best[..., slot] = np.take_along_axis(a, k, -1)[..., 0]
        return best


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


def _fill_missing(want: np.ndarray, ok: np.ndarray, rest: np.ndarray,
                  fallback: np.ndarray) -> np.ndarray:
    """Give wheels with no terrain a centre height from the others, as the ground stage does
    (three left: the plane through them; fewer: their mean; none: ``fallback``)."""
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


def fit_chassis(want, x, y, hx, hy, rest, travel):
    """Chassis pose, suspension and final wheel centres from desired centres (k, 4, 3): the
    compiled ``_fit_frame`` of :mod:`realtime.solver.ground_kernels` in NumPy."""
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
