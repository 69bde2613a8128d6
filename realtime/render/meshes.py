"""GPU meshes: trimesh -> vertex buffers, instanced parts, chunked terrain, line batches.

Each class follows load / draw / release: it owns its buffers and vertex arrays and
frees them in ``release()``. Instance data is one row per instance: a mat4 (column
major) and an RGBA tint, written in one buffer write per frame.
"""

from __future__ import annotations

import hashlib
import math

import moderngl
import numpy as np
import trimesh

from realtime.render.culling import boxes_visible, pixels_per_metre, select_levels
from realtime.render.terrain_chunks import (
    chunk_heightfield,
    chunk_mesh,
    skirt_ranges,
    upward_normals,
)

CREASE_DEG = 35.0
INSTANCE_FLOATS = 20  # mat4 + vec4 tint
# Terrain level of detail: the most a coarser level may move the surface, and how large
# its grid cells may look, on screen (pixels); the second keeps shading detail near by.
HEIGHT_TOLERANCE_PX = 0.5
CELL_MAX_PX = 12.0


def mesh_arrays(mesh: trimesh.Trimesh, default_color: tuple[float, float, float],
                paint: bool = False) -> np.ndarray:
    """Interleaved (3 * faces, 10) float32 rows: position, normal, colour (0..1), paint.

    Corners are split per face; a corner keeps the smooth vertex normal unless it bends
    more than ``CREASE_DEG`` from the face normal, so boxes stay crisp and tyres smooth.
    With ``paint``, faces of the colour covering the most area (the body paint) get
    paint = 1, so the vehicle's scene colour replaces it while glass and lights stay.
    """
    faces = np.asarray(mesh.faces)
    verts = np.asarray(mesh.vertices, dtype=float)
    if len(faces) == 0:
        return np.zeros((0, 10), dtype="f4")
    face_n = np.asarray(mesh.face_normals, dtype=float)
    vert_n = np.asarray(mesh.vertex_normals, dtype=float)[faces]  # (M, 3, 3)
    smooth = np.einsum("mcj,mj->mc", vert_n, face_n) > math.cos(math.radians(CREASE_DEG))
    normals = np.where(smooth[..., None], vert_n, face_n[:, None, :])
    colors = _corner_colors(mesh, faces, default_color)
    out = np.empty((len(faces) * 3, 10), dtype="f4")
    out[:, 0:3] = verts[faces].reshape(-1, 3)
    out[:, 3:6] = normals.reshape(-1, 3)
    out[:, 6:9] = colors.reshape(-1, 3)
    out[:, 9] = 0.0
    if paint:
        face_rgb = np.round(colors[:, 0] * 255).astype(np.int64) @ np.array([65536, 256, 1])
        unique, inverse = np.unique(face_rgb, return_inverse=True)
        area = np.bincount(inverse, weights=np.asarray(mesh.area_faces), minlength=len(unique))
        out[:, 9] = np.repeat((inverse == np.argmax(area)).astype("f4"), 3)
    return out


def _corner_colors(mesh: trimesh.Trimesh, faces: np.ndarray,
                   default_color: tuple[float, float, float]) -> np.ndarray:
    visual = mesh.visual
    kind = getattr(visual, "kind", None)
    try:
        if kind == "face":
            return np.repeat(np.asarray(visual.face_colors)[:, None, :3] / 255.0, 3, axis=1)
        if kind == "vertex":
            return np.asarray(visual.vertex_colors)[faces][..., :3] / 255.0
        if kind == "texture":
            material = getattr(visual, "material", None)
            base = getattr(material, "baseColorFactor", None)
            if base is None:
                base = getattr(material, "main_color", None)
            if base is not None:
                rgb = np.asarray(base, dtype=float)[:3]
                rgb = rgb / 255.0 if rgb.max() > 1.0 else rgb
                return np.broadcast_to(rgb, faces.shape + (3,)).copy()
    except (AttributeError, IndexError, ValueError):
        pass
    return np.broadcast_to(np.asarray(default_color, float), faces.shape + (3,)).copy()


def mesh_key(mesh: trimesh.Trimesh) -> str:
    """Content hash, so identical meshes (e.g. four equal wheels) share one instanced draw."""
    h = hashlib.blake2b(digest_size=16)
    h.update(np.ascontiguousarray(mesh.vertices, dtype="f4").tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype="i4").tobytes())
    kind = getattr(mesh.visual, "kind", None)
    if kind in ("face", "vertex"):
        colors = mesh.visual.face_colors if kind == "face" else mesh.visual.vertex_colors
        h.update(np.ascontiguousarray(colors).tobytes())
    return h.hexdigest()


