"""The panels' layer: imgui draw data drawn into a texture kept between frames.

On a software rasteriser the panels (translucent windows full of text and plots) cost
about as much as the 3D view, yet most frames they show what they showed a moment ago.
:class:`PanelLayer` draws a frame of imgui draw data into a window-sized texture with
premultiplied alpha, only when the panels are rebuilt (the window's ``Ui`` decides
when), and :meth:`composite` blends it over the window every frame, one textured
rectangle per group of overlapping panels (on llvmpipe's fast 2D path). ``rects`` are the
panels' screen rectangles (pixels, y down) as last drawn, for telling whether the mouse
is over them.

The draw data is read duck-typed (imgui-bundle's ``ImDrawData``): nothing here imports
imgui.
"""

from __future__ import annotations

import ctypes
import math

import moderngl
import numpy as np

from realtime.render.quality import blit_texture, delete_blit_texture
from realtime.render.shaders import ShaderRegistry, set_uniforms

VERTEX_FORMAT = "2f 2f 4f1"  # imgui's ImDrawVert: position, uv, RGBA8 colour
VERTEX_BYTES = 20


class PanelLayer:
    """A window-sized premultiplied RGBA texture holding the panels as last drawn."""

    def __init__(self, ctx: moderngl.Context, registry: ShaderRegistry,
                 index_bytes: int = 2) -> None:
        self.ctx = ctx
        self.registry = registry
        self.index_bytes = int(index_bytes)
        self.size = (0, 0)
        self.texture: moderngl.Texture | None = None
        self._texture_name = 0
        self.fbo: moderngl.Framebuffer | None = None
        self.vbo = ctx.buffer(reserve=64 * 1024, dynamic=True)
        self.ibo = ctx.buffer(reserve=32 * 1024, dynamic=True)
        self._vaos: dict[str, tuple[moderngl.Program, moderngl.VertexArray]] = {}
        self._textures: dict[int, moderngl.Texture] = {}  # imgui's GL texture ids, wrapped
        self._filter = (moderngl.LINEAR, moderngl.LINEAR)
        self._filters: dict[int, tuple | None] = {}  # the filter each texture was last given
        self.rects: list[tuple[float, float, float, float]] = []
        # The rectangles ``composite`` blends (GL pixels, y up): the panels' rects in whole
        # pixels, overlapping ones merged so that no pixel is blended twice.
        self.blend_rects: list[tuple[int, int, int, int]] = []
        self.drawn = False  # something was drawn since the last resize

    def _vao(self, name: str, buffers: bool) -> moderngl.VertexArray:
        program = self.registry.get(name)
        held = self._vaos.get(name)
        if held is None or held[0] is not program:  # first use, or hot-reloaded
            if held is not None:
                held[1].release()
            content = [(self.vbo, VERTEX_FORMAT, "in_position", "in_uv", "in_color")] \
                if buffers else []
            vao = self.ctx.vertex_array(program, content, self.ibo if buffers else None,
                                        index_element_size=self.index_bytes)
            held = self._vaos[name] = (program, vao)
        return held[1]

    def _ensure(self, size: tuple[int, int]) -> None:
        size = (max(int(size[0]), 1), max(int(size[1]), 1))
        if size == self.size and self.texture is not None:
            return
        self._release_target()
        self.texture, self._texture_name = blit_texture(self.ctx, size)
        self.texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.fbo = self.ctx.framebuffer(self.texture)
        self.size = size
        self.drawn = False

    def _texture(self, glo: int) -> moderngl.Texture:
        tex = self._textures.get(glo)
        if tex is None:
            tex = self._textures[glo] = self.ctx.external_texture(glo, (1, 1), 4, 0, "f1")
            self._filters[glo] = None
        if self._filters[glo] != self._filter:
            tex.filter = self._filters[glo] = self._filter
        return tex

    def draw(self, draw_data, size: tuple[int, int], nearest: bool = False) -> None:
        """Draw one frame of imgui draw data into the texture (cleared first); ``size`` is
        the window's framebuffer in pixels (imgui's display size times its scale).

        ``nearest`` samples imgui's textures (the font atlas) without filtering: glyphs lie
        on whole pixels, so text looks the same, and a software rasteriser fills the
        panels in about two thirds of the time (anti-aliased plot lines lose a little).
        """
        self._ensure(size)
        self._filter = (moderngl.NEAREST, moderngl.NEAREST) if nearest else \
            (moderngl.LINEAR, moderngl.LINEAR)
        ctx = self.ctx
        width, height = self.size
        display = draw_data.display_size
        dw, dh = max(float(display.x), 1.0), max(float(display.y), 1.0)
        sx, sy = width / dw, height / dh  # framebuffer pixels per imgui unit (HiDPI: 2)
        self.fbo.use()
        ctx.viewport = (0, 0, width, height)
        self.fbo.clear(0.0, 0.0, 0.0, 0.0)
        ctx.enable_only(moderngl.BLEND)
        # Premultiplied over (the shader premultiplies): colour over, alpha accumulated as
        # coverage, a premultiplied result.
        ctx.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
        vao = self._vao("panels", True)
        set_uniforms(vao.program, u_display=(dw, dh), u_texture=0)
        rects = []
        for commands in draw_data.cmd_lists:
            vtx_count, idx_count = commands.vtx_buffer.size(), commands.idx_buffer.size()
            if not vtx_count or not idx_count:
                continue
            vertices = ctypes.string_at(commands.vtx_buffer.data_address(),
                                        vtx_count * VERTEX_BYTES)
            indices = ctypes.string_at(commands.idx_buffer.data_address(),
                                       idx_count * self.index_bytes)
            for buf, data in ((self.vbo, vertices), (self.ibo, indices)):
                if len(data) > buf.size:
                    buf.orphan(max(len(data), 2 * buf.size))
                buf.write(data)
            pos = np.frombuffer(vertices, np.float32).reshape(-1, 5)[:, :2]
            index = np.frombuffer(indices, np.uint16 if self.index_bytes == 2 else np.uint32)
            for command in commands.cmd_buffer:
                if not command.elem_count:
                    continue
                clip = command.clip_rect
                x0, y0, x1, y1 = clip.x * sx, clip.y * sy, clip.z * sx, clip.w * sy
                x0, y0 = max(x0, 0.0), max(y0, 0.0)
                x1, y1 = min(x1, float(width)), min(y1, float(height))
                if x1 <= x0 or y1 <= y0:
                    continue
                ctx.scissor = (int(x0), int(height - y1), int(x1 - x0), int(y1 - y0))
                self._texture(int(command.tex_ref.get_tex_id())).use(location=0)
                vao.render(moderngl.TRIANGLES, vertices=command.elem_count,
                           first=command.idx_offset)
                # What this command can cover: its vertices' bounds inside its clip rect.
                used = pos[index[command.idx_offset:command.idx_offset + command.elem_count]]
                lo, hi = used.min(axis=0), used.max(axis=0)
                rect = (max(float(lo[0]), clip.x), max(float(lo[1]), clip.y),
                        min(float(hi[0]), clip.z), min(float(hi[1]), clip.w))
                if rect[2] > rect[0] and rect[3] > rect[1]:
                    rects.append(rect)
        ctx.scissor = None
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        ctx.enable_only(moderngl.NOTHING)
        self.rects = rects
        self.blend_rects = _merged([(x0 * sx, y0 * sy, x1 * sx, y1 * sy)
                                    for x0, y0, x1, y1 in rects], width, height)
        self.drawn = True

    def covers(self, x: float, y: float) -> bool:
        """Whether a window point (imgui's units: pixels, y down) lies on a panel as last
        drawn."""
        return any(x0 <= x <= x1 and y0 <= y <= y1 for x0, y0, x1, y1 in self.rects)

    def ready(self, size: tuple[int, int]) -> bool:
        """Whether the texture holds panels drawn at this window size."""
        return self.drawn and self.size == (int(size[0]), int(size[1]))

    def composite(self, dest: moderngl.Framebuffer) -> None:
        """Blend the panels onto ``dest`` (premultiplied over): one textured rectangle per
        group of overlapping panels (``blend_rects``), none where no panel drew."""
        if self.texture is None or not self.drawn:
            return
        ctx = self.ctx
        dest.use()
        ctx.enable_only(moderngl.BLEND)
        ctx.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
        vao = self._vao("panels_over", False)
        self.texture.use(location=0)
        width, height = self.size
        for x, y, w, h in self.blend_rects:  # GL pixels, y up
            ctx.viewport = (x, y, w, h)
            set_uniforms(vao.program, u_panels=0,
                         u_rect=(x / width, y / height, w / width, h / height))
            vao.render(moderngl.TRIANGLES, vertices=6)
        ctx.viewport = (0, 0, width, height)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        ctx.enable_only(moderngl.NOTHING)

    def _release_target(self) -> None:
        if self.fbo is not None:
            if self.ctx.fbo is self.fbo:
                (self.ctx.screen or self.ctx.detect_framebuffer(0)).use()
            self.fbo.release()
            delete_blit_texture(self.texture, self._texture_name)
        self.fbo = self.texture = None
        self.size = (0, 0)

    def release(self) -> None:
        self._release_target()
        for _, vao in self._vaos.values():
            vao.release()
        self._vaos.clear()
        self._textures.clear()  # imgui owns those textures
        self._filters.clear()
        self.vbo.release()
        self.ibo.release()


def _merged(rects: list[tuple[float, float, float, float]], width: int, height: int
            ) -> list[tuple[int, int, int, int]]:
    """Rectangles (pixels, y down, x0 y0 x1 y1) grown to whole pixels, overlapping or
    touching ones merged into their bounds; returned as GL (x, y, w, h) with y up."""
    boxes = [[max(int(math.floor(x0)) - 1, 0), max(int(math.floor(y0)) - 1, 0),
              min(int(math.ceil(x1)) + 1, width), min(int(math.ceil(y1)) + 1, height)]
             for x0, y0, x1, y1 in rects]
    boxes = [b for b in boxes if b[2] > b[0] and b[3] > b[1]]
    merged = True
    while merged:
        merged = False
        out: list[list[int]] = []
        for box in boxes:
            for other in out:
                if box[0] <= other[2] and other[0] <= box[2] and box[1] <= other[3] \
                        and other[1] <= box[3]:
                    other[:] = [min(box[0], other[0]), min(box[1], other[1]),
                                max(box[2], other[2]), max(box[3], other[3])]
                    merged = True
                    break
            else:
                out.append(box)
        boxes = out
    return [(x0, height - y1, x1 - x0, y1 - y0) for x0, y0, x1, y1 in boxes]
