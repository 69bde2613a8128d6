"""Scene renderer: sky, lit terrain with a ground grid, instanced vehicles, shadows, overlays.

One :class:`SceneRenderer` per context. It holds GPU resources only; each frame the
caller hands it a :class:`realtime.render.frames.FramePose` (solver output) and a
:class:`realtime.render.camera.View`, and it draws into a framebuffer:

1. shadow pass: vehicles into the sun's depth map, fitted around the camera target;
2. sky, terrain (shadow receiver, grid), vehicles (tinted, limit highlight);
3. lines: paths and gizmos, alpha blended, depth tested, not depth written.

Vehicles are grouped by mesh content, so a take with 100 vehicles of five rigs issues
the same few draw calls as one with five.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import moderngl
import numpy as np
import pyrr
import trimesh

from realtime.render.camera import View, gl_matrix
from realtime.render.frames import FramePose
from realtime.render.meshes import (
    INSTANCE_FLOATS,
    InstancedMesh,
    LineBatch,
    TerrainMesh,
    flat_ground,
    mesh_arrays,
    mesh_key,
)
from realtime.render.shaders import ShaderRegistry, set_uniforms

PROGRAMS = ("mesh", "depth", "terrain", "line", "sky")
LINE_LAYERS = {"intent": 2.2, "overlay": 1.0, "live": 1.4}
BODY_DEFAULT = (0.85, 0.85, 0.85)
WHEEL_DEFAULT = (0.12, 0.12, 0.13)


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
    fog_density: float = 0.0022
    highlight: tuple[float, float, float] = (1.0, 0.25, 0.1)


@dataclass
class _Group:
    mesh: InstancedMesh
    vehicle: np.ndarray  # (K,) vehicle index per instance
    wheel: np.ndarray  # (K,) wheel index per instance, -1 for a body


class SceneRenderer:
    """GPU side of a scene: call ``set_terrain``, ``set_vehicles``, then ``render`` per frame."""

    def __init__(self, ctx: moderngl.Context, shadow_size: int = 2048, look: Look | None = None,
                 registry: ShaderRegistry | None = None) -> None:
        self.ctx = ctx
        self.look = look or Look()
        self.shaders = registry or ShaderRegistry(ctx)
        for name in PROGRAMS:
            self.shaders.get(name)
        self.shadow_size = int(shadow_size)
        self.shadow_map = ctx.depth_texture((self.shadow_size, self.shadow_size))
        self.shadow_map.compare_func = "<="
        self.shadow_map.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.shadow_map.repeat_x = self.shadow_map.repeat_y = False
        self.shadow_fbo = ctx.framebuffer(depth_attachment=self.shadow_map)
        self.sky_vao = ctx.vertex_array(self.shaders.get("sky"), [])
        self.terrain: TerrainMesh | None = None
        self.groups: list[_Group] = []
        self.colors = np.zeros((0, 3))
        # Line layers drawn in this order, each with its width in multiples of the base width:
        # the intent path wide underneath, the feasible path and gizmos on top of it.
        self.line_layers = {name: (LineBatch(ctx, self.shaders.get("line")), scale)
                            for name, scale in LINE_LAYERS.items()}
        self.uniforms_set: dict[str, set[str]] = {name: set() for name in PROGRAMS}
        self.set_terrain(None)

    # -- content ----------------------------------------------------------------------

    def set_terrain(self, terrain: object | None) -> None:
        """A ``realtime.terrain.Terrain`` (``.vertices``, ``.faces``) or ``None`` for flat."""
        if self.terrain is not None:
            self.terrain.release()
        if terrain is None:
            verts, faces = flat_ground()
        else:
            verts, faces = np.asarray(terrain.vertices), np.asarray(terrain.faces)
        self.terrain = TerrainMesh(self.ctx, verts, faces, self.shaders.get("terrain"))

    def set_vehicles(self, parts: Sequence[tuple[trimesh.Trimesh, Sequence[trimesh.Trimesh]]],
                     colors: np.ndarray) -> None:
        """Per vehicle: its body mesh (vehicle frame) and four wheel meshes (hub frames)."""
        for group in self.groups:
            group.mesh.release()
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
            rows = mesh_arrays(mesh, BODY_DEFAULT if is_body else WHEEL_DEFAULT, paint=is_body)
            self.groups.append(_Group(InstancedMesh(self.ctx, rows, color_prog, depth_prog),
                                      np.array(vehicles), np.array(wheels)))

    def set_lines(self, layer: str, points: np.ndarray, colors: np.ndarray) -> None:
        """Overlay segments of one layer (``LINE_LAYERS``): (S, 2, 3) and (S, 2, 4) RGBA."""
        self.line_layers[layer][0].set(points, colors)

    def reload_shaders(self) -> list[str]:
        """Hot reload: swap in programs whose files changed and compiled; rebind vertex arrays."""
        swapped = self.shaders.reload_changed()
        if swapped:
            color_prog, depth_prog = self.shaders.get("mesh"), self.shaders.get("depth")
            for group in self.groups:
                group.mesh.rebind(color_prog, depth_prog)
            if self.terrain is not None:
                self.terrain.rebind(self.shaders.get("terrain"))
            for batch, _ in self.line_layers.values():
                batch.rebind(self.shaders.get("line"))
            self.sky_vao.release()
            self.sky_vao = self.ctx.vertex_array(self.shaders.get("sky"), [])
        return swapped

    # -- per frame --------------------------------------------------------------------

    def upload(self, pose: FramePose, highlight: np.ndarray | None = None) -> None:
        """Write every group's instance buffer from one frame of solver output."""
        if highlight is None:
            highlight = (np.asarray(pose.limit_flags) != 0).astype(float)
        for group in self.groups:
            k = len(group.vehicle)
            data = np.empty((k, INSTANCE_FLOATS), dtype="f4")
            body = group.wheel < 0
            mats = np.where(body[:, None, None], pose.body[group.vehicle],
                            pose.wheels[group.vehicle, np.maximum(group.wheel, 0)])
            data[:, :16] = np.swapaxes(mats, -1, -2).reshape(k, 16)
            data[:, 16:19] = np.where(body[:, None], self.colors[group.vehicle], 1.0)
            data[:, 19] = np.where(body, highlight[group.vehicle], 0.0)
            group.mesh.set_instances(data)

    def light_matrix(self, focus: np.ndarray, radius: float) -> np.ndarray:
        """World -> sun clip matrix covering a sphere around ``focus``, snapped to texels."""
        sun = np.asarray(self.look.sun_dir, float)
        sun = sun / np.linalg.norm(sun)
        up = np.array([0.0, 0.0, 1.0]) if abs(sun[2]) < 0.99 else np.array([0.0, 1.0, 0.0])
        view = pyrr.matrix44.create_look_at(np.zeros(3), -sun, up, dtype=float).T
        # Snap the focus to whole shadow texels in light space so shadows do not shimmer.
        texel = 2 * radius / self.shadow_size
        local = view[:3, :3] @ focus
        local[:2] = np.round(local[:2] / texel) * texel
        proj = pyrr.matrix44.create_orthogonal_projection(
            local[0] - radius, local[0] + radius, local[1] - radius, local[1] + radius,
            -local[2] - radius * 4, -local[2] + radius * 4, dtype=float).T
        return proj @ view

    def render(self, view: View, fbo: moderngl.Framebuffer, size: tuple[int, int],
               shadow_radius: float | None = None) -> None:
        """Draw the scene as uploaded into ``fbo`` (viewport ``size``)."""
        width, height = size
        aspect = width / height
        view_proj = view.view_proj(aspect)
        eye, target = np.asarray(view.eye, float), np.asarray(view.target, float)
        if shadow_radius is None:
            shadow_radius = float(np.clip(np.linalg.norm(target - eye) * 1.2, 25.0, 250.0))
        light_vp = self.light_matrix(target, shadow_radius)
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
        ctx = self.ctx
        # 1. shadow pass
        self.shadow_fbo.use()
        ctx.viewport = (0, 0, self.shadow_size, self.shadow_size)
        self.shadow_fbo.clear(depth=1.0)
        ctx.enable_only(moderngl.DEPTH_TEST)
        self._set("depth", u_light_vp=common["u_light_vp"])
        for group in self.groups:
            group.mesh.draw(depth_only=True)
        # 2. colour pass
        fbo.use()
        ctx.viewport = (0, 0, width, height)
        fbo.clear(*look.horizon, 1.0, depth=1.0)
        ctx.enable_only(moderngl.NOTHING)
        self._set("sky", u_inv_view_proj=gl_matrix(np.linalg.inv(view_proj)),
                  u_horizon_color=look.horizon, u_zenith_color=look.zenith, u_light_dir=sun)
        self.sky_vao.render(moderngl.TRIANGLES, vertices=3)
        ctx.enable_only(moderngl.DEPTH_TEST)
        self.shadow_map.use(location=0)
        self._set("terrain", **common, u_ground_color=look.ground, u_slope_color=look.slope,
                  u_grid_color=look.grid, u_grid_strength=look.grid_strength)
        self.terrain.draw()
        self._set("mesh", **common, u_highlight_color=look.highlight)
        for group in self.groups:
            group.mesh.draw()
        # 3. overlays
        ctx.enable_only(moderngl.DEPTH_TEST | moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        fbo.depth_mask = False
        base_width = max(1.5, 2.4 * height / 720)
        for batch, scale in self.line_layers.values():
            if batch.count:
                self._set("line", u_view_proj=common["u_view_proj"],
                          u_viewport=(float(width), float(height)),
                          u_width=base_width * scale, u_depth_bias=2e-4)
                batch.draw()
        fbo.depth_mask = True
        ctx.enable_only(moderngl.NOTHING)

    def _set(self, name: str, **values: object) -> None:
        program = self.shaders.get(name)
        set_uniforms(program, **values)
        self.uniforms_set[name].update(k for k in values if k in program)

    def release(self) -> None:
        for group in self.groups:
            group.mesh.release()
        self.groups = []
        if self.terrain is not None:
            self.terrain.release()
        for batch, _ in self.line_layers.values():
            batch.release()
        self.sky_vao.release()
        self.shadow_fbo.release()
        self.shadow_map.release()
        self.shaders.release()


def active_uniforms(program: moderngl.Program) -> set[str]:
    """Names of the uniforms a compiled program really uses."""
    return {name for name in program if isinstance(program[name], moderngl.Uniform)}
