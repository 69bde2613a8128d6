"""The panels' layer: drawn into a texture kept between frames, composited on the 3D view.

The composite must look like drawing the panels straight onto the view (premultiplied
alpha), the window must show true colours through llvmpipe's fast 2D path (its form
``vec4(texture().rgb, 1.0)`` swaps red and blue on a BGRA texture), and the panels are
rebuilt on input and discrete changes but otherwise only at the tier's rate.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from contextlib import contextmanager
from dataclasses import dataclass, field

import moderngl
import numpy as np

from realtime.render.panels import PanelLayer
from realtime.render.shaders import ShaderRegistry
from tests.render_scenes import REPO, straight_scene


@dataclass
class _Vec:
    x: float
    y: float
    z: float = 0.0
    w: float = 0.0


class _Buffer:
    def __init__(self, array: np.ndarray) -> None:
        self.array = np.ascontiguousarray(array)

    def size(self) -> int:
        return len(self.array)

    def data_address(self) -> int:
        return self.array.ctypes.data


@dataclass
class _Command:
    clip_rect: _Vec
    elem_count: int
    idx_offset: int
    texture: int

    @property
    def tex_ref(self):
        return self

    def get_tex_id(self) -> int:
        return self.texture


@dataclass
class _List:
    vtx_buffer: _Buffer
    idx_buffer: _Buffer
    cmd_buffer: list = field(default_factory=list)


@dataclass
class _DrawData:
    """The shape of imgui's ImDrawData that PanelLayer reads."""

    display_size: _Vec
    cmd_lists: list


def _quads(rects: list[tuple[float, float, float, float]], rgba: list[tuple[int, ...]],
           texture: int, size: tuple[int, int]) -> _DrawData:
    """One imgui draw list of solid quads (pixels, y down), in order."""
    dtype = np.dtype([("pos", "f4", 2), ("uv", "f4", 2), ("col", "u1", 4)])
    verts = np.zeros(4 * len(rects), dtype)
    idx = []
    for q, ((x0, y0, x1, y1), color) in enumerate(zip(rects, rgba, strict=True)):
        verts["pos"][4 * q:4 * q + 4] = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        verts["uv"][4 * q:4 * q + 4] = 0.5
        verts["col"][4 * q:4 * q + 4] = color
        idx += [4 * q, 4 * q + 1, 4 * q + 2, 4 * q, 4 * q + 2, 4 * q + 3]
    clip = _Vec(0.0, 0.0, float(size[0]), float(size[1]))
    draw_list = _List(_Buffer(verts), _Buffer(np.array(idx, np.uint16)),
                      [_Command(clip, len(idx), 0, texture)])
    return _DrawData(_Vec(float(size[0]), float(size[1])), [draw_list])


@contextmanager
def _layer_on_view(gl: moderngl.Context, size: tuple[int, int]):
    """A panel layer, a white texture for its quads and a view framebuffer of ``size``:
    (white, layer, view, view texture), all released after."""
    white = gl.texture((1, 1), 4, bytes([255, 255, 255, 255]))
    registry = ShaderRegistry(gl)
    layer = PanelLayer(gl, registry)
    view_tex = gl.texture(size, 4)
    view = gl.framebuffer(view_tex)
    try:
        yield white, layer, view, view_tex
    finally:
        gl.detect_framebuffer(0).use()  # not the view: a released framebuffer stays bound
        layer.release()
        registry.release()
        view.release()
        view_tex.release()
        white.release()


def test_panels_composite_as_if_drawn_straight_onto_the_view(gl: moderngl.Context):
    """Two overlapping translucent quads over blue: the layer's composite equals blending
    them onto the view in order (so its alpha is coverage, not alpha squared)."""
    size = (64, 48)
    with _layer_on_view(gl, size) as (white, layer, view, view_tex):
        red, green = (255, 0, 0, 128), (0, 255, 0, 128)
        data = _quads([(8, 8, 40, 40), (24, 16, 56, 44)], [red, green], white.glo, size)
        layer.draw(data, size)
        view.use()
        view.clear(0.0, 0.0, 1.0, 1.0)
        layer.composite(view)
        image = np.frombuffer(view_tex.read(), np.uint8).reshape(size[1], size[0], 4)
        a = 128 / 255

        def at(x: int, y: int) -> np.ndarray:  # window pixels, y down
            return image[size[1] - 1 - y, x, :3].astype(float) / 255

        blue = np.array([0.0, 0.0, 1.0])
        only_red = a * np.array([1.0, 0, 0]) + (1 - a) * blue
        both = a * np.array([0, 1.0, 0]) + (1 - a) * only_red
        assert np.allclose(at(12, 12), only_red, atol=3 / 255)
        assert np.allclose(at(30, 30), both, atol=3 / 255), at(30, 30)
        assert np.allclose(at(60, 4), blue, atol=1 / 255), "no panel: the view unchanged"
        assert layer.covers(30, 30) and layer.covers(50, 40) and not layer.covers(4, 44)
        assert layer.ready(size) and not layer.ready((65, 48))


