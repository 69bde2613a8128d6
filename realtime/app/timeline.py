"""The timeline panel: transport, a dope sheet of every track's keys, the timing curve.

Dope sheet: one row per vehicle, its keys as points; click one to select it (in play
mode that enters edit mode, as a click in the view does); drag the selected vehicle's keys
to retime them (a selection moves together, snapped to frames, never past a
neighbouring key); click a row to select that vehicle; drag the playhead (the thick
white line) to scrub. Timing curve (the thesis's path step): distance along the path
against time for the selected vehicle, intent and feasible, with its speed on a second
axis that fits that vehicle; frames where a limit binds are shaded. Dragging a key's
speed point pins the key's speed (``speed_kmh``). A selected key shows its ease handles
on the distance curve, along the curve's slope at the key (graph editors' weighted
tangents): drag one in time to ease into the key (left handle) or out of it (right); a
longer handle holds the key's speed for longer, so into a stop the vehicle slows earlier
and more gently. The vertical axes are locked, so a missed grab cannot pan the plot away;
double-click fits the view again.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from realtime.app import edit
from realtime.app.actions import Act, Request
from realtime.model.bounds import DEFAULT_EASE
from realtime.model.conventions import KMH

if TYPE_CHECKING:
    from realtime.app.ui import UiView

PLAYHEAD_RGBA = (1.0, 1.0, 1.0, 0.95)
SELECTED_RGBA = (1.0, 0.62, 0.1, 1.0)
LIMIT_RGBA = (1.0, 0.35, 0.2, 1.0)
EASE_RGBA = (0.55, 0.9, 1.0, 1.0)


def ease_handles(keys, k: int, s_key: float, speed: float) -> list[tuple[str, float, float]]:
    """Key ``k``'s ease handles on the timing curve: ``(side, time, distance)`` for the
    side into it ("in", when a key comes before) and out of it ("out", when one follows),
    each its ease's share of the gap away along the curve's slope ``speed`` (m/s)."""
    key = keys[k]
    out = []
    if k > 0:
        reach = (key.ease_in or DEFAULT_EASE) * (key.t - keys[k - 1].t)
        out.append(("in", key.t - reach, s_key - speed * reach))
    if k + 1 < len(keys):
        reach = (key.ease_out or DEFAULT_EASE) * (keys[k + 1].t - key.t)
        out.append(("out", key.t + reach, s_key + speed * reach))
    return out


def ease_from_handle(keys, k: int, side: str, t: float) -> float:
    """The ease a handle dragged to time ``t`` asks for (before clamping)."""
    key = keys[k]
    if side == "in":
        return (key.t - t) / (key.t - keys[k - 1].t)
    return (t - key.t) / (keys[k + 1].t - key.t)


def path_distance(xy: np.ndarray) -> np.ndarray:
    """(F,) cumulative distance along a (F, 2) path."""
    steps = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(steps)])


class Timeline:
    HEIGHT = 250.0
    FRAME_SLIDER_MIN = 160.0  # narrower than this beside the transport: on its own row

    def __init__(self, imgui: Any, implot: Any) -> None:
        self.imgui, self.implot = imgui, implot
        self.snap = True
        self._drag: tuple[str, int, int] | None = None  # (kind, track, key) held last frame
        self._last_cmd: edit.Command | None = None
        self._fitted_for: int | None = None
        # the take's length the time axes were last fitted to (they refit when it changes)
        self._dope_span: float | None = None
        self._timing_span: float | None = None

    def draw(self, view: UiView, out: list) -> None:
        imgui = self.imgui
        io = imgui.get_io()
        imgui.set_next_window_pos((0, io.display_size.y - self.HEIGHT), imgui.Cond_.always)
        imgui.set_next_window_size((io.display_size.x, self.HEIGHT), imgui.Cond_.always)
        # Opaque to its edges, square corners and no border: the 3D view is not drawn
        # under it (see Ui.covered_rows).
        imgui.set_next_window_bg_alpha(1.0)
        flags = imgui.WindowFlags_.no_title_bar | imgui.WindowFlags_.no_resize | \
            imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_saved_settings
        imgui.push_style_var(imgui.StyleVar_.window_rounding, 0.0)
        imgui.push_style_var(imgui.StyleVar_.window_border_size, 0.0)
        imgui.begin("Timeline", None, flags)
        imgui.pop_style_var(2)
        self._transport(view, out)
        held: tuple[str, int, int] | None = None
        if imgui.begin_table("##timeline", 2, imgui.TableFlags_.resizable):
            imgui.table_setup_column("dope", imgui.TableColumnFlags_.width_stretch, 0.5)
            imgui.table_setup_column("curve", imgui.TableColumnFlags_.width_stretch, 0.5)
            imgui.table_next_row()
            imgui.table_next_column()
            held = self._dope_sheet(view, out) or held
            imgui.table_next_column()
            held = self._curve(view, out) or held
            imgui.end_table()
        if self._drag is not None and held is None and self._last_cmd is not None:
            out.append(_panel_edit(self._last_cmd, True))  # released: one undo step
            self._last_cmd = None
        self._drag = held
        imgui.end()

    def _transport(self, view: UiView, out: list) -> None:
        imgui = self.imgui
        if imgui.button("Pause" if view.playing else "Play", (64, 0)):
            out.append(Request(Act.PLAY_PAUSE))
        imgui.same_line()
        changed, loop = imgui.checkbox("loop", view.loop)
        if changed:
            out.append(Request(Act.SET_LOOP, loop))
        imgui.same_line()
        imgui.set_next_item_width(90)
        changed, rate = imgui.slider_float("rate", view.rate, 0.1, 2.0, "%.2fx")
        if changed:
            out.append(Request(Act.SET_RATE, rate))
        imgui.same_line()
        _, self.snap = imgui.checkbox("snap to frames", self.snap)
        imgui.same_line()
        duration = view.last_frame / view.fps
        lo, hi = view.play_range or (0.0, duration)
        imgui.set_next_item_width(200)
        changed, lo, hi = imgui.drag_float_range2("play range", lo, hi, 0.05, 0.0, duration,
                                                  "%.2f s")
        if changed:
            out.append(Request(Act.SET_PLAY_RANGE, (lo, max(hi, lo + 1.0 / view.fps))))
        imgui.same_line()
        if imgui.small_button("whole take"):
            out.append(Request(Act.SET_PLAY_RANGE, None))
        imgui.same_line()
        if imgui.get_content_region_avail().x < self.FRAME_SLIDER_MIN:
            imgui.new_line()  # a narrow window: the frame slider gets a row of its own
        imgui.set_next_item_width(-1)
        changed, frame = imgui.slider_int("##frame", view.frame, 0, view.last_frame, "frame %d")
        if changed:
            out.append(Request(Act.SCRUB, frame))

    def _playhead(self, view: UiView, out: list) -> None:
        implot = self.implot
        changed, t, _, _, _ = implot.drag_line_x(0, view.time, PLAYHEAD_RGBA, 3.0)
        if changed:
            out.append(Request(Act.SCRUB, int(round(t * view.fps))))

    def _dope_sheet(self, view: UiView, out: list) -> tuple[str, int, int] | None:
        implot, imgui = self.implot, self.imgui
        n = len(view.names)
        duration = max(view.last_frame / view.fps, 1e-3)
        held = None
        # No mouse coordinates: its rows are vehicles, not numbers (a dragged key says its
        # time in a tooltip instead, gone with the drag).
        if not implot.begin_plot("##dope", (-1, -1), implot.Flags_.no_menus
                                 | implot.Flags_.no_legend | implot.Flags_.no_mouse_text):
            return None
        implot.setup_axes("time (s)", "", 0, implot.AxisFlags_.lock
                          | implot.AxisFlags_.invert | implot.AxisFlags_.no_grid_lines)
        # Refit when a recording or a retime changed the length, but never under a drag: the
        # axis must not move beneath the mouse that retimes the last key.
        refit = self._dope_span != duration and self._drag is None
        if refit:
            self._dope_span = duration
        implot.setup_axis_limits(implot.ImAxis_.x1, 0.0, duration,
                                 implot.Cond_.always if refit else implot.Cond_.once)
        implot.setup_axis_limits_constraints(implot.ImAxis_.x1, -1.0, duration + 5.0)
        implot.setup_axis_limits(implot.ImAxis_.y1, -0.7, n - 0.3, implot.Cond_.always)
        implot.setup_axis_ticks(implot.ImAxis_.y1, np.arange(n, dtype=float).tolist(),
                                list(view.names), False)
        for i in range(n):
            keys = view.shown.tracks[i].keys
            t = np.array([k.t for k in keys], float)
            rgba = (*view.colors[i], 1.0 if i == view.selected else 0.55)
            implot.plot_scatter(f"##k{i}", t, np.full(len(t), float(i)),
                                implot.Spec(marker=implot.Marker_.diamond, marker_size=5,
                                            marker_fill_color=rgba, marker_line_color=rgba))
        i = view.selected
        keys = view.shown.tracks[i].keys
        for k, key in enumerate(keys):
            rgba = SELECTED_RGBA if k in view.selected_keys else (1.0, 1.0, 1.0, 1.0)
            changed, x, _, clicked, _, is_held = implot.drag_point(
                1000 + k, key.t, float(i), rgba, 6.0, 0, False, False, False)
            if clicked and k not in view.selected_keys:
                out.append(Request(Act.SELECT_KEYS, {k}))
            if clicked and view.mode == "play":  # as a click on a key in the view
                out.append(Request(Act.SET_MODE, "edit"))
            if is_held or changed:
                held = ("retime", i, k)
                if changed:
                    self._retime(view, out, k, x)
        if held is not None:
            t = view.shown.tracks[i].keys[held[2]].t
            imgui.set_tooltip(f"key {held[2]}: {t:.2f} s (frame {t * view.fps:.0f})")
        self._playhead(view, out)
        if held is None and implot.is_plot_hovered() and imgui.is_mouse_clicked(0):
            row = int(round(implot.get_plot_mouse_pos().y))
            if 0 <= row < n and row != view.selected:
                out.append(Request(Act.SELECT_VEHICLE, row))
        implot.end_plot()
        return held

    def _retime(self, view: UiView, out: list, key: int, t: float) -> None:
        i = view.selected
        keys = sorted(view.selected_keys) if key in view.selected_keys else [key]
        base = view.doc.tracks[i].keys[key].t
        cmd = edit.retime_keys(view.doc, i, keys, t - base, view.fps if self.snap else None)
        self._last_cmd = cmd
        out.append(_panel_edit(cmd, False))

    def _curve(self, view: UiView, out: list) -> tuple[str, int, int] | None:
        from realtime.app.ui import speed_limits

        implot = self.implot
        i = view.selected
        motion = view.motions[i]
        held = None
        if not implot.begin_plot("##timing", (-1, -1), implot.Flags_.no_menus):
            return None
        implot.setup_legend(implot.Location_.north_west, implot.LegendFlags_.horizontal
                            | implot.LegendFlags_.outside)
        implot.setup_axes("time (s)", "distance (m)", 0, implot.AxisFlags_.lock)
        implot.setup_axis(implot.ImAxis_.y2, "km/h", implot.AxisFlags_.opposite
                          | implot.AxisFlags_.lock)
        t = motion.time.astype(np.float64)
        s_intent = path_distance(motion.intent_xy)
        s_feasible = path_distance(motion.zero_xy)
        duration = max(view.last_frame / view.fps, 1e-3)
        refit = self._fitted_for != i or (self._timing_span != duration and self._drag is None)
        if refit:
            self._timing_span = duration
        cond = implot.Cond_.always if refit else implot.Cond_.once
        implot.setup_axis_limits(implot.ImAxis_.x1, 0.0, duration, cond)
        implot.setup_axis_limits_constraints(implot.ImAxis_.x1, -1.0, duration + 5.0)
        implot.setup_axis_limits(implot.ImAxis_.y1, 0.0, max(float(s_intent[-1]), 1.0) * 1.05,
                                 implot.Cond_.always)
        lo, hi = speed_limits(motion)
        implot.setup_axis_limits(implot.ImAxis_.y2, lo, hi, implot.Cond_.always)
        self._fitted_for = i
        implot.set_axes(implot.ImAxis_.x1, implot.ImAxis_.y2)
        kmh = np.abs(motion.speed).astype(np.float64) / KMH
        bite = np.where(motion.limit_flags != 0, kmh, 0.0)
        implot.plot_shaded("limit binds", t, bite, 0.0,
                           implot.Spec(fill_color=LIMIT_RGBA, fill_alpha=0.35))
        implot.plot_line("speed (km/h)", t, kmh, implot.Spec(line_color=(0.8, 0.8, 0.8, 1.0)))
        keys = view.shown.tracks[i].keys
        for k, key in enumerate(keys):
            f = min(max(int(round(key.t * view.fps)), 0), motion.frame_count - 1)
            pinned = key.speed_kmh is not None
            rgba = (0.3, 1.0, 0.5, 1.0) if pinned else (0.8, 0.8, 0.8, 0.8)
            changed, _, y, _, _, is_held = implot.drag_point(
                3000 + k, float(t[f]), float(kmh[f]), rgba, 5.0, 0, False, False, False)
            if is_held or changed:
                held = ("speed", i, k)
                if changed:
                    cmd = edit.edit_key(view.doc, i, k, "set key speed",
                                        speed_kmh=max(float(y), 0.0))
                    self._last_cmd = cmd
                    out.append(_panel_edit(cmd, False))
        implot.set_axes(implot.ImAxis_.x1, implot.ImAxis_.y1)
        implot.plot_line("path step: intent (m)", t, s_intent,
                         implot.Spec(line_color=(0.3, 0.7, 1.0, 1.0), line_weight=2.0))
        implot.plot_line("feasible (m)", t, s_feasible,
                         implot.Spec(line_color=(1.0, 0.84, 0.3, 1.0)))
        for k, key in enumerate(keys):
            f = min(max(int(round(key.t * view.fps)), 0), motion.frame_count - 1)
            rgba = SELECTED_RGBA if k in view.selected_keys else (1.0, 1.0, 1.0, 1.0)
            changed, x, _, _, _, is_held = implot.drag_point(
                2000 + k, key.t, float(s_intent[f]), rgba, 6.0, 0, False, False, False)
            if is_held or changed:
                held = ("retime", i, k)
                if changed:
                    self._retime(view, out, k, x)
        held = self._eases(view, out, keys, t, s_intent) or held
        self._playhead(view, out)
        implot.end_plot()
        return held

    def _eases(self, view: UiView, out: list, keys, t: np.ndarray,
               s_intent: np.ndarray) -> tuple[str, int, int] | None:
        """The selected keys' ease handles on the distance curve, and their drags."""
        implot = self.implot
        i, held = view.selected, None
        last = len(t) - 1
        for k in sorted(view.selected_keys):
            if k >= len(keys):
                continue
            f = min(max(int(round(keys[k].t * view.fps)), 0), last)
            lo, hi = max(f - 1, 0), min(f + 1, last)
            speed = float(s_intent[hi] - s_intent[lo]) / max(float(t[hi] - t[lo]), 1e-9)
            for side, ht, hs in ease_handles(keys, k, float(s_intent[f]), speed):
                implot.plot_line(f"##ease{k}{side}", np.array([keys[k].t, ht]),
                                 np.array([float(s_intent[f]), hs]),
                                 implot.Spec(line_color=EASE_RGBA))
                number = (4000 if side == "in" else 5000) + k
                changed, x, _, _, _, is_held = implot.drag_point(
                    number, ht, hs, EASE_RGBA, 5.0, 0, False, False, False)
                if is_held or changed:
                    held = ("ease", i, k)
                    if changed:
                        ease = ease_from_handle(view.doc.tracks[i].keys, k, side, x)
                        cmd = edit.ease_key(view.doc, i, k, side, ease)
                        self._last_cmd = cmd
                        out.append(_panel_edit(cmd, False))
        return held


def _panel_edit(cmd: edit.Command, final: bool):
    from realtime.app.viewport import PanelEdit

    return PanelEdit(cmd, final)
