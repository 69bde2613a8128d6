"""Terrain: a triangle surface answering batched ray, height and wheel-contact queries.

Rays go through Embree (embreex) directly, one ``run`` call for a whole batch; trimesh is
used only to load and clean meshes. A terrain built from a :class:`HeightField` keeps the
grid too, and answers heights and wheel contacts from it without Embree, on the very same
triangles. Coordinates are world metres, Z up; Embree holds float32 vertices relative to
the terrain's centre so precision does not depend on where the terrain sits.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from realtime.errors import FileFormatError
from realtime.terrain.heightfield import HeightField

METHODS = ("auto", "mesh", "grid")
_MARK_LIMIT = int(np.iinfo(np.int32).max)  # walk marks are int32 stamps
# Columns of Terrain.triangles (M, TRIANGLE_COLUMNS): x, y, z of each corner, then slopes
TRI_SLOPE_X, TRI_SLOPE_Y = 9, 10
TRIANGLE_COLUMNS = 11
CHUNK = 1 << 18  # triangles checked at once


@dataclass(frozen=True)
class RayHits:
    """First hits of N rays: distance ``t`` (inf on a miss), triangle ``prim`` (-1 on a
    miss) and the unit geometric normal (zero on a miss), facing the ray's origin."""

    t: np.ndarray  # (N,)
    prim: np.ndarray  # (N,) int64
    normal: np.ndarray  # (N, 3)

    @property
    def hit(self) -> np.ndarray:
        return self.prim >= 0