class InstancedMesh:
    """One mesh drawn many times: per-instance world matrix and tint.

    It keeps two instance buffers, one per pass, because the camera and the sun cull
    different instances: ``set_instances(rows)`` feeds the colour pass and
    ``set_instances(rows, shadow=True)`` the shadow pass. A write that repeats what the
    buffer already holds (a paused frame) is skipped.
    """

    def __init__(self, ctx: moderngl.Context, rows: np.ndarray, color_program: moderngl.Program,
                 depth_program: moderngl.Program) -> None:
        self.ctx = ctx
        # Merge identical corners back into shared vertices: far fewer vertex-shader runs
        # (it matters on software rasterisers) while creases keep their split normals.
        unique, inverse = np.unique(np.ascontiguousarray(rows, dtype="f4"), axis=0,
                                    return_inverse=True)
        self.vertex_count = len(rows)
        self.triangle_count = len(rows) // 3
        self.vbo = ctx.buffer(unique.tobytes())
        self.ibo = ctx.buffer(inverse.reshape(-1).astype("u4").tobytes())
        self.capacity = [16, 16]
        self.instances = ctx.buffer(reserve=16 * INSTANCE_FLOATS * 4, dynamic=True)
        self.shadow_instances = ctx.buffer(reserve=16 * INSTANCE_FLOATS * 4, dynamic=True)
        self.count = 0
        self.shadow_count = 0
        self._written: list[bytes | None] = [None, None]
        self._programs = (color_program, depth_program)
        self._build_vaos()

    def _build_vaos(self) -> None:
        color_program, depth_program = self._programs
        inst = (self.instances, "16f 4f/i", "in_model", "in_tint")
        self.color_vao = self.ctx.vertex_array(
            color_program,
            [(self.vbo, "3f 3f 3f 1f", "in_position", "in_normal", "in_color", "in_paint"), inst],
            self.ibo, index_element_size=4,
        )
        self.depth_vao = self.ctx.vertex_array(
            depth_program,
            [(self.vbo, "3f 28x", "in_position"), (self.shadow_instances, "16f 16x/i", "in_model")],
            self.ibo, index_element_size=4,
        )

    def rebind(self, color_program: moderngl.Program, depth_program: moderngl.Program) -> None:
        """Rebuild the vertex arrays after a shader hot reload."""
        self.color_vao.release()
        self.depth_vao.release()
        self._programs = (color_program, depth_program)
        self._build_vaos()

    def set_instances(self, data: np.ndarray, shadow: bool = False) -> None:
        """``data``: (K, 20) float32 rows (column-major mat4, then paint RGB and highlight)."""
        slot = int(shadow)
        buffer = self.shadow_instances if shadow else self.instances
        k = len(data)
        if k > self.capacity[slot]:
            while self.capacity[slot] < k:
                self.capacity[slot] *= 2
            buffer.orphan(self.capacity[slot] * INSTANCE_FLOATS * 4)
            self._written[slot] = None
        if k:
            raw = np.ascontiguousarray(data, dtype="f4").tobytes()
            if raw != self._written[slot]:
                buffer.write(raw)
                self._written[slot] = raw
        if shadow:
            self.shadow_count = k
        else:
            self.count = k

    def draw(self, depth_only: bool = False) -> int:
        """Draw the pass's instances; returns the number of triangles drawn."""
        count = self.shadow_count if depth_only else self.count
        if count == 0 or self.vertex_count == 0:
            return 0
        vao = self.depth_vao if depth_only else self.color_vao
        vao.render(moderngl.TRIANGLES, vertices=self.vertex_count, instances=count)
        return self.triangle_count * count

    def release(self) -> None:
        for obj in (self.color_vao, self.depth_vao, self.vbo, self.ibo, self.instances,
                    self.shadow_instances):
            obj.release()


