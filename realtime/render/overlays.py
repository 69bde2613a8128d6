"""Overlay geometry (NumPy only): intent and feasible paths, key gizmos, limit bites.

Each builder returns ``(points (S, 2, 3), colors (S, 2, 4))`` segment arrays, one
segment per frame of a path, for ``SceneRenderer.set_lines``. Paths come straight from
the solver's Motion (``intent_xy``, ``zero_xy``, ``limit_flags``); gizmos from the driver
keys, each key's ring, arrow and handles as chains of segments. Heights are the ground
under the vehicle (from the Motion's contacts), lifted a little.

:func:`line_levels` turns such segments into what the renderer keeps on the GPU, once
per solve: consecutive segments that share an end (position and colour) are welded into
polylines, each simplified with Ramer-Douglas-Peucker in world space at a ladder of
tolerances (``LEVEL_ERRORS``; every point where the colour changes, so every limit-bite
boundary, is kept at every level), cut into short chunks with bounding spheres for
frustum culling, and given a tangent per joint so that a polyline is drawn as one
continuous ribbon whose pieces meet edge to edge (a translucent path is blended once,
not doubled where pieces meet).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from realtime.model.motion import Motion
from realtime.model.take import DriverKey

# The intent path is blended once along its length (drawn as one ribbon); 0.84 is what two
# layers of 0.60 gave, the strength it showed when every frame's segment overlapped the next.
INTENT_COLOR = (0.25, 0.65, 1.00, 0.84)
FEASIBLE_COLOR = (1.00, 0.84, 0.30, 0.95)
LIMIT_COLOR = (1.00, 0.22, 0.12, 1.00)
KEY_COLOR = (0.97, 0.97, 0.97, 1.00)
HANDLE_COLOR = (0.80, 0.62, 1.00, 1.00)
LIFT = 0.06
Segments = tuple[np.ndarray, np.ndarray]
# World-space error (metres) of each level of detail of an overlay polyline: level 0 is the
# simplification every path gets (finer than a pixel up close), each level after it four
# times coarser; the renderer picks a level per chunk from its size on screen.
LEVEL_ERRORS = (0.005, 0.02, 0.08, 0.32, 1.28)
CHUNK = 48  # vertices of the unsimplified polyline per culling chunk
JOIN_COS = 0.5  # a turn sharper than 60 degrees ends one polyline and starts another
VERTEX_FLOATS = 10  # position 3, colour 4, joint tangent 3


def ground_z(motion: Motion) -> np.ndarray:
    """(F,) ground height under the rear axle centre, from the wheel contacts."""
    return motion.contact[:, 2:4, 2].mean(axis=1)


def _polyline(xyz: np.ndarray, colors: np.ndarray) -> Segments:
    pts = np.stack([xyz[:-1], xyz[1:]], axis=1)
    cols = np.stack([colors[:-1], colors[1:]], axis=1)
    return pts, cols


def path_segments(motion: Motion, alpha: float = 1.0) -> tuple[Segments, Segments]:
    """Intent path (blue) and feasible path (amber, red where a limit binds), separately."""
    z = ground_z(motion) + LIFT
    intent = np.c_[motion.intent_xy, z + 0.01]
    feasible = np.c_[motion.zero_xy, z + 0.02]
    f = len(z)
    intent_col = np.tile(np.array(INTENT_COLOR) * [1, 1, 1, alpha], (f, 1))
    bite = (np.asarray(motion.limit_flags) != 0)[:, None]
    feasible_col = np.where(bite, LIMIT_COLOR, FEASIBLE_COLOR) * [1, 1, 1, alpha]
    return _polyline(intent, intent_col), _polyline(feasible, feasible_col)


def handle_points(keys: Sequence[DriverKey]) -> tuple[np.ndarray, np.ndarray]:
    """(K, 2) in-handle and out-handle ends of each key (DESIGN step 1, the Bezier controls).

    Handles lie on the key's forward axis, negated for a reverse segment; an automatic
    handle is a third of the chord; a hold (same position) has none. A key without a
    handle on one side (first/last key) gets its own position.
    """
    p = np.array([[k.x, k.y] for k in keys], dtype=float)
    fwd = np.array([[-math.sin(k.heading), math.cos(k.heading)] for k in keys])
    h_in, h_out = p.copy(), p.copy()
    for i in range(len(keys) - 1):
        chord = float(np.linalg.norm(p[i + 1] - p[i]))
        if chord <= 1e-9:
            continue
        sign = -1.0 if keys[i + 1].reverse else 1.0
        out_len = keys[i].tan_out if keys[i].tan_out is not None else chord / 3
        in_len = keys[i + 1].tan_in if keys[i + 1].tan_in is not None else chord / 3
        h_out[i] = p[i] + sign * out_len * fwd[i]
        h_in[i + 1] = p[i + 1] - sign * in_len * fwd[i + 1]
    return h_in, h_out


def key_gizmos(keys: Sequence[DriverKey], motion: Motion, color: Sequence[float] = KEY_COLOR,
               ring_radius: float = 0.7, arrow: float = 2.2) -> Segments:
    """Per key: a ring at its position, a heading arrow, and its two tangent handles."""
    if not keys:
        return np.zeros((0, 2, 3)), np.zeros((0, 2, 4))
    z_ground = ground_z(motion)
    frames = np.clip(np.round(np.array([k.t for k in keys]) * motion.fps).astype(int), 0,
                     len(z_ground) - 1)
    z = z_ground[frames] + LIFT + 0.03
    p = np.array([[k.x, k.y] for k in keys], dtype=float)
    psi = np.array([k.heading for k in keys])
    fwd = np.stack([-np.sin(psi), np.cos(psi)], axis=1)
    right = np.stack([fwd[:, 1], -fwd[:, 0]], axis=1)
    segs: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    owner: list[np.ndarray] = []
    every = np.ones(len(keys), bool)

    def add(a_xy: np.ndarray, b_xy: np.ndarray, rgba: Sequence[float],
            which: np.ndarray = every) -> None:
        zz = z[which]
        segs.append(np.stack([np.c_[a_xy, zz], np.c_[b_xy, zz]], axis=1))
        cols.append(np.broadcast_to(np.asarray(rgba, float), (len(zz), 2, 4)))
        owner.append(np.flatnonzero(which))

    # Each part is a chain of segments, so the renderer welds it into one polyline.
    ring = np.linspace(0, 2 * math.pi, 25)
    ring[-1] = 0.0  # the ring closes exactly on its first point
    ring_xy = np.stack([np.cos(ring), np.sin(ring)], axis=1)
    for j in range(24):
        add(p + ring_radius * ring_xy[j], p + ring_radius * ring_xy[j + 1], color)
    tip = p + fwd * arrow
    add(p + fwd * ring_radius, tip, color)
    add(tip, tip - fwd * 0.6 + right * 0.35, color)
    add(tip, tip - fwd * 0.6 - right * 0.35, color)
    h_in, h_out = handle_points(keys)
    d = 0.28
    diamond = np.array([(d, 0), (0, d), (-d, 0), (0, -d), (d, 0)], float)
    for h in (h_in, h_out):
        moved = np.linalg.norm(h - p, axis=1) > 1e-6
        if not moved.any():
            continue
        add(p[moved], h[moved], HANDLE_COLOR, moved)
        for j in range(4):
            add(h[moved] + diamond[j], h[moved] + diamond[j + 1], HANDLE_COLOR, moved)
    # Key after key (the parts were built for all keys at once).
    order = np.argsort(np.concatenate(owner), kind="stable")
    return np.concatenate(segs)[order], np.concatenate(cols)[order]


def merge(parts: Sequence[Segments]) -> Segments:
    parts = [p for p in parts if len(p[0])]
    if not parts:
        return np.zeros((0, 2, 3)), np.zeros((0, 2, 4))
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


# -- GPU-ready overlay lines: welding, simplification, chunks ----------------------------


@dataclass(frozen=True)
class Polylines:
    """Segments welded into polylines: vertices in order, one polyline after another."""

    xyz: np.ndarray  # (N, 3)
    rgba: np.ndarray  # (N, 4)
    tangent: np.ndarray  # (N, 3) unit tangent at a joint, zero at an end (drawn with a cap)
    strip: np.ndarray  # (N,) polyline index of each vertex
    first: np.ndarray  # (M,) index of each polyline's first vertex


def weld(points: np.ndarray, colors: np.ndarray) -> Polylines:
    """Chain segments that continue one another (same end position and colour, a turn of at
    most 60 degrees) into polylines; zero-length segments are dropped. A chain that ends on
    its own start is closed (its first and last vertex share the joint tangent)."""
    pts = np.asarray(points, float).reshape(-1, 2, 3)
    cols = np.asarray(colors, float)
    cols = np.repeat(cols[:, None], 2, axis=1) if cols.ndim == 2 else cols.reshape(-1, 2, 4)
    length = np.linalg.norm(pts[:, 1] - pts[:, 0], axis=1)
    keep = length > 0
    pts, cols, length = pts[keep], cols[keep], length[keep]
    n_seg = len(pts)
    u = (pts[:, 1] - pts[:, 0]) / np.maximum(length, 1e-300)[:, None]
    cont = np.zeros(n_seg, bool)
    cont[1:] = (np.all(pts[1:, 0] == pts[:-1, 1], axis=1)
                & np.all(cols[1:, 0] == cols[:-1, 1], axis=1)
                & (np.sum(u[1:] * u[:-1], axis=1) >= JOIN_COS))
    starts = ~cont
    a_at = np.cumsum(1 + starts) - 2  # vertex of each segment's start
    b_at = a_at + 1
    n = n_seg + int(starts.sum())
    xyz, rgba, tangent = np.zeros((n, 3)), np.zeros((n, 4)), np.zeros((n, 3))
    xyz[a_at], rgba[a_at] = pts[:, 0], cols[:, 0]
    xyz[b_at], rgba[b_at] = pts[:, 1], cols[:, 1]
    seg_strip = np.cumsum(starts) - 1
    strip = np.zeros(n, np.int64)
    strip[a_at], strip[b_at] = seg_strip, seg_strip
    first_seg = np.flatnonzero(starts)
    last_seg = np.r_[first_seg[1:] - 1, n_seg - 1].astype(np.int64)[:len(first_seg)]

    def bisector(i: np.ndarray, j: np.ndarray) -> np.ndarray:
        t = u[i] + u[j]
        return t / np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-300)

    joint = np.flatnonzero(cont[1:])  # segment i is continued by i + 1
    tangent[b_at[joint]] = bisector(joint, joint + 1)
    f, g = first_seg, last_seg
    closed = ((g - f >= 2) & np.all(pts[g, 1] == pts[f, 0], axis=1)
              & np.all(cols[g, 1] == cols[f, 0], axis=1)
              & (np.sum(u[g] * u[f], axis=1) >= JOIN_COS))
    f, g = f[closed], g[closed]
    tangent[a_at[f]] = tangent[b_at[g]] = bisector(g, f)
    return Polylines(xyz, rgba, tangent, strip, a_at[first_seg])


def rdp_importance(xyz: np.ndarray, strip: np.ndarray, forced: np.ndarray,
                   min_tolerance: float) -> np.ndarray:
    """(N,) per vertex the largest tolerance at which Ramer-Douglas-Peucker keeps it.

    Polylines are consecutive runs of equal ``strip``; ``forced`` vertices (each run's
    first and last among them) are kept at every tolerance (``inf``). Keeping the vertices
    with importance above ``tol`` is exactly RDP at ``tol`` (distances to the chord
    *segment*, so a path that doubles back is not cut short); vertices that only matter
    below ``min_tolerance`` get 0. All polylines are split breadth first, in NumPy.
    """
    xyz = np.asarray(xyz, float)
    imp = np.where(forced, np.inf, 0.0)
    fixed = np.flatnonzero(forced)
    same = strip[fixed[:-1]] == strip[fixed[1:]]
    lo, hi = fixed[:-1][same], fixed[1:][same]
    cap = np.full(len(lo), np.inf)
    while len(lo):
        gap = hi - lo - 1
        inner = gap > 0
        lo, hi, cap, gap = lo[inner], hi[inner], cap[inner], gap[inner]
        if not len(lo):
            break
        owner = np.repeat(np.arange(len(lo)), gap)
        begin = np.cumsum(gap) - gap
        idx = np.arange(int(gap.sum())) - begin[owner] + lo[owner] + 1
        a, b, q = xyz[lo][owner], xyz[hi][owner], xyz[idx]
        ab = b - a
        t = np.clip(np.sum((q - a) * ab, axis=1) / np.maximum(np.sum(ab * ab, axis=1), 1e-300),
                    0.0, 1.0)
        dist = np.linalg.norm(q - (a + t[:, None] * ab), axis=1)
        worst = np.maximum.reduceat(dist, begin)
        at_worst = np.flatnonzero(dist == worst[owner])
        _, first = np.unique(owner[at_worst], return_index=True)
        split_at = idx[at_worst[first]]
        split = worst > min_tolerance
        mid = split_at[split]
        value = np.minimum(worst[split], cap[split])
        imp[mid] = value
        lo = np.concatenate([lo[split], mid])
        hi = np.concatenate([mid, hi[split]])
        cap = np.concatenate([value, value])
    return imp


def simplify(xyz: np.ndarray, tolerance: float, keep: np.ndarray | None = None) -> np.ndarray:
    """Indices of the vertices of one polyline that RDP keeps at ``tolerance`` (metres),
    its ends and every ``keep`` vertex (e.g. where the limit state changes) included."""
    xyz = np.asarray(xyz, float)
    forced = np.zeros(len(xyz), bool) if keep is None else np.array(keep, bool)
    if len(xyz):
        forced[[0, -1]] = True
    imp = rdp_importance(xyz, np.zeros(len(xyz), np.int64), forced, tolerance)
    return np.flatnonzero(imp > tolerance)


@dataclass(frozen=True)
class LineLevels:
    """One overlay layer as the GPU keeps it: vertices once, segments of every level."""

    vertices: np.ndarray  # (N, VERTEX_FLOATS) f4: position, RGBA, joint tangent
    pairs: np.ndarray  # (E, 2) u4 vertex indices of each segment of each level
    entry_chunk: np.ndarray  # (E,) chunk of each segment
    entry_level: np.ndarray  # (E,) level of each segment
    centre: np.ndarray  # (C, 3) bounding sphere of each chunk
    radius: np.ndarray  # (C,)
    errors: np.ndarray  # (L,) world-space error of each level, metres
    source_segments: int  # segments handed in

    @property
    def chunks(self) -> int:
        return len(self.radius)

    def indices(self, visible: np.ndarray, level_of: np.ndarray) -> np.ndarray:
        """(2M,) u4 segment indices of the visible chunks, each at its level, in the order
        the segments were handed in (so overlapping translucent lines blend the same way
        whatever the levels)."""
        mask = visible[self.entry_chunk] & (level_of[self.entry_chunk] == self.entry_level)
        return self.pairs[mask].reshape(-1)


def line_levels(points: np.ndarray, colors: np.ndarray,
                errors: Sequence[float] = LEVEL_ERRORS, chunk: int = CHUNK) -> LineLevels:
    """Weld segments into polylines, simplify each at every level of ``errors`` (every
    colour change, chunk boundary and polyline end kept) and cut them into chunks."""
    errs = np.asarray(errors, float)
    lines = weld(points, colors)
    n = len(lines.xyz)
    vertices = np.zeros((n, VERTEX_FLOATS), "f4")
    vertices[:, :3], vertices[:, 3:7], vertices[:, 7:] = lines.xyz, lines.rgba, lines.tangent
    empty = np.zeros(0, np.int64)
    if n == 0:
        return LineLevels(vertices, np.zeros((0, 2), "u4"), empty, empty, np.zeros((0, 3)),
                          np.zeros(0), errs, len(np.asarray(points).reshape(-1, 2, 3)))
    strip = lines.strip
    local = np.arange(n) - lines.first[strip]
    boundary = local % chunk == 0
    last = np.r_[strip[1:] != strip[:-1], True]
    colour_change = np.zeros(n, bool)
    step = np.any(lines.rgba[1:] != lines.rgba[:-1], axis=1) & (strip[1:] == strip[:-1])
    colour_change[1:] |= step
    colour_change[:-1] |= step
    forced = boundary | last | colour_change
    imp = rdp_importance(lines.xyz, strip, forced, float(errs[0]))
    chunk_of = np.cumsum(boundary) - 1
    # Chunk bounds: its vertices and the first vertex of the next chunk of its polyline.
    begin = np.flatnonzero(boundary)
    lo = np.minimum.reduceat(lines.xyz, begin, axis=0)
    hi = np.maximum.reduceat(lines.xyz, begin, axis=0)
    nxt = begin[1:]
    joined = np.flatnonzero(strip[nxt] == strip[nxt - 1])
    lo[joined] = np.minimum(lo[joined], lines.xyz[nxt[joined]])
    hi[joined] = np.maximum(hi[joined], lines.xyz[nxt[joined]])
    pairs, levels = [], []
    for level, err in enumerate(errs):
        kept = np.flatnonzero(imp > err)
        ok = strip[kept[:-1]] == strip[kept[1:]]
        pairs.append(np.stack([kept[:-1][ok], kept[1:][ok]], axis=1))
        levels.append(np.full(int(ok.sum()), level))
    pair = np.concatenate(pairs)
    level_arr = np.concatenate(levels)
    order = np.lexsort((level_arr, pair[:, 0]))
    pair, level_arr = pair[order], level_arr[order]
    return LineLevels(vertices, pair.astype("u4"), chunk_of[pair[:, 0]], level_arr,
                      (lo + hi) / 2, np.linalg.norm(hi - lo, axis=1) / 2, errs,
                      len(np.asarray(points).reshape(-1, 2, 3)))


def polyline_levels(xyz: np.ndarray, rgba: Sequence[float]) -> LineLevels:
    """One short polyline of one colour as a single chunk at a single level: no welding
    or simplification, for a line that changes every frame (the live trail's newest
    stretch). Repeated points are dropped; a turn sharper than 60 degrees is capped on
    both sides, as :func:`weld` would end the polyline there."""
    pts = np.asarray(xyz, float).reshape(-1, 3)
    if len(pts):
        pts = pts[np.r_[True, np.any(pts[1:] != pts[:-1], axis=1)]]
    n = len(pts)
    errs = np.asarray(LEVEL_ERRORS[:1], float)
    if n < 2:
        return LineLevels(np.zeros((0, VERTEX_FLOATS), "f4"), np.zeros((0, 2), "u4"),
                          np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3)),
                          np.zeros(0), errs, 0)
    d = pts[1:] - pts[:-1]
    u = d / np.linalg.norm(d, axis=1, keepdims=True)
    tangent = np.zeros((n, 3))
    mid = u[1:] + u[:-1]
    smooth = np.sum(u[1:] * u[:-1], axis=1) >= JOIN_COS
    tangent[1:-1] = np.where(smooth[:, None], mid / np.maximum(
        np.linalg.norm(mid, axis=1, keepdims=True), 1e-300), 0.0)
    vertices = np.zeros((n, VERTEX_FLOATS), "f4")
    vertices[:, :3], vertices[:, 3:7], vertices[:, 7:] = pts, rgba, tangent
    pairs = np.stack([np.arange(n - 1), np.arange(1, n)], axis=1).astype("u4")
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    zeros = np.zeros(n - 1, np.int64)
    return LineLevels(vertices, pairs, zeros, zeros, ((lo + hi) / 2)[None],
                      np.array([np.linalg.norm(hi - lo) / 2]), errs, n - 1)
