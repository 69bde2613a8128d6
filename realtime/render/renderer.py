"""Scene renderer: sky, lit terrain with a ground grid, instanced vehicles, shadows, overlays.

One :class:`SceneRenderer` per context. It holds GPU resources only; each frame the
caller hands it a :class:`realtime.render.frames.FramePose` (solver output) and a
:class:`realtime.render.camera.View`, and it draws into a framebuffer:

1. shadow pass: vehicles into the sun's depth map, fitted around the camera target;
2. vehicles (tinted, limit highlight), terrain (shadow receiver, grid) and the ground
   beyond its edge (flat at the edge height, out to the fog), then the sky
   only where nothing was drawn (opaque front to back: hidden pixels are not shaded);
3. lines: paths and gizmos, alpha blended, depth tested, not depth written.

Overlay lines (``set_lines``) are welded into polylines, simplified at several levels
and cut into chunks once, when they are set (``overlays.line_levels``); their vertices
stay on the GPU. Each frame only a small index list changes: the chunks in the camera's
frustum, each at the coarsest level whose world error stays under ``LINE_TOLERANCE_PX``
(and rewritten only when that choice changes). Each polyline is drawn as one continuous
ribbon (line.geom), so translucent paths blend once along their length.

Vehicles are grouped by mesh content, so a take with 100 vehicles of five rigs issues
the same few draw calls as one with five. Each frame every instance is culled against
each pass's frustum (the camera's, the sun's) and drawn at the coarsest level of detail
whose geometric error stays under ``VEHICLE_TOLERANCE_PX`` on screen; the terrain is
culled and refined per chunk the same way. Both choices are functions of the frame and
camera alone, so any chunk of frames renders as it does in the full run.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import moderngl
import numpy as np
import pyrr
import trimesh

from realtime.render.camera import View, gl_matrix
from realtime.render.culling import (
    boxes_visible,
    frustum_planes,
    pixels_per_metre,
    select_levels,
    spheres_visible,
)
from realtime.render.frames import FramePose
from realtime.render.lod import build_levels
from realtime.render.meshes import (
    APRON_REACH_M,
    CELL_MAX_PX,
    HEIGHT_TOLERANCE_PX,
    INSTANCE_FLOATS,
    InstancedMesh,
    TerrainMesh,
    _corner_colors,
    apron_rows,
    flat_ground,
    mesh_arrays,
    mesh_key,
    terrain_ring,
)
from realtime.render.overlays import (
    VERTEX_FLOATS,
    LineLevels,
    line_levels,
    polyline_levels,
    simplify,
)
from realtime.render.profile import PassTimer
from realtime.render.quality import FULL, Tier
from realtime.render.shaders import ShaderRegistry, set_uniforms

PROGRAMS = ("mesh", "depth", "terrain", "terrain_fast", "terrain_sunlit", "line", "sky")
STAT_NAMES = ("vehicle_triangles", "shadow_triangles", "terrain_triangles",
              "terrain_shadow_triangles", "draw_calls",
              "instances", "instances_drawn", "line_segments", "line_chunks",
              "line_chunks_drawn")
LINE_LAYERS = {"intent": 2.2, "overlay": 1.0, "live": 1.4, "live_tip": 1.4, "edit": 2.0,
               "record": 1.8}
BODY_DEFAULT = (0.85, 0.85, 0.85)
WHEEL_DEFAULT = (0.12, 0.12, 0.13)
# The fast tier's ground beyond the terrain's edge: exact for a band this wide (metres),
# then from the outline simplified to this tolerance (metres).
APRON_NEAR_M = 4.0
APRON_FAST_TOLERANCE_M = 0.005
# Edge segments per culled piece of the ground beyond the edge.
APRON_PIECE = 32
# The most a vehicle level of detail may move a silhouette on screen, in pixels.
VEHICLE_TOLERANCE_PX = 1.0
_NO_ROWS = np.zeros((0, INSTANCE_FLOATS), "f4")
# The most an overlay line's level of detail may move it on screen, in pixels.
LINE_TOLERANCE_PX = 0.75
# How far off the drawn ground a line on it may be, so that the ground must not hide it:
# a few centimetres between the line's own samples, plus a pixel on screen (the most the
# software tier's terrain level of detail may move the ground: HEIGHT_TOLERANCE_PX times
# its terrain tolerance). A line is pulled that far towards the eye along the view ray,
# over the sine of the ray's angle with the ground (at least LINE_PULL_MIN_RISE): little
# where the camera looks down, so a car hides the path under it, and more at a grazing
# angle, where the ground nearly lies along the ray. (A line is LIFT above the ground too.)
LINE_PULL_M = 0.03
LINE_PULL_PX = 1.0
LINE_PULL_MIN_RISE = 0.05


@dataclass(frozen=True)
class Look:
    """Lighting and colours of the scene (linear sun direction towards the light)."""

    sun_dir: tuple[float, float, float] = (-0.55, 0.38, 0.72)
    horizon: tuple[float, float, float] = (0.80, 0.85, 0.90)
    zenith: tuple[float, float, float] = (0.36, 0.53, 0.78)
    ground: tuple[float, float, float] = (0.47, 0.50, 0.43)
    slope: tuple[float, float, float] = (0.56, 0.50, 0.42)
    grid: tuple[float, float, float] = (0.88, 0.90, 0.86)
    grid_strength: float = 0.38
    road: tuple[float, float, float] = (0.23, 0.23, 0.24)
    road_edge: tuple[float, float, float] = (0.85, 0.85, 0.80)
    fog_density: float = 0.0022
    highlight: tuple[float, float, float] = (1.0, 0.25, 0.1)


@dataclass
class _Group:
    """Instances of one mesh: its levels of detail and, after ``upload``, their rows."""

    levels: list[InstancedMesh]  # level 0 is the full mesh
    errors: np.ndarray  # (L,) geometric error of each level, metres, increasing
    vehicle: np.ndarray  # (K,) vehicle index per instance
    wheel: np.ndarray  # (K,) wheel index per instance, -1 for a body
    centre: np.ndarray  # (3,) bounding sphere centre in the mesh's frame
    radius: float
    data: np.ndarray | None = None  # (K, 20) instance rows of the uploaded frame

    @property
    def mesh(self) -> InstancedMesh:
        return self.levels[0]

    def release(self) -> None:
        for level in self.levels:
            level.release()


def _group_levels(ctx: moderngl.Context, mesh: trimesh.Trimesh, is_body: bool,
                  color_prog: moderngl.Program, depth_prog: moderngl.Program
                  ) -> tuple[list[InstancedMesh], np.ndarray]:
    """GPU meshes of every level of detail of one part, and their errors."""
    default = BODY_DEFAULT if is_body else WHEEL_DEFAULT
    rows0 = mesh_arrays(mesh, default, paint=is_body)
    faces = np.asarray(mesh.faces)
    face_colors = _corner_colors(mesh, faces, default)[:, 0] if len(faces) else np.zeros((0, 3))
    painted = rows0[rows0[:, 9] > 0.5, 6:9]
    levels = build_levels(mesh, face_colors)
    meshes = [InstancedMesh(ctx, rows0, color_prog, depth_prog)]
    for level in levels[1:]:
        rows = mesh_arrays(level.mesh, default)
        if is_body and len(painted):
            # The paint is the level-0 paint colour, face by face.
            rows[:, 9] = np.all(np.abs(rows[:, 6:9] - painted[0]) < 1 / 510, axis=1)
        meshes.append(InstancedMesh(ctx, rows, color_prog, depth_prog))
    errors = np.maximum.accumulate(np.array([level.error for level in levels]))
    return meshes, errors


class LineLayer:
    """One overlay layer: its polylines' vertices set once, an index list of what to draw.

    ``set`` welds and simplifies the segments (``overlays.line_levels``) and uploads the
    vertices; ``select`` culls the chunks against the camera and picks each one's level,
    writing the index buffer only when the selection changed since the last frame.
    """

    def __init__(self, ctx: moderngl.Context, program: moderngl.Program) -> None:
        self.ctx = ctx
        self.vbo = ctx.buffer(reserve=1024 * VERTEX_FLOATS * 4)
        self.ibo = ctx.buffer(reserve=4096 * 4, dynamic=True)
        self.levels: LineLevels = line_levels(np.zeros((0, 2, 3)), np.zeros((0, 2, 4)))
        self.count = 0  # indices to draw (2 per segment)
        self.drawn: np.ndarray | None = None  # indices in the index buffer
        self._chosen: tuple[np.ndarray, np.ndarray] | None = None  # (seen, levels) drawn
        self.version = 0  # counts ``set_levels`` calls
        self.vao = self._vao(program)

    def _vao(self, program: moderngl.Program) -> moderngl.VertexArray:
        return self.ctx.vertex_array(
            program, [(self.vbo, "3f 4f 3f", "in_position", "in_color", "in_tangent")],
            index_buffer=self.ibo, index_element_size=4)

    def rebind(self, program: moderngl.Program) -> None:
        self.vao.release()
        self.vao = self._vao(program)

    def set(self, points: np.ndarray, colors: np.ndarray) -> None:
        """``points`` (S, 2, 3) segment ends, ``colors`` (S, 2, 4) or (S, 4) RGBA."""
        self.set_levels(line_levels(points, colors))

    def set_levels(self, levels: LineLevels) -> None:
        """Lines already welded and cut into chunks (``overlays.line_levels`` or
        ``overlays.polyline_levels``)."""
        self.levels = levels
        data = self.levels.vertices.tobytes()
        if len(data) > self.vbo.size:
            self.vbo.orphan(max(len(data), 2 * self.vbo.size))
        if data:
            self.vbo.write(data)
        self.drawn, self.count, self._chosen = None, 0, None
        self.version += 1

    def select(self, planes: np.ndarray, eye: np.ndarray, fov_deg: float, height_px: int,
               width_px: float, stats: dict[str, int]) -> None:
        """Cull chunks against the frustum ``planes``, pick levels, update the index buffer."""
        if self.levels.chunks == 0:
            self.count = 0
            return
        seen, level_of = cull_lines(self.levels.centre, self.levels.radius,
                                    np.full(self.levels.chunks, float(width_px)),
                                    self.levels.errors, planes, eye, fov_deg, height_px)
        self.choose(seen, level_of, stats)

    def choose(self, seen: np.ndarray, level_of: np.ndarray, stats: dict[str, int]) -> None:
        """Draw the chunks ``seen`` (C,) at ``level_of`` (C,): the index buffer is written
        again only when that choice (rarely from one frame to the next) changes the list."""
        lv = self.levels
        stats["line_chunks"] += lv.chunks
        stats["line_chunks_drawn"] += int(seen.sum())
        chosen = self._chosen
        if chosen is None or not (np.array_equal(seen, chosen[0])
                                  and np.array_equal(level_of, chosen[1])):
            indices = lv.indices(seen, level_of)
            if self.drawn is None or not np.array_equal(indices, self.drawn):
                data = indices.tobytes()
                if len(data) > self.ibo.size:
                    self.ibo.orphan(max(len(data), 2 * self.ibo.size))
                if data:
                    self.ibo.write(data)
                self.drawn = indices
            self._chosen = (seen, level_of)
        self.count = len(self.drawn)
        stats["line_segments"] += self.count // 2

    def draw(self) -> None:
        if self.count:
            self.vao.render(moderngl.LINES, vertices=self.count)

    def release(self) -> None:
        self.vao.release()
        self.vbo.release()
        self.ibo.release()


class SceneRenderer:
    """GPU side of a scene: call ``set_terrain``, ``set_vehicles``, then ``render`` per frame.

    ``release()`` frees what the renderer created: a ``registry`` handed in stays its
    owner's to release (it may serve other renderers)."""

    def __init__(self, ctx: moderngl.Context, shadow_size: int = 2048, look: Look | None = None,
                 registry: ShaderRegistry | None = None) -> None:
        self.ctx = ctx
        self.look = look or Look()
        self._owns_shaders = registry is None
        self.shaders = registry if registry is not None else ShaderRegistry(ctx)
        for name in PROGRAMS:
            self.shaders.get(name)
        self.shadow_map = self.shadow_fbo = None
        self._set_shadow_size(int(shadow_size))
        self.full_shadow_size = self.shadow_size
        # Quality (``apply_tier``): terrain shading "full" or "fast" (per-vertex light), and a
        # level-of-detail factor (1 = full detail). The defaults are full quality.
        self.terrain_shading = "full"
        self.detail = 1.0
        self.terrain_tolerance = 1.0  # multiplies the terrain's level-of-detail tolerances
        # The sun's frustum fitted around the casters in it (``Tier.shadow_fit``), not the
        # whole sphere around the camera's target; and the last frame's texel, metres.
        self.shadow_fit = False
        self.shadow_texel_m = 0.0
        self._light_view: tuple[tuple, np.ndarray] | None = None  # (sun direction, matrix)
        # The fast shading's vertex arrays: with the shadow tap ("terrain_fast") and without
        # ("terrain_sunlit", for the cells no vehicle's shadow can reach).
        self.terrain_fast_vaos: dict[str, moderngl.VertexArray] = {}
        # The fast tier taps the shadow map only on the cells under the vehicles' shadows
        # (False: on the whole terrain, as the same picture costs more).
        self.shadow_patches = True
        # Bounding spheres in the sun's frustum and their vehicles (``_sort_instances``).
        self._casters = (np.zeros((0, 3)), np.zeros(0), np.zeros(0, np.int64))
        # The ground beyond the terrain's edge (none on the flat ground): buffers, and a
        # vertex array per terrain program.
        self.apron: dict[str, tuple] | None = None  # per terrain shading: buffers, sides
        self.apron_vaos: dict[str, moderngl.VertexArray] = {}
        self.sky_vao = ctx.vertex_array(self.shaders.get("sky"), [])
        self.terrain: TerrainMesh | None = None
        self.groups: list[_Group] = []
        self._table: dict | None = None  # every group's instances in one table (set_vehicles)
        self._uploaded: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.colors = np.zeros((0, 3))
        # Line layers drawn in this order, each with its width in multiples of the base width:
        # the intent path wide underneath, the feasible path and gizmos on top of it.
        self.line_layers = {name: (LineLayer(ctx, self.shaders.get("line")), scale)
                            for name, scale in LINE_LAYERS.items()}
        self._line_table: tuple | None = None  # every layer's chunks (``_select_lines``)
        self.draw_vehicles = True  # False: terrain and overlays only (tests, ground views)
        self.stats: dict[str, int] = dict.fromkeys(STAT_NAMES, 0)  # of the last render
        self.road_texture: moderngl.Texture | None = None
        self.timer = PassTimer(ctx)  # off unless a benchmark turns it on
        self.set_terrain(None)

    # -- quality ----------------------------------------------------------------------

    def _set_shadow_size(self, size: int) -> None:
        if self.shadow_fbo is not None:
            self.shadow_fbo.release()
            self.shadow_map.release()
        self.shadow_size = int(size)
        self.shadow_map = self.ctx.depth_texture((self.shadow_size, self.shadow_size))
        self.shadow_map.compare_func = "<="
        self.shadow_map.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.shadow_map.repeat_x = self.shadow_map.repeat_y = False
        self.shadow_fbo = self.ctx.framebuffer(depth_attachment=self.shadow_map)

    def apply_tier(self, tier: Tier) -> None:
        """Draw at a quality tier's shadow size, terrain shading and level of detail.

        The full tier restores what the renderer was built with (``shadow_size``).
        """
        size = self.full_shadow_size if tier is FULL else min(tier.shadow_size,
                                                               self.full_shadow_size)
        if size != self.shadow_size:
            self._set_shadow_size(size)
        self.terrain_shading = tier.terrain
        self.detail = float(tier.detail)
        self.terrain_tolerance = float(tier.terrain_tolerance)
        self.shadow_fit = bool(tier.shadow_fit)

    # -- content ----------------------------------------------------------------------

    def set_terrain(self, terrain: object | None) -> None:
        """A ``realtime.terrain.Terrain`` (``.vertices``, ``.faces``) or ``None`` for flat."""
        if self.terrain is not None:
            self.terrain.release()
        field = getattr(terrain, "heightfield", None)
        if terrain is None:
            verts, faces = flat_ground()
        else:
            verts, faces = np.asarray(terrain.vertices), np.asarray(terrain.faces)
        shape = tuple(np.shape(field.heights)) if field is not None else None
        self.terrain = TerrainMesh(self.ctx, verts, faces, self.shaders.get("terrain"),
                                   grid_shape=shape)
        self._set_road(getattr(field, "road", None), field)
        self._bind_fast_terrain()
        self._set_apron(None if terrain is None else terrain_ring(terrain))

    def _bind_fast_terrain(self) -> None:
        for vao in self.terrain_fast_vaos.values():
            vao.release()
        self.terrain_fast_vaos = {name: self.terrain._vao(self.shaders.get(name))
                                  for name in ("terrain_fast", "terrain_sunlit")}

    def _set_apron(self, ring: list[np.ndarray] | None) -> None:
        """The ground continuing beyond the terrain's edge, flat at the edge height: index
        ranges of pieces of each side's strip (the corner after it in the last), culled on
        their own.

        The fast terrain shading draws a band of ``APRON_NEAR_M`` from every edge vertex
        (the seam with the terrain exact), over the whole apron drawn from the outline
        simplified to within ``APRON_FAST_TOLERANCE_M`` and lowered by as much (a few
        times fewer of its long, thin triangles, which a software rasteriser draws slowly):
        beyond the band it lies within about a centimetre of the edge height, and under the
        band it fills any crack between the two.
        """
        self._release_apron()
        if ring is None:
            return
        far = []
        for edge in ring:
            kept = np.array(edge[simplify(edge, APRON_FAST_TOLERANCE_M)], float)
            kept[:, 2] -= APRON_FAST_TOLERANCE_M + 0.001  # under the near band
            far.append(kept)
        self.apron = {"full": self._apron_buffers([(ring, APRON_REACH_M)]),
                      "fast": self._apron_buffers([(ring, APRON_NEAR_M),
                                                   (far, APRON_REACH_M)])}

    def _apron_buffers(self, bands: list[tuple[list[np.ndarray], float]]) -> tuple:
        """Buffers of apron bands (an outline and its reach) and the ranges of their pieces:
        each side cut into runs of ``APRON_PIECE`` edge segments (the corner with the
        last), each culled on its own box, so a view along one stretch of the edge draws
        that stretch."""
        rows_all, faces_all, sides, base, done = [], [], [], 0, 0
        for ring, reach in bands:
            rows, faces = apron_rows(ring, reach)
            corners = rows[faces.reshape(-1), :3].reshape(-1, 3, 3)
            start = 0
            for side in ring:
                n = 2 * (len(side) - 1) + 2  # apron_rows' triangles per side
                cuts = list(range(start, start + n - 2, 2 * APRON_PIECE)) + [start + n]
                if len(cuts) > 2 and cuts[-1] - cuts[-2] <= 2:
                    del cuts[-2]  # the corner alone joins the piece before it
                for first, end in zip(cuts[:-1], cuts[1:], strict=True):
                    points = corners[first:end].reshape(-1, 3)
                    sides.append(((done + first) * 3, (end - first) * 3, points.min(axis=0),
                                  points.max(axis=0)))
                start += n
            rows_all.append(rows)
            faces_all.append(faces + np.uint32(base))
            base, done = base + len(rows), done + len(faces)
        rows, faces = np.concatenate(rows_all), np.concatenate(faces_all).astype("u4")
        lo = np.array([side[2] for side in sides]).reshape(-1, 3)
        hi = np.array([side[3] for side in sides]).reshape(-1, 3)
        return self.ctx.buffer(rows.tobytes()), self.ctx.buffer(faces.tobytes()), sides, lo, hi

    def _release_apron(self) -> None:
        for vao in self.apron_vaos.values():
            vao.release()
        self.apron_vaos.clear()
        if self.apron is not None:
            for vbo, ibo, *_ in self.apron.values():
                vbo.release()
                ibo.release()
            self.apron = None

    def _draw_apron(self, program_name: str, planes: np.ndarray | None = None
                    ) -> tuple[int, int]:
        """Draw the ground beyond the edge with a terrain program, the sides in the frustum
        ``planes`` (all if None); returns (triangles, draw calls)."""
        if self.apron is None:
            return 0, 0
        kind = "full" if program_name == "terrain" else "fast"
        vao = self.apron_vaos.get(program_name)
        program = self.shaders.get(program_name)
        if vao is None or vao.program is not program:
            if vao is not None:
                vao.release()
            vbo, ibo = self.apron[kind][:2]
            vao = self.apron_vaos[program_name] = self.ctx.vertex_array(
                program, [(vbo, "3f 3f", "in_position", "in_normal")], ibo,
                index_element_size=4)
        sides, lo, hi = self.apron[kind][2:]
        seen = np.ones(len(sides), bool) if planes is None else boxes_visible(planes, lo, hi)
        runs: list[list[int]] = []  # pieces in view, those that follow each other merged
        for (first, count, _, _), shown in zip(sides, seen.tolist(), strict=True):
            if shown:
                if runs and runs[-1][0] + runs[-1][1] == first:
                    runs[-1][1] += count
                else:
                    runs.append([first, count])
        for first, count in runs:
            vao.render(moderngl.TRIANGLES, vertices=count, first=first)
        return sum(count for _, count in runs) // 3, len(runs)

    def _set_road(self, cover: np.ndarray | None, field: object | None) -> None:
        """The road cover texture (heightfield vertex grid; a 1 x 1 zero texture for none)."""
        if self.road_texture is not None:
            self.road_texture.release()
        if cover is None:
            cover, origin, extent = np.zeros((1, 1)), (0.0, 0.0), (1.0, 1.0)
        else:
            x0, y0, x1, y1 = field.extent
            origin, extent = (x0, y0), (x1 - x0, y1 - y0)
        ny, nx = cover.shape
        data = np.round(np.clip(cover, 0.0, 1.0) * 255.0).astype(np.uint8)
        self.road_texture = self.ctx.texture((nx, ny), 1, np.ascontiguousarray(data).tobytes(),
                                             alignment=1)
        self.road_texture.repeat_x = self.road_texture.repeat_y = False
        self.road_texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.road_origin, self.road_extent = origin, extent

    def set_vehicles(self, parts: Sequence[tuple[trimesh.Trimesh, Sequence[trimesh.Trimesh]]],
                     colors: np.ndarray) -> None:
        """Per vehicle: its body mesh (vehicle frame) and four wheel meshes (hub frames)."""
        for group in self.groups:
            group.release()
        self.colors = np.asarray(colors, float).reshape(-1, 3)
        members: dict[str, tuple[trimesh.Trimesh, list[int], list[int], bool]] = {}
        keys: dict[int, str] = {}
        for v, (body, wheels) in enumerate(parts):
            for w, mesh in [(-1, body), *enumerate(wheels)]:
                key = keys.get(id(mesh))
                if key is None:
                    key = keys[id(mesh)] = mesh_key(mesh) + ("b" if w < 0 else "w")
                entry = members.setdefault(key, (mesh, [], [], w < 0))
                entry[1].append(v)
                entry[2].append(w)
        color_prog, depth_prog = self.shaders.get("mesh"), self.shaders.get("depth")
        self.groups = []
        for mesh, vehicles, wheels, is_body in members.values():
            levels, errors = _group_levels(self.ctx, mesh, is_body, color_prog, depth_prog)
            verts = np.asarray(mesh.vertices, float).reshape(-1, 3)
            centre = (verts.min(axis=0) + verts.max(axis=0)) / 2 if len(verts) else np.zeros(3)
            radius = float(np.linalg.norm(verts - centre, axis=1).max()) if len(verts) else 0.0
            self.groups.append(_Group(levels, errors, np.array(vehicles), np.array(wheels),
                                      centre, radius))
        self._build_table()

    def set_lines(self, layer: str, points: np.ndarray, colors: np.ndarray) -> None:
        """Overlay segments of one layer (``LINE_LAYERS``): (S, 2, 3) and (S, 2, 4) RGBA.

        Segments that continue one another (shared end, same colour) are drawn as one
        polyline; call again only when the lines change (after a solve), not per frame.
        """
        self.line_layers[layer][0].set(points, colors)

    def set_polyline(self, layer: str, xyz: np.ndarray, rgba: Sequence[float]) -> None:
        """One polyline of one colour as a layer's only line, without simplification or
        culling chunks: cheap enough to call every frame for a short line."""
        self.line_layers[layer][0].set_levels(polyline_levels(xyz, rgba))

    def reload_shaders(self) -> list[str]:
        """Hot reload: swap in programs whose files changed and compiled; rebind vertex arrays."""
        swapped = self.shaders.reload_changed()
        if swapped:
            color_prog, depth_prog = self.shaders.get("mesh"), self.shaders.get("depth")
            for group in self.groups:
                for level in group.levels:
                    level.rebind(color_prog, depth_prog)
            if self.terrain is not None:
                self.terrain.rebind(self.shaders.get("terrain"))
                self._bind_fast_terrain()
            for batch, _ in self.line_layers.values():
                batch.rebind(self.shaders.get("line"))
            self.sky_vao.release()
            self.sky_vao = self.ctx.vertex_array(self.shaders.get("sky"), [])
        return swapped

    # -- per frame --------------------------------------------------------------------

    def upload(self, pose: FramePose, highlight: np.ndarray | None = None) -> None:
        """Pack every instance's row and bounds from one frame of solver output.

        All groups' instances are packed at once (one table, each group a slice of it);
        the rows reach the GPU in ``render``, once culling and level of detail have
        sorted them by pass and level.
        """
        table = self._table
        if table is None:
            return
        if highlight is None:
            highlight = (np.asarray(pose.limit_flags) != 0).astype(float)
        vehicle, wheel, body = table["vehicle"], table["wheel"], table["body"]
        mats = np.where(body[:, None, None], np.asarray(pose.body)[vehicle],
                        np.asarray(pose.wheels)[vehicle, np.maximum(wheel, 0)])
        k = len(vehicle)
        data = np.empty((k, INSTANCE_FLOATS), dtype="f4")
        data[:, :16] = np.swapaxes(mats, -1, -2).reshape(k, 16)
        data[:, 16:19] = np.where(body[:, None], self.colors[vehicle], 1.0)
        data[:, 19] = np.where(body, np.asarray(highlight, float)[vehicle], 0.0)
        centre = np.einsum("kij,kj->ki", mats[:, :3, :3], table["centre"]) + mats[:, :3, 3]
        radius = table["radius"] * np.linalg.norm(mats[:, :3, :3], axis=1).max(axis=1)
        self._uploaded = (data, centre, radius)
        for group, (start, stop) in zip(self.groups, table["slices"], strict=True):
            group.data = data[start:stop]

    def _build_table(self) -> None:
        """The instance table of all groups: vehicle, wheel, bounds and level errors per
        instance (errors padded with infinity, a level no object may choose)."""
        if not self.groups:
            self._table = None
            return
        depth = max(len(g.errors) for g in self.groups)
        errors, slices, start = [], [], 0
        for group in self.groups:
            k = len(group.vehicle)
            row = np.full(depth, np.inf)
            row[:len(group.errors)] = group.errors
            errors.append(np.broadcast_to(row, (k, depth)))
            slices.append((start, start + k))
            start += k
        self._table = {
            "vehicle": np.concatenate([g.vehicle for g in self.groups]).astype(np.int64),
            "wheel": np.concatenate([g.wheel for g in self.groups]).astype(np.int64),
            "centre": np.concatenate([np.broadcast_to(g.centre, (len(g.vehicle), 3))
                                      for g in self.groups]),
            "radius": np.concatenate([np.full(len(g.vehicle), g.radius) for g in self.groups]),
            "errors": np.concatenate(errors), "slices": slices}
        self._table["body"] = self._table["wheel"] < 0
        self._uploaded = None

    def _sort_instances(self, eye: np.ndarray, fov_deg: float, height_px: int,
                        camera_planes: np.ndarray, light_planes: np.ndarray,
                        shadow_margin: float = 0.0) -> None:
        """Write each level's instance buffers: culled per pass, level by screen error.

        Culling and levels are judged for every instance at once; a level's buffer is
        written only when it has instances or had some the frame before. A part casts a
        shadow when it lies in the sun's frustum and its shadow can reach the camera's
        (``_shadows_seen``, widened by ``shadow_margin`` metres for the filter).
        """
        stats = self.stats
        uploaded = self._uploaded if self.draw_vehicles else None
        if uploaded is None:
            self._casters = (np.zeros((0, 3)), np.zeros(0), np.zeros(0, np.int64))
            for group in self.groups:
                for level in group.levels:
                    if level.count or level.shadow_count:
                        level.set_instances(_NO_ROWS)
                        level.set_instances(_NO_ROWS, shadow=True)
            return
        data, centre, radius = uploaded
        distance = np.linalg.norm(centre - eye, axis=1) - radius
        ppm = pixels_per_metre(np.maximum(distance, 1e-3), fov_deg, height_px)
        level_of = select_levels(self._table["errors"], ppm, VEHICLE_TOLERANCE_PX).tolist()
        seen = spheres_visible(camera_planes, centre, radius)
        casts = spheres_visible(light_planes, centre, radius)
        if casts.any():  # and only those whose shadows can reach the view
            casts[casts] = self._shadows_seen(centre[casts], radius[casts], camera_planes,
                                              shadow_margin)
        self._casters = (centre[casts], radius[casts], self._table["vehicle"][casts])
        casts = casts.tolist()
        stats["instances"] += len(level_of)
        stats["instances_drawn"] += int(seen.sum())
        seen = seen.tolist()
        for group, (start, stop) in zip(self.groups, self._table["slices"], strict=True):
            colour: dict[int, list[int]] = {}
            shadow: dict[int, list[int]] = {}
            for i in range(start, stop):
                if seen[i]:
                    colour.setdefault(level_of[i], []).append(i)
                if casts[i]:
                    shadow.setdefault(level_of[i], []).append(i)
            for index, level in enumerate(group.levels):
                rows = colour.get(index)
                if rows is not None:
                    level.set_instances(data[rows])
                elif level.count:
                    level.set_instances(_NO_ROWS)
                rows = shadow.get(index)
                if rows is not None:
                    level.set_instances(data[rows], shadow=True)
                elif level.shadow_count:
                    level.set_instances(_NO_ROWS, shadow=True)

    def _shadows_seen(self, centre: np.ndarray, radius: np.ndarray, planes: np.ndarray,
                      margin: float) -> np.ndarray:
        """(N,) bool: parts (bounding spheres) whose shadows may show in the frustum
        ``planes``: each sphere swept away from the sun down to the terrain's lowest point
        holds every shadow it throws (on the ground or on another vehicle), and its box,
        widened by ``margin``, is tested. A part whose shadow cannot be seen need not be
        drawn into the shadow map (nor its shadow cells tapped)."""
        sun = np.asarray(self.look.sun_dir, float)
        sun = sun / np.linalg.norm(sun)
        lowest = float(self.terrain.bounds[0][2]) if self.terrain is not None else 0.0
        reach = np.maximum(centre[:, 2] + radius - lowest, 0.0) / max(sun[2], 0.05)
        far = centre - sun[None] * reach[:, None]
        grow = (radius + margin)[:, None]
        return boxes_visible(planes, np.minimum(centre, far) - grow,
                             np.maximum(centre, far) + grow)

    def light_view(self) -> np.ndarray:
        """World -> sun view matrix (looking along the sunlight), kept while the sun stays."""
        key = tuple(self.look.sun_dir)
        if self._light_view is None or self._light_view[0] != key:
            sun = np.asarray(key, float)
            sun = sun / np.linalg.norm(sun)
            up = np.array([0.0, 0.0, 1.0]) if abs(sun[2]) < 0.99 else np.array([0.0, 1.0, 0.0])
            view = pyrr.matrix44.create_look_at(np.zeros(3), -sun, up, dtype=float).T
            self._light_view = (key, view)
        return self._light_view[1]

    def light_matrix(self, focus: np.ndarray, radius: float,
                     rect: tuple[float, float, float] | None = None) -> np.ndarray:
        """World -> sun clip matrix covering a sphere around ``focus``, snapped to texels.

        ``rect`` = (x, y, half): cover instead the square of that centre and half width
        in the sun's view (x, y across the sunlight), the depth range still the sphere's.
        """
        view = self.light_view()
        local = view[:3, :3] @ np.asarray(focus, float)
        half = radius if rect is None else rect[2]
        if rect is not None:
            local[:2] = rect[:2]
        # Snap the centre to whole shadow texels in light space so shadows do not shimmer.
        texel = 2 * half / self.shadow_size
        local[:2] = np.round(local[:2] / texel) * texel
        proj = pyrr.matrix44.create_orthogonal_projection(
            local[0] - half, local[0] + half, local[1] - half, local[1] + half,
            -local[2] - radius * 4, -local[2] + radius * 4, dtype=float).T
        return proj @ view

    def fitted_rect(self, radius: float) -> tuple[float, float, float] | None:
        """The square in the sun's view (centre x, y and half width, metres) that holds the
        shadow casters found in the sun's frustum (``_sort_instances``), with two texels to
        spare for the filter, or None where it would be no smaller than the sphere of
        ``radius``. Its half width is at least half the radius (finer texels would only
        cost fill) and goes up in steps of a fourth of an octave, so it holds still while
        a car turns."""
        centre, r, _ = self._casters
        if not len(r):
            return None
        local = centre @ self.light_view()[:3, :3].T
        lo = (local[:, :2] - r[:, None]).min(axis=0)
        hi = (local[:, :2] + r[:, None]).max(axis=0)
        half = float(np.max(hi - lo)) / 2 * (1 + 4.0 / self.shadow_size) + 0.05
        half = max(2.0 ** (math.ceil(4 * math.log2(max(half, 0.5))) / 4), radius / 2)
        if half >= radius:
            return None
        mid = (lo + hi) / 2
        return float(mid[0]), float(mid[1]), half

    def render(self, view: View, fbo: moderngl.Framebuffer, size: tuple[int, int],
               shadow_radius: float | None = None, hidden_rows: int = 0) -> None:
        """Draw the scene as uploaded into ``fbo`` (viewport ``size``).

        ``hidden_rows``: rows at the bottom of the view that something opaque will cover
        (the window's timeline). The camera stays the same, but those rows are neither
        cleared nor shaded, and culling uses the frustum of the rows that show.
        """
        width, height = size
        aspect = width / height
        view_proj = view.view_proj(aspect)
        hidden_rows = int(min(max(hidden_rows, 0), height - 1))
        shown = (0, hidden_rows, width, height - hidden_rows)
        eye, target = np.asarray(view.eye, float), np.asarray(view.target, float)
        if shadow_radius is None:
            shadow_radius = float(np.clip(np.linalg.norm(target - eye) * 1.2, 25.0, 250.0))
        light_vp = self.light_matrix(target, shadow_radius)
        ctx = self.ctx
        stats = self.stats = dict.fromkeys(STAT_NAMES, 0)
        camera_planes = frustum_planes(_rows_crop(hidden_rows / height) @ view_proj)
        # Level of detail judges errors against the height scaled by the tier's detail.
        lod_height = max(int(round(height * self.detail)), 1)
        # Two texels of the sphere's map (the fitted one's are no larger) for the filter.
        self._sort_instances(eye, view.fov_deg, lod_height, camera_planes,
                             frustum_planes(light_vp),
                             4.0 * shadow_radius / self.shadow_size + 0.05)
        rect = self.fitted_rect(shadow_radius) if self.shadow_fit else None
        if rect is not None:  # the same casters, on the texels of a smaller square
            light_vp = self.light_matrix(target, shadow_radius, rect)
        self.shadow_texel_m = 2 * (shadow_radius if rect is None else rect[2]) \
            / self.shadow_size
        look = self.look
        sun = np.asarray(look.sun_dir, float)
        sun = tuple(sun / np.linalg.norm(sun))
        common = dict(
            u_view_proj=gl_matrix(view_proj), u_light_vp=gl_matrix(light_vp), u_light_dir=sun,
            u_camera_pos=tuple(eye), u_shadow_map=0,
            u_shadow_texel=(1.0 / self.shadow_size, 1.0 / self.shadow_size),
            u_fog_color=tuple(float(c) ** 2.2 for c in look.horizon),
            u_fog_density=look.fog_density,
        )
        timer = self.timer
        timer.lap("upload")
        # 1. shadow pass
        self.shadow_fbo.use()
        ctx.viewport = (0, 0, self.shadow_size, self.shadow_size)
        self.shadow_fbo.clear(depth=1.0)
        ctx.enable_only(moderngl.DEPTH_TEST)
        self._set("depth", u_light_vp=common["u_light_vp"])
        for group in self.groups:
            for level in group.levels:
                drawn = level.draw(depth_only=True)
                stats["shadow_triangles"] += drawn
                stats["draw_calls"] += drawn > 0
        timer.lap("shadow")
        # 2. colour pass, opaque front to back: vehicles, terrain, then the sky behind all
        fbo.scissor = None
        fbo.use()
        ctx.viewport = (0, 0, width, height)
        # A whole clear, even with hidden rows: a software rasteriser defers it into the
        # frame's tiles, while a partial one is drawn (or waits for the work in flight).
        fbo.clear(*look.horizon, 1.0, depth=1.0)
        if hidden_rows:
            fbo.scissor = shown
            fbo.use()
        ctx.enable_only(moderngl.DEPTH_TEST)
        self.shadow_map.use(location=0)
        self._set("mesh", **common, u_highlight_color=look.highlight)
        for group in self.groups:
            for level in group.levels:
                drawn = level.draw()
                stats["vehicle_triangles"] += drawn
                stats["draw_calls"] += drawn > 0
        timer.lap("vehicles")
        self.road_texture.use(location=1)
        tolerance = self.terrain_tolerance
        ids, levels = self.terrain.select(camera_planes, eye, view.fov_deg, lod_height,
                                          cell_px=CELL_MAX_PX * tolerance,
                                          error_px=HEIGHT_TOLERANCE_PX * tolerance)
        ranges = self.terrain.ranges(ids, levels)
        if self.terrain_shading == "fast":
            for name in self.terrain_fast_vaos:
                self._set(name, **common, u_ground_color=look.ground,
                          u_slope_color=look.slope, u_road=1, u_road_origin=self.road_origin,
                          u_road_extent=self.road_extent, u_road_linear=_linear(look.road),
                          u_road_edge_linear=_linear(look.road_edge),
                          u_grid_linear=_linear(look.grid), u_grid_strength=look.grid_strength)
            triangles, calls = self._draw_fast_terrain(ids, levels, ranges, camera_planes)
        else:
            self._set("terrain", **common, u_ground_color=look.ground, u_slope_color=look.slope,
                      u_grid_color=look.grid, u_grid_strength=look.grid_strength, u_road=1,
                      u_road_origin=self.road_origin, u_road_extent=self.road_extent,
                      u_road_color=look.road, u_road_edge_color=look.road_edge)
            triangles, calls = self.terrain.draw_ranges(ranges)
            skirts, skirt_calls = self.terrain.draw_indices(
                self.terrain.skirt_indices(ids, levels), self.shaders.get("terrain"), "skirts")
            triangles, calls = triangles + skirts, calls + skirt_calls
            apron, apron_calls = self._draw_apron("terrain", camera_planes)
            triangles, calls = triangles + apron, calls + apron_calls
        stats["terrain_triangles"] += triangles
        stats["draw_calls"] += calls
        timer.lap("terrain")
        # The sky lies at depth 0.9999: drawn where the depth is still the cleared 1.0.
        ctx.depth_func = "<="
        fbo.depth_mask = False
        self._set("sky", u_inv_view_proj=gl_matrix(np.linalg.inv(view_proj)),
                  u_horizon_color=look.horizon, u_zenith_color=look.zenith, u_light_dir=sun)
        self.sky_vao.render(moderngl.TRIANGLES, vertices=3)
        ctx.depth_func = "<"
        stats["draw_calls"] += 1
        timer.lap("sky")
        # 3. overlays
        ctx.enable_only(moderngl.DEPTH_TEST | moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        base_width = max(1.5, 2.4 * height / 720)
        pixel = 2.0 * math.tan(math.radians(view.fov_deg) / 2.0) / height  # rad per pixel
        pull = (LINE_PULL_M, LINE_PULL_PX * pixel, LINE_PULL_MIN_RISE)
        self._select_lines(camera_planes, eye, view.fov_deg, lod_height, base_width, stats)
        for batch, scale in self.line_layers.values():
            if batch.count:
                self._set("line", u_view_proj=common["u_view_proj"],
                          u_viewport=(float(width), float(height)),
                          u_width=base_width * scale, u_eye=tuple(eye), u_pull=pull,
                          u_depth_c=-2.0 * view.far * view.near / (view.far - view.near))
                batch.draw()
                stats["draw_calls"] += 1
        fbo.depth_mask = True
        ctx.enable_only(moderngl.NOTHING)
        if hidden_rows:
            fbo.scissor = None
            fbo.use()
        timer.lap("overlays")

    def _select_lines(self, planes: np.ndarray, eye: np.ndarray, fov_deg: float,
                      height_px: int, base_width: float, stats: dict[str, int]) -> None:
        """Every line layer's chunks culled and given levels at once (one table of all
        layers' chunks, rebuilt when a layer's lines change), then chosen per layer."""
        layers = [(batch, scale) for batch, scale in self.line_layers.values()
                  if batch.levels.chunks]
        for batch, _ in self.line_layers.values():
            if not batch.levels.chunks:
                batch.count = 0
        if not layers:
            return
        key = tuple((id(batch), batch.version) for batch, _ in layers) + (base_width,)
        table = self._line_table
        if table is None or table[0] != key:
            depth = max(len(batch.levels.errors) for batch, _ in layers)
            errors = []
            for batch, _ in layers:
                row = np.full(depth, np.inf)
                row[:len(batch.levels.errors)] = batch.levels.errors
                errors.append(np.broadcast_to(row, (batch.levels.chunks, depth)))
            bounds = np.cumsum([0] + [batch.levels.chunks for batch, _ in layers])
            table = self._line_table = (
                key, np.concatenate([batch.levels.centre for batch, _ in layers]),
                np.concatenate([batch.levels.radius for batch, _ in layers]),
                np.concatenate([np.full(batch.levels.chunks, base_width * scale)
                                for batch, scale in layers]),
                np.concatenate(errors), list(zip(bounds[:-1], bounds[1:], strict=True)))
        _, centre, radius, width, errors, slices = table
        seen, level_of = cull_lines(centre, radius, width, errors, planes, eye, fov_deg,
                                    height_px)
        for (batch, _), (start, stop) in zip(layers, slices, strict=True):
            batch.choose(seen[start:stop], level_of[start:stop], stats)

    def shadow_rects(self, texel_m: float) -> np.ndarray:
        """(R, 4) ground rectangles (x0, y0, x1, y1, metres), one per vehicle in the sun's
        frustum, that hold every shadow it can throw: its parts' bounding spheres swept away
        from the sun down to the terrain's lowest point, widened by two shadow texels
        (``texel_m`` metres each) for the filter."""
        centre, radius, vehicle = self._casters
        if not len(radius):
            return np.zeros((0, 4))
        sun = np.asarray(self.look.sun_dir, float)
        sun = sun / np.linalg.norm(sun)
        lowest = float(self.terrain.bounds[0][2]) if self.terrain is not None else 0.0
        reach = np.maximum(centre[:, 2] + radius - lowest, 0.0) / max(sun[2], 0.05)
        far = centre[:, :2] - sun[None, :2] * reach[:, None]
        margin = radius + 2.0 * texel_m + 0.05
        lo = np.minimum(centre[:, :2], far) - margin[:, None]
        hi = np.maximum(centre[:, :2], far) + margin[:, None]
        owners, which = np.unique(vehicle, return_inverse=True)
        rects = np.empty((len(owners), 4))
        rects[:, :2], rects[:, 2:] = np.inf, -np.inf
        np.minimum.at(rects[:, :2], which, lo)
        np.maximum.at(rects[:, 2:], which, hi)
        return rects

    def _draw_fast_terrain(self, ids: np.ndarray, levels: np.ndarray,
                           ranges: list[tuple[int, int]], planes: np.ndarray
                           ) -> tuple[int, int]:
        """The fast terrain and the ground beyond its edge; returns (triangles, draw calls).

        With ``shadow_patches`` the cells the vehicles' shadows can reach
        (``shadow_rects``) are drawn first, with the shadow tap, at their chunk's level;
        then the whole terrain without it, which the depth test keeps off those pixels (the
        same triangles at the same depth): the picture of the shadowed shading everywhere,
        at the cost of the sunlit one but for a few cells.
        """
        vaos = self.terrain_fast_vaos
        rects = self.shadow_rects(self.shadow_texel_m) if self.shadow_patches else None
        patches = None if rects is None else self.terrain.cell_indices(ids, levels, rects)
        skirts = self.terrain.skirt_indices(ids, levels)
        if patches is None:  # not a grid terrain, or patches off: the shadow tap everywhere
            triangles, calls = self.terrain.draw_ranges(ranges, vaos["terrain_fast"])
            more, more_calls = self.terrain.draw_indices(
                skirts, self.shaders.get("terrain_fast"), "skirts")
            apron, apron_calls = self._draw_apron("terrain_fast", planes)
            return triangles + more + apron, calls + more_calls + apron_calls
        triangles, calls = self.terrain.draw_indices(patches, self.shaders.get("terrain_fast"))
        self.stats["terrain_shadow_triangles"] += triangles
        more, more_calls = self.terrain.draw_ranges(ranges, vaos["terrain_sunlit"])
        # Skirts show only through cracks, a pixel wide: sunlit there.
        skirt, skirt_calls = self.terrain.draw_indices(
            skirts, self.shaders.get("terrain_sunlit"), "skirts")
        more, more_calls = more + skirt, more_calls + skirt_calls
        # The ground beyond the edge takes the shadow tap where a shadow may leave the terrain.
        lo, hi = self.terrain.bounds[0][:2], self.terrain.bounds[1][:2]
        outside = bool(len(rects)) and bool(np.any((rects[:, :2] < lo) | (rects[:, 2:] > hi)))
        apron, apron_calls = self._draw_apron("terrain_fast" if outside else "terrain_sunlit",
                                              planes)
        return triangles + more + apron, calls + more_calls + apron_calls

    def _set(self, name: str, **values: object) -> None:
        set_uniforms(self.shaders.get(name), **values)

    def release(self) -> None:
        for group in self.groups:
            group.release()
        self.groups = []
        self._table = self._uploaded = None
        if self.terrain is not None:
            self.terrain.release()
        if self.road_texture is not None:
            self.road_texture.release()
        for vao in self.terrain_fast_vaos.values():
            vao.release()
        self.terrain_fast_vaos = {}
        self._release_apron()
        for batch, _ in self.line_layers.values():
            batch.release()
        self.sky_vao.release()
        self.shadow_fbo.release()
        self.shadow_map.release()
        if self._owns_shaders:
            self.shaders.release()


def cull_lines(centre: np.ndarray, radius: np.ndarray, width_px: np.ndarray,
               errors: np.ndarray, planes: np.ndarray, eye: np.ndarray, fov_deg: float,
               height_px: int) -> tuple[np.ndarray, np.ndarray]:
    """Line chunks' visibility (C,) and level (C,): each bounding sphere (``centre``,
    ``radius``) widened by the line's half width there (``width_px``, pixels), so a line
    just outside the frustum whose edge still reaches the screen is kept; each chunk at
    the coarsest of ``errors`` ((L,) or (C, L), metres) within ``LINE_TOLERANCE_PX``."""
    distance = np.linalg.norm(centre - eye, axis=1) - radius
    ppm = pixels_per_metre(np.maximum(distance, 1e-2), fov_deg, height_px)
    seen = spheres_visible(planes, centre, radius + 0.5 * width_px / ppm)
    return seen, select_levels(errors, ppm, LINE_TOLERANCE_PX)


def _rows_crop(fraction: float) -> np.ndarray:
    """Clip-space matrix that maps the rows above the bottom ``fraction`` of the view onto
    the whole of it: the frustum of the part of the view that shows."""
    crop = np.eye(4)
    if fraction > 0:
        y0 = 2.0 * fraction - 1.0
        scale = 2.0 / (1.0 - y0)
        crop[1, 1], crop[1, 3] = scale, -1.0 - scale * y0
    return crop


def _linear(color: tuple[float, float, float]) -> tuple[float, float, float]:
    """A display colour in linear light (gamma 2.2), as the shaders compute with it."""
    return tuple(float(c) ** 2.2 for c in color)


def active_uniforms(program: moderngl.Program) -> set[str]:
    """Names of the uniforms a compiled program really uses."""
    return {name for name in program if isinstance(program[name], moderngl.Uniform)}