def test_the_composite_copies_opaque_rows_and_blends_only_the_panels_union(gl):
    """Side panels standing on an opaque bottom band (the timeline): the composite draws
    the union of the panels in disjoint pieces (not the 3D view between the side panels),
    and copying the band's rows without blending gives the picture blending them gives."""
    size = (96, 64)
    with _layer_on_view(gl, size) as (white, layer, view, view_tex):
        band = 20  # window rows at the bottom
        rects = [(0, 64 - band, 96, 64), (4, 8, 30, 50), (70, 30, 92, 50)]
        colours = [(40, 60, 80, 255), (200, 0, 0, 128), (0, 200, 0, 160)]
        lists = [_quads([r], [c], white.glo, size).cmd_lists[0]  # a draw list per panel
                 for r, c in zip(rects, colours, strict=True)]
        layer.draw(_DrawData(_Vec(float(size[0]), float(size[1])), lists), size)
        covered = np.zeros((size[1], size[0]), int)  # GL rows, y up
        for x, y, w, h in layer.blend_rects:
            covered[y:y + h, x:x + w] += 1
        assert covered.max() == 1, "a pixel drawn twice"
        assert covered[64 - 30, 50] == 0, "the view between the side panels is drawn"
        assert covered[:band].all() and covered[64 - 40, 10] and covered[64 - 40, 80]
        images = []
        for opaque in (0, band):
            view.use()
            view.clear(0.0, 0.0, 1.0, 1.0)
            view.clear(1.0, 1.0, 0.0, 1.0, viewport=(0, 0, 96, band))  # stale rows
            layer.composite(view, opaque_rows=opaque)
            images.append(np.frombuffer(view_tex.read(), np.uint8).reshape(64, 96, 4))
        assert np.array_equal(images[0][..., :3], images[1][..., :3])
        assert np.allclose(images[1][5, 50, :3], (40, 60, 80), atol=1)  # the band
        assert np.allclose(images[1][64 - 30, 50, :3], (0, 0, 255), atol=1)  # the view


WINDOW_SCRIPT = r"""
import json, sys
import numpy as np
from realtime.app.loop import App
from realtime.model.scene import load_scene
from realtime.render.context import open_window

now = [0.0]
def clock():
    now[0] += 0.005  # every read of the clock: 5 ms
    return now[0]

window = open_window(480, 360, "panels test", vsync=False)
app = App(window, load_scene(sys.argv[1]), clock=clock)
out = {"tier": app.scaled.governor.tier.name, "hz": app.scaled.governor.tier.panel_hz}
app.run(5, fixed_frame_dt=1 / 60)
ui = app.ui
start, t0 = ui.rebuilds, now[0]
app.run(30, fixed_frame_dt=1 / 60)
out["idle"] = ui.rebuilds - start
out["idle_s"] = now[0] - t0
start = ui.rebuilds
sink = app.events.sink
sink.mouse_callback(window.handle, 100.0, 100.0)
sink.mouse_button_callback(window.handle, 1, 1, 0)  # right button: no edit in the view
sink.mouse_button_callback(window.handle, 1, 0, 0)
app.run(3, fixed_frame_dt=1 / 60)
out["after_input"] = ui.rebuilds - start
app.run(2, fixed_frame_dt=1 / 60)
start = ui.rebuilds
app.set_mode("edit")
app.run(1, fixed_frame_dt=1 / 60)
out["after_mode"] = ui.rebuilds - start
app.screenshot(sys.argv[2] + "/shown.png")
out["rects"] = ui.layer.rects[:1]
app.state.show_ui = False
app.run(1, fixed_frame_dt=1 / 60)
app.screenshot(sys.argv[2] + "/hidden.png")
app.close()
window.close()
print(json.dumps(out))
"""


