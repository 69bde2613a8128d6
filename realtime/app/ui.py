"""Panels, timeline and HUD of the window program (imgui-bundle + ImPlot, glfw backend).

The panels read a :class:`UiView` (a read-only picture of the program's state) and return
requests: :class:`realtime.app.actions.Request` for program actions and
:class:`realtime.app.viewport.PanelEdit` for edits. They never change the program
themselves, and they never see a key press unless one of their text fields has the
keyboard (:mod:`realtime.app.events` routes the keys), so hotkeys work the same with the
panels hidden (H) or absent (``--no-ui``).

The panels are drawn into a texture kept between frames
(:class:`realtime.render.panels.PanelLayer`) that the 3D view's last pass composites. They
are rebuilt on any input that reaches them (a key in a text field, a click, the wheel, the
mouse moving over them), for two frames after it (imgui spreads a click over two), when a
discrete part of the view changes (mode, selection, message, question...), and otherwise
at the quality tier's ``panel_hz`` but at most every third frame (every frame where the
rate is 0), so on a software rasteriser the HUD's numbers and the playhead move at 10 Hz
while the 3D view runs at its own rate.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from realtime.app import edit
from realtime.app.actions import Act, Request
from realtime.app.events import EventQueue
from realtime.app.rigpanel import rig_panel
from realtime.app.timeline import Timeline
from realtime.model.bounds import DEFAULT_EASE
from realtime.model.conventions import KMH
from realtime.model.motion import LIMIT_NAMES, LIMIT_STEER, Motion
from realtime.render.overlays import FEASIBLE_COLOR, INTENT_COLOR, LIMIT_COLOR

if TYPE_CHECKING:
    from realtime.app.loop import App
    from realtime.render.context import Window

FONT_SIZE = 16.0
LIMIT_RGBA = (*LIMIT_COLOR[:3], 1.0)  # the legend shows the overlay colours, opaque
INTENT_RGBA = (*INTENT_COLOR[:3], 1.0)
FEASIBLE_RGBA = (*FEASIBLE_COLOR[:3], 1.0)
REC_RGBA = (1.0, 0.25, 0.25, 1.0)  # recording: the HUD line and the keys it fits
LATE_S = 0.05  # a key reached later than this is reported late
MISS_M = 0.25  # a key passed farther than this is reported missed
MESSAGE_H = 26.0  # the message strip between the panels and the timeline (imgui units)
PANEL_MARGIN = 12.0  # panels' distance from the window's edges
LABEL_GAP = 12.0  # a late key's label begins this far right (or left) of its key
LABEL_RISE = 20.0  # ... its top this far above the key
LABEL_PAD = 3.0  # the least room between two labels
LABEL_ROWS = 10  # rows a label may move up or down to find room (then the other side)
LIMIT_HELP = {
    "speed": "at the rig's top speed", "steer": "at full steering lock",
    "steer_rate": "steering as fast as the rig can turn", "accel": "at full acceleration",
    "brake": "braking as hard as the rig can",
}


def _font_path() -> Path:
    import imgui_bundle

    return Path(imgui_bundle.__file__).parent / "assets" / "fonts" / "DroidSans.ttf"


def limit_names(flags: int) -> list[str]:
    return [name for bit, name in enumerate(LIMIT_NAMES) if int(flags) & (1 << bit)]


def late_keys(motion: Motion) -> list[tuple[int, float, float]]:
    """(key, lateness s, miss m) of the keys reached late or missed."""
    return [(r.index, r.lateness, r.miss) for r in motion.key_report
            if r.lateness > LATE_S or r.miss > MISS_M]


Rect = tuple[float, float, float, float]  # x0, y0, x1, y1 (pixels, y down)


def _overlap(a: Rect, b: Rect) -> float:
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    return w * h if w > 0 and h > 0 else 0.0


def place_labels(anchors: list[tuple[float, float]], sizes: list[tuple[float, float]],
                 bounds: Rect, obstacles: tuple[Rect, ...] = ()) -> list[Rect]:
    """Rectangles for labels beside their anchors (keys on screen) such that none overlaps
    another or an obstacle (a panel), in order: each goes right of its anchor, its top
    ``LABEL_RISE`` above it, where that is free; else one row (its height) further down,
    up, two down, ... up to ``LABEL_ROWS``, then the same left of the anchor; it stays
    within ``bounds`` (the 3D view above the timeline). Where nothing is free, the place
    that overlaps least."""
    placed: list[Rect] = list(obstacles)
    out: list[Rect] = []
    bx0, by0, bx1, by1 = bounds
    for (ax, ay), (w, h) in zip(anchors, sizes, strict=True):
        step = h + LABEL_PAD
        best: tuple[float, Rect] | None = None
        for side in (1, -1):
            x = ax + LABEL_GAP if side > 0 else ax - LABEL_GAP - w
            x = min(max(x, bx0), bx1 - w)
            for n in range(2 * LABEL_ROWS + 1):
                rows = (n + 1) // 2 * (1 if n % 2 else -1)  # 0, +1, -1, +2, -2, ...
                y = min(max(ay - LABEL_RISE + rows * step, by0), by1 - h)
                rect = (x, y, x + w, y + h)
                padded = (x - LABEL_PAD, y - LABEL_PAD, x + w + LABEL_PAD, y + h + LABEL_PAD)
                cost = sum(_overlap(padded, other) for other in placed)
                if best is None or cost < best[0]:
                    best = (cost, rect)
                if cost == 0.0:
                    break
            if best is not None and best[0] == 0.0:
                break
        assert best is not None
        placed.append(best[1])
        out.append(best[1])
    return out


# the question dialog per question: title, text, and its yes (Y) and no (N) buttons
QUESTIONS = {
    "quit": ("Unsaved changes", "{take} has unsaved changes.", "Save and quit (Y)",
             "Quit without saving (N)"),
    "recording": ("Recover the recording?", "An unfinished recording of {take} was found\n"
                  "(the program did not close normally).", "Recover it as a new take (Y)",
                  "Discard it (N)"),
    "recover": ("Recover unsaved work?", "An autosave of {take} is newer than the file\n"
                "(the program did not close normally).", "Recover it (Y)", "Discard it (N)"),
}


@dataclass(frozen=True)
class UiView:
    """What the panels may read: a snapshot of the program, no handles to change it."""

    scene_name: str
    names: tuple[str, ...]
    colors: tuple[tuple[float, float, float], ...]
    doc: edit.Document  # the history's document (what edits are built against)
    shown: edit.Document  # what is on screen (a drag's preview included)
    motions: tuple[Motion, ...]
    selected: int
    selected_keys: frozenset[int]
    mode: str
    time: float
    frame: int
    last_frame: int
    fps: float
    playing: bool
    loop: bool
    rate: float
    play_range: tuple[float, float] | None
    camera: str
    scene_cameras: tuple[str, ...]
    scene_camera: int
    show_paths: bool
    show_keys: bool
    frame_rate: float
    live: dict | None
    throttle: float
    brake: float
    gamepad: str | None
    shader_errors: dict
    undo_label: str | None
    redo_label: str | None
    dirty: bool
    question: str | None
    message: str
    box: tuple | None
    dragging: str | None
    grip: float
    take_name: str
    key_labels: tuple[tuple[float, float, str], ...] = ()  # late keys: pixel and text
    view_quality: str = ""  # the 3D view's internal resolution and tier
    sim_ratio: float = 1.0  # simulated time per wall-clock time
    keeps_up: bool = True  # False: frames are so slow that time runs below real time
    record_status: str = ""  # count-down, or recording time, keys and error
    record_speed: float = 1.0  # slow-motion recording: 1, 0.5 or 0.25
    takes: tuple[tuple[int, str, int, str], ...] = ()  # selected track: number, source, keys
    active_take: int | None = None
    drag_status: str = ""  # "grab along X  5 m" while a drag goes on
    mouse: tuple[float, float] = (0.0, 0.0)


    @classmethod
    def of(cls, app: App) -> UiView:
        live = None
        if app.live is not None:
            car = app.live
            live = {"speed": car.speed, "steer": car.steer, "flags": car.limit_flags,
                    "reverse": car.reverse, "max_steer": car.limits.max_steer,
                    "wheelbase": car.limits.wheelbase}
        cams = app.cameras
        op = app.viewport.op
        return cls(
            scene_name=app.scene.name, names=tuple(t.name for t in app.scene.tracks),
            colors=tuple(tuple(t.color) for t in app.scene.tracks), doc=app.history.doc,
            shown=app.shown_doc, motions=tuple(app.view.motions), selected=app.state.selected,
            selected_keys=app.state.selected_keys, mode=app.state.mode,
            time=app.playback.time, frame=app.playback.frame,
            last_frame=app.playback.last_frame, fps=app.playback.fps,
            playing=app.playback.playing, loop=app.playback.loop, rate=app.playback.rate,
            play_range=app.playback.range, camera=cams.mode,
            scene_cameras=tuple(c.name for c in cams.scene_cameras),
            scene_camera=cams.scene_index, show_paths=app.state.show_paths,
            show_keys=app.state.show_keys, frame_rate=app.state.fps, live=live,
            throttle=app.controls.throttle, brake=app.controls.brake,
            gamepad=app.poller.gamepad_name, shader_errors=dict(app.view.renderer.shaders.errors),
            undo_label=app.history.undo_label, redo_label=app.history.redo_label,
            dirty=app.dirty, question=app.state.question, message=app.state.message,
            box=app.viewport.box, dragging=None if op is None else op.kind,
            grip=app.live.settings.lateral_grip if app.live is not None else math.inf,
            take_name=app.scene.take_path.name, key_labels=_key_labels(app),
            drag_status=app.viewport.status,
            mouse=(app.viewport.mouse.x, app.viewport.mouse.y),
            view_quality=app.scaled.describe(), sim_ratio=app.sim_clock.ratio,
            keeps_up=app.sim_clock.keeps_up,
            record_status=app.recorder.status(), record_speed=app.recorder.time_scale,
            takes=tuple((r.take, r.source, len(r.keys), r.note)
                        for r in app.shown_doc.tracks[app.state.selected].takes),
            active_take=app.shown_doc.tracks[app.state.selected].active_take,
        )


def _signature(view: UiView, panels: bool) -> tuple:
    """The discrete part of what the panels show: a change rebuilds them at once (the late
    keys' labels by their text: where they sit follows the camera at the panel rate)."""
    return (panels, view.mode, view.selected, view.selected_keys, view.question, view.message,
            view.dirty, view.undo_label, view.redo_label, view.show_paths, view.show_keys,
            view.camera, view.scene_camera, view.playing, view.loop, view.rate, view.play_range,
            view.active_take, view.takes, view.box, view.dragging, view.drag_status,
            tuple(view.shader_errors), view.names, id(view.shown), view.live is None,
            view.keeps_up, view.gamepad, tuple(text for _, _, text in view.key_labels))


class _InputSink:
    """The imgui backend's input callbacks, noting for :class:`Ui` that the panels got input
    (a mouse move counts when it is over a panel, leaves one, or drags)."""

    def __init__(self, ui: Ui) -> None:
        self.ui = ui
        self.backend = ui.backend

    def keyboard_callback(self, window, key, scancode, action, mods) -> None:
        self.ui.input_seen = True
        self.backend.keyboard_callback(window, key, scancode, action, mods)

    def char_callback(self, window, char) -> None:
        self.ui.input_seen = True
        self.backend.char_callback(window, char)

    def mouse_callback(self, window, x, y) -> None:
        ui = self.ui
        on_panel = ui.on_panel(x, y)
        if on_panel or ui.mouse_on_panel or ui.buttons:
            ui.input_seen = True
        ui.mouse, ui.mouse_on_panel = (float(x), float(y)), on_panel
        self.backend.mouse_callback(window, x, y)

    def mouse_button_callback(self, window, button, action, mods) -> None:
        import glfw

        ui = self.ui
        ui.input_seen = True
        ui.buttons = ui.buttons | {button} if action == glfw.PRESS else ui.buttons - {button}
        self.backend.mouse_button_callback(window, button, action, mods)

    def scroll_callback(self, window, x, y) -> None:
        self.ui.input_seen = True
        self.backend.scroll_callback(window, x, y)

    def cursor_enter_callback(self, window, entered) -> None:
        """The mouse left the window: imgui hears it is nowhere (no hover stays drawn)."""
        ui = self.ui
        if entered:
            return
        ui.input_seen = True
        ui.mouse, ui.mouse_on_panel = (-1.0, -1.0), False
        ui.imgui.get_io().add_mouse_pos_event(-math.inf, -math.inf)

    def resize_callback(self, window, width, height) -> None:
        self.ui.input_seen = True
        self.ui.window_size = (int(width), int(height))
        self.backend.resize_callback(window, width, height)


class Ui:
    """imgui context, its glfw backend (input, textures), the program's panels and the
    texture they are drawn into (``layer``)."""

    SETTLE_FRAMES = 2  # rebuilds after an input: imgui spreads a click over two frames
    # Without input or a discrete change, at most every third frame: on a slow machine the
    # panels' own cost would otherwise come back whole once frames outlast 1 / rate.
    MIN_FRAMES = 3

    def __init__(self, window: Window, events: EventQueue, registry=None,
                 clock=time.perf_counter) -> None:
        import glfw
        from imgui_bundle import imgui, implot
        from imgui_bundle.python_backends.glfw_backend import GlfwRenderer

        from realtime.render.panels import PanelLayer
        from realtime.render.shaders import ShaderRegistry

        self.imgui, self.implot = imgui, implot
        imgui.create_context()
        implot.create_context()
        io = imgui.get_io()
        io.set_ini_filename("")  # no imgui.ini next to the user's files
        # imgui spreads a press and release of one frame over two (clicks work at low frame
        # rates); hotkeys do not go through imgui, so a burst of them is never trickled.
        io.config_flags &= ~imgui.ConfigFlags_.nav_enable_keyboard
        font = _font_path()
        if font.exists():
            io.fonts.add_font_from_file_ttf(str(font), FONT_SIZE)
        imgui.style_colors_dark()
        style = imgui.get_style()
        style.window_rounding = 6.0
        style.frame_rounding = 4.0
        self.backend = GlfwRenderer(window.handle, attach_callbacks=False)
        self.window = window
        # The window's size in imgui's units, kept from resize events (``_begin_frame``).
        self.window_size = tuple(int(v) for v in glfw.get_window_size(window.handle))
        self._frame_at = 0.0  # glfw time of the last rebuild
        self.clock = clock  # seconds; the panel rate is judged on it
        self._owns_registry = registry is None
        self.registry = registry if registry is not None else ShaderRegistry(window.ctx)
        self.layer = PanelLayer(window.ctx, self.registry, index_bytes=imgui.INDEX_SIZE)
        self.input_seen = True  # input reached the panels since the last rebuild
        self.mouse: tuple[float, float] = (-1.0, -1.0)
        self.mouse_on_panel = False
        self.buttons: frozenset[int] = frozenset()
        self.rebuilds = 0  # panel rebuilds so far (each one an imgui frame)
        self.covered_rows = 0  # window rows at the bottom the panels cover opaquely
        # Where each panel is, as last rebuilt (imgui units, y down): the mouse is over the
        # panels there (the layer's drawn bounds also hold the overlays drawn on the view).
        self.window_rects: dict[str, Rect] = {}
        self._last_rects: dict[str, Rect] = {}
        self.labels: list[dict] = []  # the late keys' labels as last laid out
        self._settle = 0
        self._frames_since = 0  # frames since the last rebuild
        # The HUD's widest yet: it never narrows, so its left edge holds still while its
        # numbers and limit text change (and the panels are not drawn again around it).
        self._hud_width = 0.0
        self._signature: tuple | None = None
        self._built_at = -math.inf
        self._built_mouse = self.mouse
        events.attach(_InputSink(self), self.text_focus, self.wants_mouse)
        self.timeline = Timeline(imgui, implot)
        self._rig_path = ""

    def text_focus(self) -> bool:
        """A text field has the keyboard (it gets the keys; hotkeys wait)."""
        return bool(self.imgui.get_io().want_text_input)

    def on_panel(self, x: float, y: float) -> bool:
        """(x, y) lies on a panel as last rebuilt (not on what is drawn over the 3D view:
        key labels, the message, a drag's status)."""
        return any(x0 <= x <= x1 and y0 <= y <= y1
                   for x0, y0, x1, y1 in self.window_rects.values())

    def wants_mouse(self) -> bool:
        """The mouse is over a panel (or imgui, as last rebuilt there, holds it: a popup)."""
        if self.on_panel(*self.mouse):
            return True
        fresh = self._built_mouse == self.mouse or bool(self.buttons)
        return fresh and bool(self.imgui.get_io().want_capture_mouse)

    # -- one frame ----------------------------------------------------------------------

    def due(self, view: UiView, panels: bool, size: tuple[int, int], rate_hz: float,
            now: float) -> bool:
        """Whether this frame rebuilds the panels (see the module's docstring)."""
        return (rate_hz <= 0 or self.input_seen or self._settle > 0
                or not self.layer.ready(size) or self.text_focus()
                or _signature(view, panels) != self._signature
                or (now - self._built_at >= 1.0 / rate_hz
                    and self._frames_since >= self.MIN_FRAMES))

    def draw(self, view: UiView, panels: bool = True, size: tuple[int, int] | None = None,
             rate_hz: float = 0.0, nearest: bool = False) -> list[Any]:
        """Rebuild the panels (or only the question and messages when hidden) into the
        layer when due; return the requests of a rebuild (none on other frames).

        ``size`` is the window's framebuffer (default: the window's now); ``rate_hz`` the
        rebuild rate without input (0: every frame); ``nearest``: the layer samples the
        font atlas unfiltered (the software tier).
        """
        size = tuple(size) if size is not None else tuple(self.window.framebuffer_size)
        now = self.clock()
        self._frames_since += 1
        if not self.due(view, panels, size, rate_hz, now):
            return []
        self._frames_since = 0
        if self.input_seen:
            self._settle = self.SETTLE_FRAMES
        else:
            self._settle = max(self._settle - 1, 0)
        self.input_seen = False
        self._signature, self._built_at, self._built_mouse = \
            _signature(view, panels), now, self.mouse
        self.rebuilds += 1
        imgui = self.imgui
        self._begin_frame()
        imgui.new_frame()
        out: list[Any] = []
        if self.window_rects:  # where the panels were (kept while they are hidden)
            self._last_rects = self.window_rects
        self.window_rects = {}
        if panels:
            self._hud(view)
            self._scene_panel(view, out)
            self._vehicle_panel(view, out)
            self.timeline.draw(view, out)
            width, height = self.window_size
            self.window_rects["Timeline"] = (0.0, height - Timeline.HEIGHT, float(width),
                                             float(height))
        self._question(view, out)
        self._overlay(view, panels)
        imgui.render()
        self.backend._update_textures()  # the font atlas (imgui asks the backend for it)
        data = imgui.get_draw_data()
        self.layer.draw(data, size, nearest=nearest)
        # The timeline is opaque to its edges: the 3D view need not be drawn under it.
        self.covered_rows = int(Timeline.HEIGHT * size[1] / max(float(data.display_size.y),
                                                                1.0)) if panels else 0
        return out

    def _note(self, name: str) -> None:
        """Keep where the current window is (``window_rects``)."""
        pos, size = self.imgui.get_window_pos(), self.imgui.get_window_size()
        self.window_rects[name] = (pos.x, pos.y, pos.x + size.x, pos.y + size.y)

    def _begin_frame(self) -> None:
        """What the glfw backend's ``process_inputs`` sets (display size, framebuffer
        scale, time since the last frame), from the sizes kept from resize events rather
        than asked of the X server (two round trips a rebuild)."""
        import glfw

        io = self.imgui.get_io()
        width, height = self.window_size
        fb_width, fb_height = self.window.framebuffer_size
        io.display_size = self.imgui.ImVec2(float(width), float(height))
        io.display_framebuffer_scale = self.imgui.ImVec2(
            *((fb_width / width, fb_height / height) if width > 0 and height > 0 else (1.0, 1.0)))
        now = glfw.get_time()
        io.delta_time = max(now - self._frame_at, 1e-3) if self._frame_at else 1.0 / 60.0
        self._frame_at = now

    def _overlay(self, view: UiView, panels: bool) -> None:
        imgui = self.imgui
        draw = imgui.get_foreground_draw_list()
        if view.box is not None:
            (x0, y0), (x1, y1) = view.box
            draw.add_rect((min(x0, x1), min(y0, y1)), (max(x0, x1), max(y0, y1)),
                          imgui.get_color_u32((1.0, 0.62, 0.1, 1.0)), 0.0, 1.5)
        if view.drag_status:  # on a dark backing: the ground may be any colour
            x, y = view.mouse[0] + 16, view.mouse[1] + 12
            text = imgui.calc_text_size(view.drag_status)
            draw.add_rect_filled((x - 3, y - 1), (x + text.x + 3, y + text.y + 1),
                                 imgui.get_color_u32((0.0, 0.0, 0.0, 0.6)), 3.0)
            draw.add_text((x, y), imgui.get_color_u32((1.0, 0.62, 0.1, 1.0)), view.drag_status)
        self._key_labels(view, panels)
        if view.message:
            size = imgui.get_io().display_size
            bottom = size.y - (Timeline.HEIGHT if panels else 0.0)
            text = imgui.calc_text_size(view.message)
            y = bottom - MESSAGE_H + (MESSAGE_H - text.y) / 2
            draw.add_rect_filled((PANEL_MARGIN - 4, y - 2),
                                 (PANEL_MARGIN + text.x + 4, y + text.y + 2),
                                 imgui.get_color_u32((0.0, 0.0, 0.0, 0.6)), 3.0)
            draw.add_text((PANEL_MARGIN, y), imgui.get_color_u32((1.0, 1.0, 0.75, 1.0)),
                          view.message)

    def _key_labels(self, view: UiView, panels: bool) -> None:
        """The late keys' labels on the 3D view, laid out so that none hides another or
        is hidden by a panel (:func:`place_labels`); one moved from its place beside its
        key has a line to it."""
        imgui = self.imgui
        self.labels = []
        if not panels or not view.key_labels:
            return
        width, _ = self.window_size
        bounds = (0.0, 0.0, float(width), self.floor())
        # Keys off the view, or under a panel, are not labelled (a label would point at
        # nothing to be seen); labels keep off the panels.
        shown = [(x, y, text) for x, y, text in view.key_labels
                 if bounds[0] <= x <= bounds[2] and bounds[1] <= y <= bounds[3]
                 and not self.on_panel(x, y)]
        sizes = [(v.x, v.y) for v in (imgui.calc_text_size(text) for _, _, text in shown)]
        rects = place_labels([(x, y) for x, y, _ in shown], sizes, bounds,
                             tuple(self.window_rects.values()))
        draw = imgui.get_background_draw_list()
        red, back = imgui.get_color_u32(LIMIT_RGBA), imgui.get_color_u32((0.0, 0.0, 0.0, 0.55))
        for (x, y, text), rect in zip(shown, rects, strict=True):
            x0, y0, x1, y1 = rect
            home = (x + LABEL_GAP, y - LABEL_RISE)
            if abs(x0 - home[0]) > 0.5 or abs(y0 - home[1]) > 0.5:
                edge = x0 - 2 if x0 >= x else x1 + 2
                draw.add_line((x, y), (edge, (y0 + y1) / 2), red, 1.0)
            draw.add_rect_filled((x0 - 2, y0 - 1), (x1 + 2, y1 + 1), back, 2.0)
            draw.add_text((x0, y0), red, text)
            self.labels.append({"anchor": [x, y], "rect": list(rect), "text": text})

    def _question(self, view: UiView, out: list) -> None:
        imgui = self.imgui
        if view.question is None:
            return
        title, text, yes, no = QUESTIONS[view.question]
        imgui.open_popup(title)
        size = imgui.get_io().display_size
        imgui.set_next_window_pos((size.x / 2, size.y / 2), imgui.Cond_.always, (0.5, 0.5))
        opened, _ = imgui.begin_popup_modal(title, None,
                                            imgui.WindowFlags_.always_auto_resize)
        if not opened:
            return
        imgui.text(text.format(take=view.take_name))
        if imgui.button(yes):
            out.append(Request(Act.ANSWER_SAVE))
        imgui.same_line()
        if imgui.button(no):
            out.append(Request(Act.ANSWER_DISCARD))
        if view.question == "quit":
            imgui.same_line()
            if imgui.button("Cancel (Esc)"):
                out.append(Request(Act.ESCAPE))
        self._note("question")
        imgui.end_popup()

    def _hud(self, view: UiView) -> None:
        imgui = self.imgui
        width = imgui.get_io().display_size.x
        imgui.set_next_window_pos((width - 12, 12), imgui.Cond_.always, (1.0, 0.0))
        imgui.set_next_window_bg_alpha(0.62)
        imgui.set_next_window_size_constraints((min(self._hud_width, width * 0.6), 0.0),
                                               (width, imgui.get_io().display_size.y))
        flags = (imgui.WindowFlags_.no_decoration | imgui.WindowFlags_.always_auto_resize
                 | imgui.WindowFlags_.no_saved_settings | imgui.WindowFlags_.no_focus_on_appearing
                 | imgui.WindowFlags_.no_nav | imgui.WindowFlags_.no_move)
        imgui.begin("HUD", None, flags)
        i = view.selected
        motion = view.motions[i]
        if view.live is not None:
            speed, steer, flags_now = view.live["speed"], view.live["steer"], view.live["flags"]
            mode = ("RECORD" if view.mode == "record" else "DRIVE") \
                + (" (reverse gear)" if view.live["reverse"] else "")
        else:
            f = min(max(view.frame, 0), motion.frame_count - 1)
            speed, steer = float(motion.speed[f]), float(motion.steer[f])
            flags_now = int(motion.limit_flags[f])
            mode = {"edit": "EDIT", "record": "RECORD"}.get(
                view.mode, "PLAY" if view.playing else "PAUSED")
        imgui.text_colored((*view.colors[i], 1.0), view.names[i])
        imgui.same_line()
        imgui.text_disabled(f"  {mode}" + ("   unsaved" if view.dirty else ""))
        if view.record_status:
            imgui.text_colored(REC_RGBA, view.record_status)
        imgui.text(f"{abs(speed) / KMH:6.1f} km/h   steer {math.degrees(steer):+5.1f} deg")
        active = limit_names(flags_now)
        if active:
            imgui.text_colored(LIMIT_RGBA, "limit: " + "; ".join(LIMIT_HELP[n] for n in active))
        else:
            imgui.text_disabled("no limit active")
        if view.live is not None and flags_now & LIMIT_STEER and math.isfinite(view.grip):
            v = abs(view.live["speed"])
            if v > 0.5:
                cap = math.atan(view.live["wheelbase"] * view.grip / (v * v))
                if cap < view.live["max_steer"]:
                    imgui.text_colored(LIMIT_RGBA, f"steering capped at {math.degrees(cap):.1f}"
                                       f" deg by grip ({view.grip:g} m/s^2 sideways) at this "
                                       "speed")
        imgui.text(f"frame {view.frame:4d} / {view.last_frame}   t {view.time:6.2f} s")
        imgui.text_disabled(f"{view.frame_rate:5.1f} fps   camera: {view.camera}")
        if view.view_quality:
            imgui.text_disabled(f"3D {view.view_quality}")
        if not view.keeps_up:
            imgui.text_colored(LIMIT_RGBA, f"slow frames: time runs at {view.sim_ratio:.2f}x "
                               "real time")
        if view.live is not None:
            imgui.progress_bar(view.throttle, (110, 14), "throttle")
            imgui.same_line()
            imgui.progress_bar(view.brake, (110, 14), "brake")
        self._note("HUD")
        self._hud_width = max(self._hud_width, imgui.get_window_size().x)
        imgui.end()

    def _record_section(self, view: UiView, out: list) -> None:
        """Record the selected vehicle (Shift+R, gamepad Y), its speed, and its takes."""
        imgui = self.imgui
        imgui.separator_text("Record (Shift+R)")
        recording = view.mode == "record"
        if imgui.button("Stop recording" if recording else "Record"):
            out.append(Request(Act.RECORD))
        imgui.same_line()
        imgui.begin_disabled(recording)
        for speed in (1.0, 0.5, 0.25):
            imgui.same_line()
            if imgui.radio_button(f"{speed:g}x", view.record_speed == speed) \
                    and view.record_speed != speed:
                out.append(Request(Act.RECORD_SPEED, speed))
        imgui.end_disabled()
        if imgui.is_item_hovered():
            imgui.set_tooltip("slow motion: drive the world slowed down, keys land at true "
                              "take time")
        if imgui.button("Add vehicle (Shift+N)"):
            out.append(Request(Act.ADD_VEHICLE, None))
        if imgui.is_item_hovered():
            imgui.set_tooltip("a parked vehicle with this one's rig, beside it: move its key "
                              "in edit mode, then record it")
        if not view.takes:
            imgui.text_disabled("takes: none recorded yet")
            return
        imgui.text_disabled("takes (earlier ones are kept):")
        for number, source, keys, note in view.takes:
            label = f"take {number}: {source}, {keys} keys" + (f" ({note})" if note else "")
            if imgui.selectable(f"{label}##take{number}", number == view.active_take)[0] \
                    and number != view.active_take:
                out.append(Request(Act.USE_TAKE, number))
            if imgui.is_item_hovered():  # the whole line (a punch-in's note runs long)
                imgui.set_tooltip(label + ("" if number == view.active_take
                                           else ": click to make it the active take"))

    def floor(self) -> float:
        """The lowest row panels may reach: above the message strip over the timeline."""
        return self.window_size[1] - Timeline.HEIGHT - MESSAGE_H

    def _scene_panel(self, view: UiView, out: list) -> None:
        """Mode, undo, vehicles, recording, camera, what to show; never taller than the room
        above the message strip (it scrolls), however it is moved or resized."""
        imgui = self.imgui
        floor = self.floor()
        imgui.set_next_window_pos((PANEL_MARGIN, PANEL_MARGIN), imgui.Cond_.first_use_ever)
        imgui.set_next_window_size((300, 0), imgui.Cond_.first_use_ever)
        last = self._last_rects.get("Scene")
        top = PANEL_MARGIN if last is None else last[1]
        lowest = max(floor - 120.0, PANEL_MARGIN)
        if last is not None and top > lowest:  # moved down into the timeline: back up
            top = lowest
            imgui.set_next_window_pos((last[0], top), imgui.Cond_.always)
        imgui.set_next_window_size_constraints((200, 60), (10000, max(floor - top, 60.0)))
        imgui.set_next_window_bg_alpha(0.8)
        imgui.begin(f"Scene: {view.scene_name}")
        imgui.separator_text("Mode")
        for mode, key in (("play", "Esc"), ("edit", "E"), ("drive", "Enter")):
            if imgui.radio_button(f"{mode} ({key})", view.mode == mode) and view.mode != mode:
                out.append(Request(Act.SET_MODE, mode))
            imgui.same_line()
        imgui.new_line()
        imgui.begin_disabled(view.undo_label is None)
        if imgui.button(f"Undo {view.undo_label or ''}"):
            out.append(Request(Act.UNDO))
        imgui.end_disabled()
        redo = f"Redo {view.redo_label or ''}"
        imgui.same_line()
        if imgui.get_content_region_avail().x < imgui.calc_text_size(redo).x \
                + 2 * imgui.get_style().frame_padding.x:
            imgui.new_line()  # a long label: Redo on a row of its own, not cut off
        imgui.begin_disabled(view.redo_label is None)
        if imgui.button(redo):
            out.append(Request(Act.REDO))
        imgui.end_disabled()
        if imgui.button("Save (Ctrl+S)" + (" *" if view.dirty else "")):
            out.append(Request(Act.SAVE))
        imgui.separator_text("Vehicles (Tab)")
        for index, name in enumerate(view.names):
            imgui.color_button(f"##c{index}", (*view.colors[index], 1.0), 0, (14, 14))
            imgui.same_line()
            late = late_keys(view.motions[index])
            label = name + (f"  ({len(late)} keys late or off)" if late else "")
            if imgui.selectable(f"{label}##v{index}", index == view.selected)[0]:
                out.append(Request(Act.SELECT_VEHICLE, index))
            if late and imgui.is_item_hovered():
                imgui.set_tooltip(f"{len(late)} key(s) reached late or missed: the limits "
                                  "keep the vehicle from the keys' timing (see Keys)")
        if view.gamepad:
            imgui.text_disabled(f"gamepad: {view.gamepad}")
        self._record_section(view, out)
        imgui.separator_text("Camera (C)")
        for mode in ("chase", "orbit", "top", "scene"):
            if imgui.radio_button(mode, view.camera == mode):
                out.append(Request(Act.SET_CAMERA, mode))
            imgui.same_line()
        imgui.new_line()
        if view.camera == "scene" and view.scene_cameras:
            names = view.scene_cameras
            if imgui.begin_combo("view", names[view.scene_camera % len(names)]):
                for index, name in enumerate(names):
                    if imgui.selectable(name, index == view.scene_camera)[0] \
                            and index != view.scene_camera:
                        out.append(Request(Act.SET_SCENE_CAMERA, index))
                self._note("view list")  # its list may reach out over the 3D view
                imgui.end_combo()
        imgui.separator_text("Show")
        changed, value = imgui.checkbox("paths", view.show_paths)
        if changed:
            out.append(Request(Act.SET_SHOW, ("paths", value)))
        imgui.same_line()
        changed, value = imgui.checkbox("keys", view.show_keys)
        if changed:
            out.append(Request(Act.SET_SHOW, ("keys", value)))
        imgui.text_colored(INTENT_RGBA, "blue: the keys' path (intent)")
        imgui.text_colored(FEASIBLE_RGBA, "amber: where the vehicle can drive")
        imgui.text_colored(LIMIT_RGBA, "red path or tinted body: a limit binds")
        if view.shader_errors:
            imgui.separator_text("Shader errors (F5 reloads)")
            for name, message in view.shader_errors.items():
                imgui.text_wrapped(f"{name}: {message[:300]}")
        self._note("Scene")
        imgui.end()

    def _vehicle_panel(self, view: UiView, out: list) -> None:
        """The selected vehicle: a Keys tab and a Rig tab, as tall as the room allows."""
        imgui = self.imgui
        size = imgui.get_io().display_size
        hud = self.window_rects.get("HUD")
        top = max(170.0, hud[3] + 8.0) if hud is not None else 170.0  # below the HUD
        imgui.set_next_window_pos((size.x - PANEL_MARGIN, top), imgui.Cond_.always, (1.0, 0.0))
        room = max(self.floor() - top, 30.0)  # a small window: hardly more than its title
        imgui.set_next_window_size_constraints((300, min(60.0, room)), (600, room))
        imgui.set_next_window_bg_alpha(0.8)
        imgui.begin(f"Vehicle: {view.names[view.selected]}###Vehicle", None,
                    imgui.WindowFlags_.always_auto_resize)
        if imgui.begin_tab_bar("##vehicle"):
            if imgui.begin_tab_item("Keys")[0]:
                self._key_panel(view, out)
                imgui.end_tab_item()
            if imgui.begin_tab_item("Rig")[0]:
                rig_panel(imgui, view, out, self)
                imgui.end_tab_item()
            imgui.end_tab_bar()
        self._note("Vehicle")
        imgui.end()

    def _key_panel(self, view: UiView, out: list) -> None:
        """The selected keys' exact values (Enter commits a typed value) and the key report."""
        imgui = self.imgui
        i = view.selected
        keys = view.shown.tracks[i].keys
        chosen = sorted(k for k in view.selected_keys if k < len(keys))
        if not chosen:
            imgui.text_disabled("click a key (edit mode: E) to edit it")
        elif len(chosen) > 1:
            imgui.text(f"{len(chosen)} keys selected: G moves, R rotates, X deletes")
        else:
            k = chosen[0]
            key = keys[k]
            imgui.text(f"key {k}")
            enter = imgui.InputTextFlags_.enter_returns_true
            for name, fmt in (("t", "%.3f s"), ("x", "%.3f m"), ("y", "%.3f m"),
                              ("heading_deg", "%.2f deg")):
                imgui.set_next_item_width(140)
                changed, value = imgui.input_float(name, float(getattr(key, name)), 0.0, 0.0, fmt,
                                                   enter)
                if changed:
                    out.append(_key_edit(view, k, name, value))
            for name, label, fmt in (("tan_in", "handle in", "%.2f m"),
                                     ("tan_out", "handle out", "%.2f m"),
                                     ("speed_kmh", "speed", "%.1f km/h"),
                                     ("ease_in", "ease in", "%.2f of gap"),
                                     ("ease_out", "ease out", "%.2f of gap")):
                current = getattr(key, name)
                clicked, _ = imgui.checkbox(f"auto##{name}", current is None)
                if clicked:
                    start = DEFAULT_EASE if name.startswith("ease") else 1.0
                    out.append(_key_edit(view, k, name, None if current is not None else start))
                imgui.same_line()
                imgui.begin_disabled(current is None)
                imgui.set_next_item_width(110)
                shown = 0.0 if current is None else float(current)
                changed, value = imgui.input_float(label, shown, 0.0, 0.0, fmt, enter)
                if changed and current is not None:
                    out.append(_key_edit(view, k, name, max(value, 0.0)))
                imgui.end_disabled()
            changed, value = imgui.checkbox("reverse into this key (V)", key.reverse)
            if changed:
                out.append(_key_edit(view, k, "reverse", value))
        imgui.separator_text("Key report")
        report = view.motions[i].key_report
        late = {k for k, _, _ in late_keys(view.motions[i])}
        if not late:
            imgui.text_disabled("every key reached on time")
        for r in report:
            if r.index in late:
                when = "never reached" if not math.isfinite(r.lateness) else \
                    f"{r.lateness:+.2f} s late"
                imgui.text_colored(LIMIT_RGBA, f"key {r.index} @ {r.t:.2f} s: {when}, "
                                   f"{r.miss:.2f} m off")

    def shutdown(self) -> None:
        self.layer.release()
        if self._owns_registry:
            self.registry.release()
        self.backend.shutdown()
        self.implot.destroy_context()
        self.imgui.destroy_context()


def _key_labels(app: App) -> tuple[tuple[float, float, str], ...]:
    """Beside each late or missed key of the selected vehicle: how late, how far off."""
    from realtime.app import pick

    i = app.state.selected
    motion = app.view.motions[i]
    late = late_keys(motion)
    keys = app.shown_doc.tracks[i].keys
    if not late or not app.state.show_keys or app.live is not None:
        return ()
    px = pick.screen_points(app.cameras.view(), pick.key_points(keys, motion),
                            *app.viewport.size())
    labels = []
    for k, lateness, miss in late:
        if k >= len(keys) or not np.isfinite(px[k]).all():
            continue
        when = "never reached, " if not math.isfinite(lateness) else \
            f"{lateness:.2f} s late, " if lateness > LATE_S else ""
        labels.append((float(px[k, 0]), float(px[k, 1]), f"key {k}: {when}{miss:.2f} m off"))
    return tuple(labels)


def _key_edit(view: UiView, key: int, name: str, value: object):
    from realtime.app.viewport import PanelEdit

    if name in ("tan_in", "tan_out") and value is not None:
        value = max(float(value), edit.MIN_HANDLE)  # type: ignore[arg-type]
    if name in ("ease_in", "ease_out"):
        return PanelEdit(edit.ease_key(view.doc, view.selected, key, name[5:], value), True)
    if name == "t":
        track = view.doc.tracks[view.selected]
        cmd = edit.retime_keys(view.doc, view.selected, [key],
                               float(value) - track.keys[key].t)  # type: ignore[arg-type]
    else:
        cmd = edit.edit_key(view.doc, view.selected, key, f"set {name}", **{name: value})
    return PanelEdit(cmd, True)


def speed_limits(motion: Motion) -> tuple[float, float]:
    """The km/h axis range that fits this vehicle's speed curve."""
    top = float(np.max(np.abs(motion.speed))) / KMH if motion.frame_count else 0.0
    return 0.0, max(top * 1.15, 5.0)