def terrain_arrays(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 6) float32 position + area-weighted smooth normal rows, and (M, 3) uint32 faces."""
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces, dtype=np.int64)
    rows = np.concatenate([v, upward_normals(v, f)], axis=1).astype("f4")
    return rows, f.astype("u4")



def flat_ground(extent: float = 2000.0) -> tuple[np.ndarray, np.ndarray]:
    """A large square on the zero plane for scenes with flat terrain."""
    e = extent
    verts = np.array([[-e, -e, 0.0], [e, -e, 0.0], [e, e, 0.0], [-e, e, 0.0]])
    return verts, np.array([[0, 1, 2], [0, 2, 3]])


APRON_REACH_M = 3000.0  # how far the ground continues beyond a terrain's edge


def apron_rows(ring: list[np.ndarray], reach: float = APRON_REACH_M
               ) -> tuple[np.ndarray, np.ndarray]:
    """The ground beyond a terrain: from each edge point outwards, flat at its height.

    ``ring``: the terrain's outline as four sides (P, 3) in order bottom (y min, x rising),
    right (x max, y rising), top (y max, x falling), left (x min, y falling), each side
    ending where the next begins. Returns rows (N, 6) position + up normal and faces (M, 3):
    one strip per side pushed ``reach`` outwards (two triangles per edge segment, in order
    along the side), and a square at each corner (after its side's strip).
    """
    outward = [np.array([0.0, -1.0]), np.array([1.0, 0.0]), np.array([0.0, 1.0]),
               np.array([-1.0, 0.0])]
    points, faces = [], []
    count = 0
    for side, edge in enumerate(ring):
        inner = np.asarray(edge, float)
        outer = inner.copy()
        outer[:, :2] += outward[side] * reach
        k = len(inner)
        a, b = count + np.arange(k - 1), count + np.arange(1, k)
        oa, ob = a + k, b + k
        # Each segment's two triangles side by side, so a run of segments is one range.
        faces.append(np.stack([np.stack([a, oa, ob], 1), np.stack([a, ob, b], 1)], 1)
                     .reshape(-1, 3))
        points += [inner, outer]
        count += 2 * k
        # The corner where this side ends and the next begins.
        corner = inner[-1]
        nxt = outward[(side + 1) % 4]
        quad = np.array([corner, corner, corner, corner])
        quad[1, :2] += outward[side] * reach
        quad[2, :2] += (outward[side] + nxt) * reach
        quad[3, :2] += nxt * reach
        faces += [np.array([[count, count + 1, count + 2], [count, count + 2, count + 3]])]
        points.append(quad)
        count += 4
    pos = np.concatenate(points)
    rows = np.zeros((len(pos), 6), "f4")
    rows[:, :3], rows[:, 5] = pos, 1.0
    f = np.concatenate(faces)
    # Counter-clockwise seen from above, like the terrain.
    tri = pos[f]
    cross = (tri[:, 1, 0] - tri[:, 0, 0]) * (tri[:, 2, 1] - tri[:, 0, 1]) - \
        (tri[:, 1, 1] - tri[:, 0, 1]) * (tri[:, 2, 0] - tri[:, 0, 0])
    f[cross < 0] = f[cross < 0][:, ::-1]
    return rows, f.astype("u4")


def terrain_ring(terrain: object, samples: int = 64) -> list[np.ndarray]:
    """A terrain's outline as :func:`apron_rows` wants it: a heightfield's border vertices,
    or for a mesh its bounds' rectangle at ``Terrain.edge_height``."""
    field = getattr(terrain, "heightfield", None)
    if field is not None:
        ny, nx = np.shape(field.heights)
        grid = np.asarray(terrain.vertices, float).reshape(ny, nx, 3)
        return [grid[0, :], grid[:, -1], grid[-1, ::-1], grid[::-1, 0]]
    (x0, y0), (x1, y1) = terrain.bounds[0, :2], terrain.bounds[1, :2]
    t = np.linspace(0.0, 1.0, samples)
    sides = [(x0 + t * (x1 - x0), np.full_like(t, y0)), (np.full_like(t, x1), y0 + t * (y1 - y0)),
             (x1 - t * (x1 - x0), np.full_like(t, y1)), (np.full_like(t, x0), y1 - t * (y1 - y0))]
    return [np.stack([x, y, terrain.edge_height(x, y)], axis=1) for x, y in sides]


class TerrainMesh:
    """Chunked terrain (or the flat ground square) drawn with the terrain program.

    ``draw(planes, eye, ...)`` culls chunks against the camera frustum and draws each
    visible chunk at the coarsest level whose height error stays under
    ``HEIGHT_TOLERANCE_PX`` and whose grid cells stay under ``CELL_MAX_PX`` on screen;
    neighbouring chunks at the same level go out in one draw call.
    """

    def __init__(self, ctx: moderngl.Context, vertices: np.ndarray, faces: np.ndarray,
                 program: moderngl.Program, grid_shape: tuple[int, int] | None = None) -> None:
        if grid_shape is not None and grid_shape[0] * grid_shape[1] == len(vertices) \
                and min(grid_shape) >= 2:
            self.chunks = chunk_heightfield(vertices, grid_shape)
        else:
            rows, idx = terrain_arrays(vertices, faces)
            self.chunks = chunk_mesh(rows, idx)
        self.ctx = ctx
        self.vbo = ctx.buffer(self.chunks.rows.tobytes())
        self.ibo = ctx.buffer(self.chunks.indices.tobytes())
        self.index_count = self.chunks.indices.size
        self.bounds = (np.asarray(vertices).min(axis=0), np.asarray(vertices).max(axis=0))
        self._level_errors: dict[tuple[float, float], np.ndarray] = {}  # ``level_error``
        self.vao = self._vao(program)
        # Indices gathered per frame (``draw_indices``), per use: a buffer, the array last
        # written to it, and a vertex array on it for one program.
        self._gathered: dict[str, list] = {}
        self._skirts: tuple[np.ndarray, np.ndarray] | None = None  # ``skirt_indices``

    def _vao(self, program: moderngl.Program,
             ibo: moderngl.Buffer | None = None) -> moderngl.VertexArray:
        return self.ctx.vertex_array(
            program, [(self.vbo, "3f 3f", "in_position", "in_normal")], ibo or self.ibo,
            index_element_size=4,
        )

    def rebind(self, program: moderngl.Program) -> None:
        self.vao.release()
        self.vao = self._vao(program)

    def level_error(self, cell_px: float = CELL_MAX_PX,
                    height_px: float = HEIGHT_TOLERANCE_PX) -> np.ndarray:
        """(C, L) each chunk's error at each level in units of the on-screen tolerance: its
        height error over ``height_px``, its grid cell over ``cell_px``."""
        key = (float(cell_px), float(height_px))
        held = self._level_errors.get(key)
        if held is None:
            held = self._level_errors[key] = np.maximum(
                self.chunks.errors / height_px, self.chunks.spacing[None, :] / cell_px)
        return held

    def select(self, planes: np.ndarray | None = None, eye: np.ndarray | None = None,
               fov_deg: float = 50.0, height_px: int = 720, cell_px: float = CELL_MAX_PX,
               error_px: float = HEIGHT_TOLERANCE_PX) -> tuple[np.ndarray, np.ndarray]:
        """Visible chunk ids (V,) and their levels (V,) for a camera (all, finest, if None);
        ``cell_px``: the most a grid cell may span on screen, ``error_px`` the most a level
        may move the surface there."""
        chunks = self.chunks
        ids = np.arange(chunks.chunk_count)
        if planes is not None:
            ids = ids[boxes_visible(planes, chunks.lo[ids], chunks.hi[ids])]
        if eye is None or chunks.level_count == 1:
            return ids, np.zeros(len(ids), dtype=np.int64)
        nearest = np.clip(np.asarray(eye, float), chunks.lo[ids], chunks.hi[ids])
        distance = np.linalg.norm(nearest - np.asarray(eye, float), axis=1)
        ppm = pixels_per_metre(distance, fov_deg, height_px)
        return ids, select_levels(self.level_error(cell_px, error_px)[ids], ppm, 1.0)

    def ranges(self, ids: np.ndarray, levels: np.ndarray) -> list[tuple[int, int]]:
        """Index ranges (first, count) of the surfaces of chunks at levels, touching ranges
        merged (the skirts: ``skirt_indices``)."""
        first = self.chunks.first[ids, levels]
        count = self.chunks.count[ids, levels]
        order = np.argsort(first, kind="stable")
        merged: list[list[int]] = []
        for f, n in zip(first[order].tolist(), count[order].tolist(), strict=True):
            if merged and merged[-1][0] + merged[-1][1] == f:
                merged[-1][1] += n
            else:
                merged.append([f, n])
        return [(f, n) for f, n in merged]

    def skirt_indices(self, ids: np.ndarray, levels: np.ndarray) -> np.ndarray:
        """The indices (flat) of the skirts that chunks ``ids`` at ``levels`` need (those
        beside a neighbour drawn at another level, ``terrain_chunks.skirt_ranges``),
        gathered for one draw call (a few dozen short ranges cost a software rasteriser
        more in calls than in triangles). The same array while the choice holds, so
        ``draw_indices`` need not write it again."""
        first, count = skirt_ranges(self.chunks, ids, levels)
        held = self._skirts
        if held is not None and np.array_equal(held[0], first):
            return held[1]
        if len(first):
            index = np.repeat(first - np.cumsum(count) + count, count) + np.arange(count.sum())
            indices = self.chunks.indices[index]
        else:
            indices = np.zeros(0, np.uint32)
        self._skirts = (first, indices)
        return indices

    def cell_indices(self, ids: np.ndarray, levels: np.ndarray,
                     rects: np.ndarray) -> np.ndarray | None:
        """The triangles' indices (flat) of the cells that meet any of ``rects`` (R, 4: x0,
        y0, x1, y1), among chunks ``ids`` drawn at ``levels``: each cell once, at its chunk's
        level, so drawn again it covers exactly what its chunk drew there. None for a
        terrain that is not a grid."""
        grid = self.chunks.grid
        if grid is None:
            return None
        drawn = np.full(self.chunks.chunk_count, -1, np.int64)
        drawn[ids] = levels
        firsts = []
        for level in np.unique(levels).tolist():
            for rect in rects:
                first, chunk = grid.cells_in(level, rect)
                firsts.append(first[drawn[chunk] == level])
        if not firsts:
            return np.zeros(0, np.uint32)
        first = np.unique(np.concatenate(firsts))
        return self.chunks.indices[(first[:, None] + np.arange(6)).ravel()]

    def draw(self, planes: np.ndarray | None = None, eye: np.ndarray | None = None,
             fov_deg: float = 50.0, height_px: int = 720,
             vao: moderngl.VertexArray | None = None) -> tuple[int, int]:
        """Draw what the camera sees (through ``vao``, another program on this mesh's
        buffers, if given); returns (triangles drawn, draw calls)."""
        ids, levels = self.select(planes, eye, fov_deg, height_px)
        triangles, calls = self.draw_ranges(self.ranges(ids, levels), vao)
        more, more_calls = self.draw_indices(self.skirt_indices(ids, levels),
                                             (vao or self.vao).program, "skirts")
        return triangles + more, calls + more_calls

    def draw_ranges(self, ranges: list[tuple[int, int]],
                    vao: moderngl.VertexArray | None = None) -> tuple[int, int]:
        """Draw index ranges (first, count); returns (triangles drawn, draw calls)."""
        vao = vao or self.vao
        triangles = 0
        for first, count in ranges:
            vao.render(moderngl.TRIANGLES, vertices=count, first=first)
            triangles += count // 3
        return triangles, len(ranges)

    def draw_indices(self, indices: np.ndarray, program: moderngl.Program,
                     use: str = "patches") -> tuple[int, int]:
        """Draw triangles given by their indices (from ``cell_indices`` or
        ``skirt_indices``) with ``program``, through the buffer kept for ``use`` (written
        only when ``indices`` is another array than last time); returns (triangles drawn,
        draw calls)."""
        if not len(indices):
            return 0, 0
        held = self._gathered.get(use)
        if held is None:
            held = self._gathered[use] = [self.ctx.buffer(reserve=64 * 1024, dynamic=True),
                                          None, None]
        ibo = held[0]
        if held[1] is not indices:
            data = np.ascontiguousarray(indices, np.uint32).tobytes()
            if len(data) > ibo.size:
                ibo.orphan(max(len(data), 2 * ibo.size))
            ibo.write(data)
            held[1] = indices
        if held[2] is None or held[2][0] is not program:
            if held[2] is not None:
                held[2][1].release()
            held[2] = (program, self._vao(program, ibo))
        held[2][1].render(moderngl.TRIANGLES, vertices=len(indices))
        return len(indices) // 3, 1

    def release(self) -> None:
        for ibo, _, vao in self._gathered.values():
            if vao is not None:
                vao[1].release()
            ibo.release()
        self._gathered.clear()
        for obj in (self.vao, self.vbo, self.ibo):
            obj.release()