class Terrain:
    """A driveable surface: ``vertices`` (N, 3) and ``faces`` (M, 3), optionally a grid."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, *,
                 heightfield: HeightField | None = None, source: str | Path | None = None,
                 trusted: bool = False):
        self.source = None if source is None else Path(source)
        if trusted:  # built here from a checked grid: finite, no degenerate triangle
            self.vertices, self.faces = vertices, faces
        else:
            self.vertices, self.faces = check_mesh(self.source, vertices, faces)
        self.heightfield = heightfield
        self.bounds = np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])
        self._offset = self.bounds.mean(axis=0)
        self._down = np.zeros((0, 3), dtype=np.float32)
        self._down_length = np.zeros(0, dtype=np.float32)
        self._walk_mark = 0

    @classmethod
    def from_heightfield(cls, field: HeightField, source: str | Path | None = None) -> Terrain:
        vertices, faces = field.mesh_arrays()
        return cls(vertices, faces, heightfield=field, source=source, trusted=True)

    def __repr__(self) -> str:
        kind = "heightfield" if self.heightfield is not None else "mesh"
        name = self.source.name if self.source else "in memory"
        return f"Terrain({name}, {kind}, {self.triangle_count} triangles)"

    @property
    def triangle_count(self) -> int:
        return len(self.faces)

    @property
    def is_heightfield(self) -> bool:
        return self.heightfield is not None

    @cached_property
    def triangles(self) -> np.ndarray:
        """(M, TRIANGLE_COLUMNS) float64 for the contact kernels: each triangle's three
        vertices, then its plane's slopes dz/dx and dz/dy (``TRI_SLOPE_X, TRI_SLOPE_Y``; NaN
        for a wall, seen edge-on from above)."""
        corners = self.vertices[self.faces]  # (M, 3, 3)
        e1 = corners[:, 1] - corners[:, 0]
        e2 = corners[:, 2] - corners[:, 0]
        det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        wall = np.abs(det) < 1e-12
        safe = np.where(wall, 1.0, det)
        slope_x = np.where(wall, np.nan, (e1[:, 2] * e2[:, 1] - e2[:, 2] * e1[:, 1]) / safe)
        slope_y = np.where(wall, np.nan, (e1[:, 0] * e2[:, 2] - e2[:, 0] * e1[:, 2]) / safe)
        return np.ascontiguousarray(np.column_stack([corners.reshape(-1, 9), slope_x, slope_y]))

    @property
    def neighbours(self) -> tuple[np.ndarray, np.ndarray]:
        """Triangles sharing an edge, as CSR arrays ``(ptr (M+1,), index)``."""
        ptr, index, _ = self.adjacency
        return ptr, index

    @cached_property
    def adjacency(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:attr:`neighbours` plus, per entry, which edge of the triangle they share
        (0: vertices 0-1, 1: 1-2, 2: 2-0), as ``(ptr, index, edge)``."""
        edges = np.sort(self.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        owner = np.repeat(np.arange(len(self.faces)), 3)
        slot = np.tile(np.arange(3), len(self.faces))
        key = edges[:, 0] * (len(self.vertices) + 1) + edges[:, 1]
        order = np.argsort(key, kind="stable")
        key, owner, slot = key[order], owner[order], slot[order]
        # Pair every triangle with every other one on the same edge (non-manifold too).
        starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
        counts = np.diff(np.r_[starts, len(key)])
        pairs = []
        for size in np.unique(counts[counts > 1]):
            group = starts[counts == size][:, None] + np.arange(size)
            tri, side = owner[group], slot[group]
            a, b = np.meshgrid(np.arange(size), np.arange(size), indexing="ij")
            keep = a != b
            pairs.append(np.stack([tri[:, a[keep]].ravel(), tri[:, b[keep]].ravel(),
                                   side[:, a[keep]].ravel()], axis=1))
        pairs = np.concatenate(pairs) if pairs else np.zeros((0, 3), dtype=np.int64)
        pairs = pairs[np.argsort(pairs[:, 0], kind="stable")]
        # 32-bit ids and 8-bit edge slots: half the memory the contact walk pulls through.
        ptr = np.zeros(len(self.faces) + 1, dtype=np.int64)
        np.cumsum(np.bincount(pairs[:, 0], minlength=len(self.faces)), out=ptr[1:])
        return (ptr.astype(np.int32), np.ascontiguousarray(pairs[:, 1], dtype=np.int32),
                np.ascontiguousarray(pairs[:, 2], dtype=np.int8))

    @cached_property
    def edge_neighbours(self) -> np.ndarray:
        """(M, 3) int32: the triangle across each edge (0: vertices 0-1, 1: 1-2, 2: 2-0), -1
        where there is none and -2 where more than two triangles share the edge (those are
        in :attr:`adjacency`)."""
        ptr, index, edge = self.adjacency
        out = np.full((len(self.faces), 3), -1, dtype=np.int32)
        owner = np.repeat(np.arange(len(self.faces)), np.diff(ptr))
        slot = owner * 3 + edge
        count = np.bincount(slot, minlength=3 * len(self.faces)).reshape(-1, 3)
        out.reshape(-1)[slot] = index
        out[count > 1] = -2
        return out

    def walk_scratch(self, walks: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """Scratch for up to ``walks`` mesh walks: ``stamp``, ``stack`` and ``reached`` (M,)
        int32 and the last used mark (a walk stamps the triangles it visits with a mark
        above it; the stamps start again from zero before the marks would overflow)."""
        if walks >= _MARK_LIMIT:
            raise ValueError(f"{walks} contact walks in one call; at most {_MARK_LIMIT - 1}")
        stamp, stack, reached = self._walk_scratch
        if self._walk_mark + walks + 1 >= _MARK_LIMIT:
            stamp[:] = 0
            self._walk_mark = 0
        mark = self._walk_mark
        self._walk_mark += walks
        return stamp, stack, reached, mark

    @cached_property
    def _walk_scratch(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        m = len(self.faces)
        return np.zeros(m, dtype=np.int32), np.empty(m, dtype=np.int32), \
            np.empty(m, dtype=np.int32)

    @cached_property
    def _scene(self):
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        scene = rtcore_scene.EmbreeScene()
        local = (self.vertices - self._offset).astype(np.float32)
        TriangleMesh(scene, local, self.faces.astype(np.int32))
        return scene

    # Queries ---------------------------------------------------------------------------

    def cast(self, origins: np.ndarray, directions: np.ndarray,
             tfar: float | np.ndarray | None = None) -> RayHits:
        """First hit of every ray, in one Embree call. origins, directions (N, 3)."""
        origins = np.asarray(origins, dtype=float).reshape(-1, 3)
        directions = np.asarray(directions, dtype=float).reshape(-1, 3)
        n = len(origins)
        if n == 0:
            return RayHits(np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros((0, 3)))
        local = np.ascontiguousarray(origins - self._offset, dtype=np.float32)
        dirs = np.ascontiguousarray(directions, dtype=np.float32)
        dists = None
        if tfar is not None:
            dists = np.ascontiguousarray(np.broadcast_to(tfar, (n,)), dtype=np.float32)
        out = self._run(local, dirs, dists, True)
        prim = out["primID"].astype(np.int64)
        hit = prim >= 0
        t = np.where(hit, out["tfar"].astype(float), np.inf)
        normal = out["Ng"].astype(float)
        length = np.linalg.norm(normal, axis=1, keepdims=True)
        normal = np.where(hit[:, None], normal / np.where(length > 0, length, 1.0), 0.0)
        facing = np.sum(normal * directions, axis=1) > 0
        normal[facing] *= -1.0
        return RayHits(t, np.where(hit, prim, -1), normal)

    def cast_down(self, x: np.ndarray, y: np.ndarray) -> RayHits:
        """Vertical rays from above the terrain's top at world (x, y) (flattened)."""
        x = np.asarray(x, dtype=float).ravel()
        y = np.asarray(y, dtype=float).ravel()
        top = self.bounds[1, 2] + 1.0
        origins = np.stack([x, y, np.full_like(x, top)], axis=1)
        directions = np.zeros_like(origins)
        directions[:, 2] = -1.0
        return self.cast(origins, directions, tfar=top - self.bounds[0, 2] + 1.0)

    @property
    def scene_offset(self) -> np.ndarray:
        """World position of the origin of Embree's frame (the bounds' centre, so that
        float32 keeps sub-millimetre precision far from the world origin)."""
        return self._offset

    def cast_down_ids(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Only the triangle (-1 on a miss) under each world (x, y) (flattened), as int64:
        :meth:`cast_down` without distances and normals, the cheapest Embree query."""
        x = np.asarray(x, dtype=float).ravel()
        y = np.asarray(y, dtype=float).ravel()
        local = np.empty((len(x), 3), dtype=np.float32)
        local[:, 0] = x - self._offset[0]
        local[:, 1] = y - self._offset[1]
        return self.cast_down_ids_local(local).astype(np.int64)

    def cast_down_ids_local(self, local: np.ndarray) -> np.ndarray:
        """:meth:`cast_down_ids` for points already in Embree's frame: ``local`` (N, 3)
        float32 holds x, y relative to :attr:`scene_offset` (its z is overwritten with the
        rays' start above the terrain). Returns int32 triangle ids, -1 on a miss."""
        n = len(local)
        if n == 0:
            return np.zeros(0, dtype=np.int32)
        local[:, 2] = self.bounds[1, 2] + 1.0 - self._offset[2]
        dirs, dists = self._down_rays(n)
        return self._run(local, dirs, dists, False)  # Embree's miss id is -1 as int32

    def _down_rays(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Directions (straight down) and lengths (through the whole terrain) for ``n``
        rays: views of buffers kept between calls, grown when a call needs more."""
        if len(self._down) < n:
            dirs = np.zeros((max(n, 2 * len(self._down)), 3), dtype=np.float32)
            dirs[:, 2] = -1.0
            self._down = dirs
            self._down_length = np.full(len(dirs), self.bounds[1, 2] - self.bounds[0, 2] + 2.0,
                                        dtype=np.float32)
        return self._down[:n], self._down_length[:n]

    def cast_down_heights(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Only the terrain height (``-inf`` on a miss) under each world (x, y) (flattened):
        :meth:`cast_down` without triangle ids and normals."""
        x = np.asarray(x, dtype=float).ravel()
        y = np.asarray(y, dtype=float).ravel()
        n = len(x)
        if n == 0:
            return np.zeros(0)
        top = self.bounds[1, 2] + 1.0
        local = np.empty((n, 3), dtype=np.float32)
        local[:, 0] = x - self._offset[0]
        local[:, 1] = y - self._offset[1]
        local[:, 2] = top - self._offset[2]
        dirs = np.zeros((n, 3), dtype=np.float32)
        dirs[:, 2] = -1.0
        dists = np.full(n, top - self.bounds[0, 2] + 1.0, dtype=np.float32)
        out = self._run(local, dirs, dists, True)
        return np.where(out["primID"] >= 0, top - out["tfar"].astype(float), -np.inf)

    def _run(self, origins: np.ndarray, directions: np.ndarray, dists: np.ndarray | None,
             output: bool):
        """The one place rays reach Embree: float32 (N, 3) arrays in the scene's frame.
        ``output``: the full hit record (a dict), else only the triangle ids."""
        if output:
            return self._scene.run(origins, directions, dists=dists, output=1)
        return self._scene.run(origins, directions, dists=dists)

    def sample(self, x: np.ndarray, y: np.ndarray, method: str = "auto"
               ) -> tuple[np.ndarray, np.ndarray]:
        """Heights of the top surface at world (x, y) and a mask of points with terrain.

        ``method``: "grid" (heightfields only), "mesh" (Embree) or "auto" (grid when
        there is one). Heights are 0 where the mask is False.
        """
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        if self._use_grid(method):
            return self.heightfield.height(x, y)
        hits = self.cast_down(x, y)
        top = self.bounds[1, 2] + 1.0
        h = np.where(hits.hit, top - np.where(hits.hit, hits.t, 0.0), 0.0)
        return h.reshape(x.shape), hits.hit.reshape(x.shape)

    def height(self, x: np.ndarray, y: np.ndarray, default: float = np.nan,
               method: str = "auto") -> np.ndarray:
        """Heights at world (x, y); ``default`` where there is no terrain."""
        h, hit = self.sample(x, y, method)
        return np.where(hit, h, default)

    def edge_height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Height of the ground the world continues as beyond the terrain's edge: a plane
        at the edge height, i.e. the terrain's height at the nearest point of its extent
        (x, y clamped into it). Inside the terrain it is the terrain's height. A mesh
        terrain with no surface at the clamped point takes its nearest vertex's height."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        if self.heightfield is not None:
            x0, y0, x1, y1 = self.heightfield.extent
        else:
            (x0, y0), (x1, y1) = self.bounds[0, :2], self.bounds[1, :2]
        cx, cy = np.clip(x, x0, x1), np.clip(y, y0, y1)
        h, hit = self.sample(cx, cy)
        if not hit.all():
            miss = ~hit
            xy = self.vertices[:, :2]
            step = max(1, len(xy) // 20000)  # a thinned set of vertices is near enough
            pts = np.stack([cx[miss], cy[miss]], axis=-1)
            near = np.argmin(((pts[:, None, :] - xy[None, ::step]) ** 2).sum(-1), axis=1)
            h = h.copy()
            h[miss] = self.vertices[::step][near, 2]
        return h

    def _use_grid(self, method: str) -> bool:
        if method not in METHODS:
            raise ValueError(f"unknown terrain method {method!r}; expected one of {METHODS}")
        if method == "grid" and self.heightfield is None:
            raise ValueError("method 'grid' needs a heightfield terrain; this one is a mesh")
        return self.heightfield is not None and method != "mesh"


def check_mesh(path: Path | None, vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    """Validate and clean triangle arrays; errors name the file and the problem."""
    vertices = np.asarray(vertices, dtype=float)
    faces = np.asarray(faces)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise FileFormatError(path, None, f"expected (N, 3) vertices and (M, 3) triangles, got "
                              f"{vertices.shape} and {faces.shape}")
    if len(faces) == 0 or len(vertices) == 0:
        raise FileFormatError(path, None, "holds no triangles (a terrain needs a surface mesh)")
    if not np.all(np.isfinite(vertices)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(vertices), axis=1))[0])
        raise FileFormatError(path, f"vertices[{bad}]", f"non-finite coordinate "
                              f"{vertices[bad].tolist()}; every vertex must be finite")
    integer = np.issubdtype(faces.dtype, np.integer)
    if not integer or faces.min() < 0 or faces.max() >= len(vertices):
        raise FileFormatError(path, "faces", f"triangle indices must lie in 0..{len(vertices) - 1}")
    faces = faces.astype(np.int64, copy=False)
    extent = float(np.ptp(vertices, axis=0).max())
    keep = np.empty(len(faces), dtype=bool)
    for start in range(0, len(faces), CHUNK):  # in chunks: memory stays a few times the mesh
        tri = vertices[faces[start:start + CHUNK]]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                                    axis=1)
        keep[start:start + CHUNK] = area > (1e-9 * max(extent, 1e-9)) ** 2
    if not np.any(keep):
        raise FileFormatError(path, None, "all triangles have zero area (nothing to drive on)")
    faces = faces if keep.all() else faces[keep]
    return np.ascontiguousarray(vertices), np.ascontiguousarray(faces)
