"""The panels' layer: imgui draw data drawn into a texture kept between frames.

On a software rasteriser the panels (translucent windows full of text and plots) cost
about as much as the 3D view, yet most frames they show what they showed a moment ago.
:class:`PanelLayer` draws a frame of imgui draw data into a window-sized texture with
premultiplied alpha, only when the panels are rebuilt (the window's ``Ui`` decides
when) and then only where they changed, and :meth:`composite` blends it over the window
every frame, one textured rectangle per piece of their union (on llvmpipe's fast 2D
path). ``rects`` are the panels' screen rectangles (pixels, y down) as last drawn, for
telling whether the mouse is over them.

The draw data is read duck-typed (imgui-bundle's ``ImDrawData``): nothing here imports
imgui.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass, replace

import moderngl
import numpy as np

from realtime.render.quality import blit_texture, delete_blit_texture
from realtime.render.shaders import ShaderRegistry, set_uniforms

VERTEX_FORMAT = "2f 2f 4f1"  # imgui's ImDrawVert: position, uv, RGBA8 colour
VERTEX_BYTES = 20
DIRTY_TILE = 32  # pixels: what changed is drawn again in tiles this size
MAX_DIRTY_RECTS = 24  # more runs of changed tiles than this: the whole texture again
_VERTEX_WORDS = np.dtype([("a", "<u8"), ("b", "<u8"), ("c", "<u4")])  # an ImDrawVert's bytes
# Odd 64-bit multipliers: of a vertex's 3 words in its key, then of a triangle's 3 vertices.
_KEY_WEIGHTS = (np.arange(1, 9, dtype=np.uint64) * np.uint64(0x9E3779B97F4A7C15)
                | np.uint64(1))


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
        # The rectangles ``composite`` draws (GL pixels, y up): the union of the panels'
        # rects in whole pixels, as disjoint pieces, so that no pixel is blended twice.
        self.blend_rects: list[tuple[int, int, int, int]] = []
        self.drawn = False  # something was drawn since the last resize
        self._lists: list[_DrawnList] = []  # as last drawn, to find what changed
        self.dirty_rects: list[tuple[int, int, int, int]] = []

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
        """Draw one frame of imgui draw data into the texture; ``size`` is the window's
        framebuffer in pixels (imgui's display size times its scale).

        Only what changed since the last draw is drawn again: the triangles of this frame
        that the last one did not have (vertices, clip rectangle, texture and window order
        alike) and those it had that are gone mark tiles of ``DIRTY_TILE`` pixels; each run
        of them is cleared and drawn again from every command that reaches it, in order, so
        the texture is what a whole redraw gives. While driving, the numbers and the
        playhead change and most of the panels' pixels do not.

        ``nearest`` samples imgui's textures (the font atlas) without filtering: glyphs lie
        on whole pixels, so text looks the same, and a software rasteriser fills the
        panels in about two thirds of the time (anti-aliased plot lines lose a little).
        """
        self._ensure(size)
        filter_ = (moderngl.NEAREST, moderngl.NEAREST) if nearest else \
            (moderngl.LINEAR, moderngl.LINEAR)
        if filter_ != self._filter:
            self._filter, self.drawn = filter_, False
        ctx = self.ctx
        width, height = self.size
        display = draw_data.display_size
        dw, dh = max(float(display.x), 1.0), max(float(display.y), 1.0)
        sx, sy = width / dw, height / dh  # framebuffer pixels per imgui unit (HiDPI: 2)
        lists: list[_DrawnList] = []
        rects = []
        for order, commands in enumerate(draw_data.cmd_lists):
            vtx_count, idx_count = commands.vtx_buffer.size(), commands.idx_buffer.size()
            if not vtx_count or not idx_count:
                continue
            vertices = ctypes.string_at(commands.vtx_buffer.data_address(),
                                        vtx_count * VERTEX_BYTES)
            indices = ctypes.string_at(commands.idx_buffer.data_address(),
                                       idx_count * self.index_bytes)
            pos = np.frombuffer(vertices, np.float32).reshape(-1, 5)[:, :2]
            index = np.frombuffer(indices, np.uint16 if self.index_bytes == 2 else np.uint32)
            drawn: list[tuple] = []
            for command in commands.cmd_buffer:
                if not command.elem_count:
                    continue
                clip = command.clip_rect
                x0, y0, x1, y1 = clip.x * sx, clip.y * sy, clip.z * sx, clip.w * sy
                x0, y0 = max(x0, 0.0), max(y0, 0.0)
                x1, y1 = min(x1, float(width)), min(y1, float(height))
                if x1 <= x0 or y1 <= y0:
                    continue
                drawn.append(((x0, y0, x1, y1), (clip.x, clip.y, clip.z, clip.w),
                              int(command.tex_ref.get_tex_id()), command.idx_offset,
                              command.elem_count))
            held = self._lists[order] if order < len(self._lists) else None
            if held is not None and held.vertices == vertices and held.indices == indices \
                    and held.commands == drawn and held.scale == (sx, sy):
                lists.append(replace(held, changed=False))
            else:
                keys, boxes, covers = _list_keys(vertices, pos, index, drawn, order, (sx, sy))
                lists.append(_DrawnList(vertices, indices, drawn, keys, boxes, covers,
                                        scale=(sx, sy), changed=True,
                                        sorted_keys=np.sort(keys)))
            # What each command can cover: its triangles' bounds inside its clip rect.
            rects += lists[-1].covers
        dirty = self._dirty(lists)
        self._lists = lists
        self.fbo.use()
        ctx.viewport = (0, 0, width, height)
        if dirty == [(0, 0, width, height)]:  # a whole redraw
            self.fbo.clear(0.0, 0.0, 0.0, 0.0)
        else:
            for rect in dirty:
                self.fbo.clear(0.0, 0.0, 0.0, 0.0, viewport=rect)
        ctx.enable_only(moderngl.BLEND)
        # Premultiplied over (the shader premultiplies): colour over, alpha accumulated as
        # coverage, a premultiplied result.
        ctx.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
        vao = self._vao("panels", True)
        set_uniforms(vao.program, u_display=(dw, dh), u_texture=0)
        whole = dirty == [(0, 0, width, height)]
        for drawn_list in lists:
            draws, indices = self._draws(drawn_list, dirty, whole)
            if not draws:
                continue
            for buf, data in ((self.vbo, drawn_list.vertices), (self.ibo, indices)):
                if len(data) > buf.size:
                    buf.orphan(max(len(data), 2 * buf.size))
                buf.write(data)
            for tex, first, count, scissor in draws:
                self._texture(tex).use(location=0)
                ctx.scissor = scissor
                vao.render(moderngl.TRIANGLES, vertices=count, first=first)
        ctx.scissor = None
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        ctx.enable_only(moderngl.NOTHING)
        self.rects = rects
        self.blend_rects = _merged([(x0 * sx, y0 * sy, x1 * sx, y1 * sy)
                                    for x0, y0, x1, y1 in rects], width, height)
        self.drawn = True
        self.dirty_rects = dirty

    def _draws(self, drawn: _DrawnList, dirty: list[tuple[int, int, int, int]], whole: bool
               ) -> tuple[list[tuple[int, int, int, tuple]], bytes]:
        """What to draw of one list: (texture, first index, count, scissor) per draw, and
        the index buffer's bytes. A whole redraw draws each command in its clip rectangle;
        otherwise each command draws, in each dirty rectangle it reaches, only its
        triangles that reach it (in their order: the same pixels, a few times fewer
        vertices)."""
        height = self.size[1]
        if whole:
            return [(tex, first, count, cut[0]) for px, _, tex, first, count in drawn.commands
                    if (cut := _cut(px, height, dirty))], drawn.indices
        if not dirty or not drawn.commands:
            return [], b""
        dtype = np.uint16 if self.index_bytes == 2 else np.uint32
        index = np.frombuffer(drawn.indices, dtype)
        # Which triangles reach which dirty rectangle, all at once (T, R). A triangle's box
        # lies inside its command's clip, so one that reaches a scissor (the clip within a
        # rectangle) reaches that rectangle; one that reaches the rectangle only outside
        # the scissor is drawn but cut away.
        x, y, w, h = (np.array(v, float) for v in zip(*dirty, strict=True))
        boxes = drawn.boxes
        reach = ((boxes[:, 0, None] <= x + w) & (boxes[:, 2, None] >= x)
                 & (boxes[:, 1, None] <= height - y) & (boxes[:, 3, None] >= height - y - h))
        counts = [count // 3 for *_, count in drawn.commands]
        starts = np.cumsum([0, *counts[:-1]])
        hits = np.add.reduceat(reach, starts, axis=0) if len(reach) else reach  # (C, R)
        draws, parts, cursor = [], [], 0
        for c, (px, _, tex, first, count) in enumerate(drawn.commands):
            for r, scissor in _cut_indexed(px, height, dirty):
                if not count or not hits[c, r]:
                    continue
                start = starts[c]
                mask = reach[start:start + counts[c], r]
                part = index[first:first + count].reshape(-1, 3)[mask].ravel()
                draws.append((tex, cursor, len(part), scissor))
                parts.append(part)
                cursor += len(part)
        return draws, (np.concatenate(parts).tobytes() if parts else b"")

    def _dirty(self, lists: list[_DrawnList]) -> list[tuple[int, int, int, int]]:
        """GL rectangles (x, y, w, h) to draw again: runs of the tiles that the triangles
        which came or went since the last draw touch; the whole texture after a resize, a
        change in the number of windows, or where most of it changed."""
        width, height = self.size
        whole = [(0, 0, width, height)]
        if not self.drawn or len(lists) != len(self._lists):
            return whole
        changed = [np.zeros((0, 4))]
        for now, before in zip(lists, self._lists, strict=True):
            if now.changed:
                changed.append(now.boxes[~_found(now.keys, before.sorted_keys)])
                changed.append(before.boxes[~_found(before.keys, now.sorted_keys)])
        dirty = _tile_runs(np.concatenate(changed), width, height)
        area = sum(w * h for _, _, w, h in dirty)
        if len(dirty) > MAX_DIRTY_RECTS or area > 0.5 * width * height:
            return whole
        return dirty

    def covers(self, x: float, y: float) -> bool:
        """Whether a window point (imgui's units: pixels, y down) lies on a panel as last
        drawn."""
        return any(x0 <= x <= x1 and y0 <= y <= y1 for x0, y0, x1, y1 in self.rects)

    def ready(self, size: tuple[int, int]) -> bool:
        """Whether the texture holds panels drawn at this window size."""
        return self.drawn and self.size == (int(size[0]), int(size[1]))

    def composite(self, dest: moderngl.Framebuffer, opaque_rows: int = 0) -> None:
        """Blend the panels onto ``dest`` (premultiplied over) where they drew: one textured
        rectangle per piece of their union (``blend_rects``). ``opaque_rows``: window rows
        at the bottom where the panels are opaque (the timeline), copied there without
        blending (a copy costs a software rasteriser less than a blend)."""
        if self.texture is None or not self.drawn:
            return
        ctx = self.ctx
        dest.use()
        vao = self._vao("panels_over", False)
        self.texture.use(location=0)
        width, height = self.size
        opaque_rows = min(max(int(opaque_rows), 0), height)
        copied, blended = [], []
        for x, y, w, h in self.blend_rects:  # GL pixels, y up
            cut = min(max(opaque_rows - y, 0), h)
            if cut:
                copied.append((x, y, w, cut))
            if h > cut:
                blended.append((x, y + cut, w, h - cut))
        ctx.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
        for pieces, flags in ((copied, moderngl.NOTHING), (blended, moderngl.BLEND)):
            ctx.enable_only(flags)
            for x, y, w, h in pieces:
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


@dataclass(frozen=True)
class _DrawnList:
    """One imgui draw list as last drawn: its bytes, its commands (framebuffer clip, imgui
    clip, texture, first index, count), a key and framebuffer box (x0, y0, x1, y1, y
    down) per triangle, and what each command can cover (imgui units, y down)."""

    vertices: bytes
    indices: bytes
    commands: list[tuple]
    keys: np.ndarray
    boxes: np.ndarray
    covers: list[tuple[float, float, float, float]]
    scale: tuple[float, float]  # framebuffer pixels per imgui unit the boxes were made at
    changed: bool
    sorted_keys: np.ndarray  # keys, sorted: what another draw's keys are looked up in


def _list_keys(vertices: bytes, pos: np.ndarray, index: np.ndarray, commands: list[tuple],
               order: int, scale: tuple[float, float]
               ) -> tuple[np.ndarray, np.ndarray, list[tuple[float, float, float, float]]]:
    """Keys (T,) of a list's triangles, from their vertices (position, uv, colour), their
    command's clip rectangle and texture and the list's place in the order (a window
    brought to the front is drawn again where it overlaps others); their boxes (T, 4)
    inside the clip, in framebuffer pixels; and per command the bounds of its triangles
    inside its clip (imgui units), where it has any."""
    counts = np.array([count // 3 for *_, count in commands], np.int64)
    if not counts.sum():
        return np.zeros(0, np.uint64), np.zeros((0, 4)), []
    words = np.frombuffer(vertices, _VERTEX_WORDS)  # a vertex's 20 bytes as 8 + 8 + 4
    vertex_key = (words["a"] * _KEY_WEIGHTS[0] + words["b"] * _KEY_WEIGHTS[1]
                  + words["c"].astype(np.uint64) * _KEY_WEIGHTS[2])
    tri = np.concatenate([index[first:first + 3 * n] for (*_, first, _), n
                          in zip(commands, counts.tolist(), strict=True)]).reshape(-1, 3)
    salts = np.array([hash((clip, tex, order)) & 0xFFFFFFFFFFFF
                      for _, clip, tex, _, _ in commands], np.uint64)
    keys = (vertex_key[tri] * _KEY_WEIGHTS[5:8]).sum(axis=1, dtype=np.uint64) \
        ^ np.repeat(salts, counts)
    clips = np.repeat(np.array([clip for _, clip, *_ in commands], float), counts, axis=0)
    # Each triangle's bounds inside its clip (three corners compared pairwise: a
    # reduction along an axis of three costs numpy several times more).
    c0, c1, c2 = pos[tri[:, 0]], pos[tri[:, 1]], pos[tri[:, 2]]
    units = np.empty((len(tri), 4))
    np.maximum(np.minimum(np.minimum(c0, c1), c2), clips[:, :2], out=units[:, :2])
    np.minimum(np.maximum(np.maximum(c0, c1), c2), clips[:, 2:], out=units[:, 2:])
    kept = counts > 0
    starts = (np.cumsum(counts) - counts)[kept]
    bounds = np.concatenate([np.minimum.reduceat(units[:, :2], starts, axis=0),
                             np.maximum.reduceat(units[:, 2:], starts, axis=0)], axis=1)
    covers = [(x0, y0, x1, y1) for x0, y0, x1, y1 in bounds.tolist() if x1 > x0 and y1 > y0]
    return keys, units * np.array([*scale, *scale]), covers


def _found(keys: np.ndarray, sorted_keys: np.ndarray) -> np.ndarray:
    """Which keys are among ``sorted_keys`` (a binary search each: a few times quicker
    than ``np.isin`` on a few thousand 64-bit keys)."""
    if not len(sorted_keys):
        return np.zeros(len(keys), dtype=bool)
    at = np.minimum(np.searchsorted(sorted_keys, keys), len(sorted_keys) - 1)
    return sorted_keys[at] == keys


def _tile_runs(boxes: np.ndarray, width: int, height: int) -> list[tuple[int, int, int, int]]:
    """GL rectangles (x, y, w, h) covering the ``DIRTY_TILE`` tiles that boxes (pixels, y
    down, x0 y0 x1 y1) touch: runs of tiles along each row, runs of rows with the same
    columns merged."""
    boxes = boxes[(boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])]
    if not len(boxes):
        return []
    tile = DIRTY_TILE
    nx, ny = -(-width // tile), -(-height // tile)
    x0 = np.clip(np.floor(boxes[:, 0] - 1) // tile, 0, nx - 1).astype(int)
    y0 = np.clip(np.floor(boxes[:, 1] - 1) // tile, 0, ny - 1).astype(int)
    x1 = np.clip(np.ceil(boxes[:, 2] + 1) // tile, 0, nx - 1).astype(int) + 1
    y1 = np.clip(np.ceil(boxes[:, 3] + 1) // tile, 0, ny - 1).astype(int) + 1
    flat = np.concatenate([y0 * (nx + 1) + x0, y0 * (nx + 1) + x1, y1 * (nx + 1) + x0,
                           y1 * (nx + 1) + x1])
    marks = np.bincount(flat, np.repeat([1.0, -1.0, -1.0, 1.0], len(x0)), (ny + 1) * (nx + 1))
    tiles = marks.reshape(ny + 1, nx + 1).cumsum(axis=0).cumsum(axis=1)[:ny, :nx] > 0.5
    step = np.diff(np.pad(tiles, ((0, 0), (1, 1))).astype(np.int8), axis=1)
    rows_on, cols_on = np.nonzero(step == 1)  # row by row, in order along each row
    cols_off = np.nonzero(step == -1)[1]
    by_row: dict[int, set[tuple[int, int]]] = {}
    for row, c0, c1 in zip(rows_on.tolist(), cols_on.tolist(), cols_off.tolist(), strict=True):
        by_row.setdefault(row, set()).add((c0, c1))
    open_runs: dict[tuple[int, int], int] = {}  # (first, end column) -> first row
    spans: list[tuple[int, int, int, int]] = []  # columns and rows, tiles, y down
    for row in sorted({*by_row, *(r + 1 for r in by_row)}):
        runs = by_row.get(row, set())
        for run in [r for r in open_runs if r not in runs]:
            spans.append((run[0], run[1], open_runs.pop(run), row))
        for run in runs:
            open_runs.setdefault(run, row)
    out = []
    for c0, c1, r0, r1 in spans:
        px0, px1 = c0 * tile, min(c1 * tile, width)
        py0, py1 = r0 * tile, min(r1 * tile, height)
        out.append((px0, height - py1, px1 - px0, py1 - py0))
    return out


def _cut(clip: tuple[float, float, float, float], height: int,
         dirty: list[tuple[int, int, int, int]]) -> list[tuple[int, int, int, int]]:
    """GL scissors (x, y, w, h) of a command's clip rectangle (pixels, y down) inside each
    dirty rectangle it meets."""
    return [scissor for _, scissor in _cut_indexed(clip, height, dirty)]


def _cut_indexed(clip: tuple[float, float, float, float], height: int,
                 dirty: list[tuple[int, int, int, int]]
                 ) -> list[tuple[int, tuple[int, int, int, int]]]:
    """:func:`_cut`'s scissors, each with the index of its dirty rectangle."""
    x0, y0 = int(clip[0]), int(height - clip[3])
    x1, y1 = x0 + int(clip[2] - clip[0]), y0 + int(clip[3] - clip[1])
    out = []
    for r, (x, y, w, h) in enumerate(dirty):
        a0, b0, a1, b1 = max(x0, x), max(y0, y), min(x1, x + w), min(y1, y + h)
        if a1 > a0 and b1 > b0:
            out.append((r, (a0, b0, a1 - a0, b1 - b0)))
    return out


def _merged(rects: list[tuple[float, float, float, float]], width: int, height: int
            ) -> list[tuple[int, int, int, int]]:
    """The union of rectangles (pixels, y down, x0 y0 x1 y1), each grown to whole pixels,
    as disjoint rectangles, GL (x, y, w, h) with y up: bands between the boxes' top and
    bottom edges, each cut where no box covers it, bands of the same spans joined. No
    pixel is blended twice, nor one between panels (a group's bounds would take in the
    3D view between the side panels and the timeline)."""
    boxes = [(max(int(math.floor(x0)) - 1, 0), max(int(math.floor(y0)) - 1, 0),
              min(int(math.ceil(x1)) + 1, width), min(int(math.ceil(y1)) + 1, height))
             for x0, y0, x1, y1 in rects]
    boxes = [b for b in boxes if b[2] > b[0] and b[3] > b[1]]
    edges = sorted({b[1] for b in boxes} | {b[3] for b in boxes})
    bands: list[list] = []  # [top, bottom, spans]
    for top, bottom in zip(edges, edges[1:], strict=False):
        spans: list[list[int]] = []
        for x0, x1 in sorted((b[0], b[2]) for b in boxes if b[1] <= top and b[3] >= bottom):
            if spans and x0 <= spans[-1][1]:
                spans[-1][1] = max(spans[-1][1], x1)
            else:
                spans.append([x0, x1])
        if bands and bands[-1][1] == top and bands[-1][2] == spans:
            bands[-1][1] = bottom
        elif spans:
            bands.append([top, bottom, spans])
    return [(x0, height - y1, x1 - x0, y1 - y0) for y0, y1, spans in bands
            for x0, x1 in spans]