def test_window_panels_rebuild_on_input_and_show_true_colours(xvfb, tmp_path):
    from PIL import Image

    scene = straight_scene(tmp_path / "scene")
    env = {k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"}
    env.update(DISPLAY=xvfb, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, "-c", WINDOW_SCRIPT, str(scene), str(tmp_path)],
                          capture_output=True, text=True, cwd=REPO, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["tier"] == "software" and out["hz"] > 0
    # 30 idle frames: a few 10 Hz rebuilds, not one per frame.
    assert 1 <= out["idle"] <= out["idle_s"] * out["hz"] + 2 < 30, out
    assert out["after_input"] == 3, "the input's frame and two more (imgui's click)"
    assert out["after_mode"] == 1, "a change of mode rebuilds at once"
    shown = np.asarray(Image.open(tmp_path / "shown.png").convert("RGB"), float)
    hidden = np.asarray(Image.open(tmp_path / "hidden.png").convert("RGB"), float)
    sky = hidden[4, 240]  # the top middle of the window: sky, under no panel
    assert sky[2] > sky[0] + 10, f"the sky is blue, not orange: {sky}"
    assert np.abs(shown[4, 240] - sky).max() <= 2, "the composite leaves the view alone"
    x0, y0, x1, y1 = (int(v) for v in out["rects"][0])
    panel = (slice(y0 + 4, y1 - 4), slice(x0 + 4, x1 - 4))
    assert np.abs(shown[panel] - hidden[panel]).mean() > 10, "the panels are composited"


def test_panels_drawn_again_only_where_they_changed_equal_a_whole_redraw(gl: moderngl.Context):
    """A frame that moves one quad, recolours another and keeps the rest redraws only the
    tiles they touch, and the layer is then what drawing that frame from scratch gives."""
    size = (256, 128)
    white = gl.texture((1, 1), 4, bytes([255, 255, 255, 255]))
    registry = ShaderRegistry(gl)
    layers = [PanelLayer(gl, registry), PanelLayer(gl, registry)]
    try:
        grey, red, blue = (90, 90, 90, 200), (255, 0, 0, 128), (0, 0, 255, 160)
        kept = [(4, 4, 120, 60), (130, 8, 250, 120)]  # two translucent panels
        before = _quads([*kept, (10, 10, 30, 20), (140, 20, 150, 30)], [grey, grey, red, blue],
                        white.glo, size)
        after = _quads([*kept, (14, 10, 34, 20), (140, 20, 150, 30)],
                       [grey, grey, red, (0, 255, 0, 160)], white.glo, size)
        layers[0].draw(before, size)
        assert layers[0].dirty_rects == [(0, 0, *size)]  # the first draw is whole
        layers[0].draw(after, size)
        layers[1].draw(after, size)
        dirty = layers[0].dirty_rects
        assert 0 < sum(w * h for _, _, w, h in dirty) <= 0.25 * size[0] * size[1], dirty
        images = [np.frombuffer(layer.texture.read(), np.uint8) for layer in layers]
        assert np.array_equal(images[0], images[1])
        layers[0].draw(after, size)  # nothing changed: nothing drawn again
        assert layers[0].dirty_rects == []
        assert np.array_equal(np.frombuffer(layers[0].texture.read(), np.uint8), images[1])
    finally:
        for layer in layers:
            layer.release()
        registry.release()
        white.release()


HUD_SCRIPT = r"""
import json, sys
from realtime.app.loop import App
from realtime.model.scene import load_scene
from realtime.render.context import open_window

window = open_window(900, 600, "hud test", vsync=False)
app = App(window, load_scene(sys.argv[1]))
app.playback.playing = False
out = []
for f in range(0, app.playback.last_frame + 1, 6):
    app.playback.scrub(f)
    app.ui.input_seen = True
    app.run(2, fixed_frame_dt=1 / 60)  # (imgui sizes a window to fit on the next frame)
    x0, _, x1, _ = app.ui.window_rects["HUD"]
    out.append((x1 - x0, int(app.view.motions[0].limit_flags[f])))
app.close()
window.close()
print(json.dumps(out))
"""


def test_the_hud_does_not_narrow_when_its_limit_text_goes(xvfb):
    """Scrubbing the default scene's sedan through frames at and off its limits: the HUD
    widens for the longest text it has shown and stays that wide, so its left edge holds
    still."""
    env = {k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"}
    env.update(DISPLAY=xvfb, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, "-c", HUD_SCRIPT, str(REPO / "scenes" / "default")],
                          capture_output=True, text=True, cwd=REPO, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    widths = [w for w, _ in out]
    flags = [f for _, f in out]
    widest = widths.index(max(widths))
    assert len(set(flags[widest:])) > 2 and 0 in flags[widest:], "the text changes after"
    assert all(b >= a for a, b in zip(widths, widths[1:], strict=False)), widths
