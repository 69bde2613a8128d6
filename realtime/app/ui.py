"""Panels, timeline and HUD of the window program (imgui-bundle + ImPlot, glfw backend).

The UI reads the app's state and calls its actions; it never steps the simulation.
Hotkeys are read through imgui so a focused text field keeps its keys:

- Space play/pause, Left/Right (or , .) step a frame, Home first frame, L loop
- Enter drive / stop driving the selected vehicle, Tab next vehicle
- C next camera (chase, orbit, top, scene), H hide panels, F5 reload shaders, Esc quit
- Mouse: right-drag orbits, wheel zooms (orbit and top cameras)
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from realtime.model.conventions import KMH
from realtime.model.motion import LIMIT_NAMES
from realtime.render.overlays import FEASIBLE_COLOR, INTENT_COLOR, LIMIT_COLOR

if TYPE_CHECKING:
    from realtime.app.loop import App

FONT_SIZE = 16.0
LIMIT_RGBA = (*LIMIT_COLOR[:3], 1.0)  # the legend shows the overlay colours, opaque
INTENT_RGBA = (*INTENT_COLOR[:3], 1.0)
FEASIBLE_RGBA = (*FEASIBLE_COLOR[:3], 1.0)


def _font_path() -> Path:
    import imgui_bundle

    return Path(imgui_bundle.__file__).parent / "assets" / "fonts" / "DroidSans.ttf"


def limit_names(flags: int) -> list[str]:
    return [name for bit, name in enumerate(LIMIT_NAMES) if int(flags) & (1 << bit)]


class Ui:
    """imgui context, its glfw/OpenGL backend and the program's panels."""

    def __init__(self, app: App) -> None:
        from imgui_bundle import imgui, implot
        from imgui_bundle.python_backends.glfw_backend import GlfwRenderer

        self.app = app
        self.imgui, self.implot = imgui, implot
        imgui.create_context()
        implot.create_context()
        io = imgui.get_io()
        io.set_ini_filename("")  # no imgui.ini next to the user's files
        font = _font_path()
        if font.exists():
            io.fonts.add_font_from_file_ttf(str(font), FONT_SIZE)
        imgui.style_colors_dark()
        style = imgui.get_style()
        style.window_rounding = 6.0
        style.frame_rounding = 4.0
        self.backend = GlfwRenderer(app.window.handle)
        self._drag_last: tuple[float, float] | None = None

    def wants_keyboard(self) -> bool:
        return bool(self.imgui.get_io().want_text_input)

    # -- one frame ----------------------------------------------------------------------

    def draw(self) -> None:
        imgui = self.imgui
        self.backend.process_inputs()
        imgui.new_frame()
        self._hotkeys()
        self._mouse_camera()
        self._hud()
        self._scene_panel()
        self._timeline()
        imgui.render()
        self.backend.render(imgui.get_draw_data())

    def _hotkeys(self) -> None:
        imgui, app = self.imgui, self.app
        if imgui.get_io().want_text_input:
            return
        key = imgui.Key
        pressed = imgui.is_key_pressed
        driving = app.state.mode == "drive"
        if pressed(key.escape, False):
            if driving:
                app.stop_drive()
            else:
                app.state.quit = True
        if pressed(key.enter, False):
            app.stop_drive() if driving else app.start_drive()
        if pressed(key.tab, False):
            app.select(app.state.selected + 1)
        if pressed(key.c, False):
            app.cameras.cycle()
        if pressed(key.h, False):
            app.state.show_ui = not app.state.show_ui
        if pressed(key.f5, False):
            app.view.renderer.reload_shaders()
        if pressed(key.l, False):
            app.playback.loop = not app.playback.loop
        if not driving:  # these keys drive the car in drive mode
            pb = app.playback
            if pressed(key.space, False):
                pb.playing = not pb.playing
            if pressed(key.right_arrow) or pressed(key.period):
                pb.playing = False
                pb.scrub(pb.frame + 1)
            if pressed(key.left_arrow) or pressed(key.comma):
                pb.playing = False
                pb.scrub(pb.frame - 1)
            if pressed(key.home, False):
                pb.scrub(0)

    def _mouse_camera(self) -> None:
        imgui, app = self.imgui, self.app
        io = imgui.get_io()
        if io.want_capture_mouse:
            self._drag_last = None
            return
        if imgui.is_mouse_down(imgui.MouseButton_.right):
            pos = (io.mouse_pos.x, io.mouse_pos.y)
            if self._drag_last is not None:
                dx, dy = pos[0] - self._drag_last[0], pos[1] - self._drag_last[1]
                if app.cameras.mode != "orbit":
                    app.cameras.set_mode("orbit")
                app.cameras.orbit.orbit(dx * 0.006, dy * 0.006)
            self._drag_last = pos
        else:
            self._drag_last = None
        if io.mouse_wheel:
            factor = 0.9 ** io.mouse_wheel
            app.cameras.orbit.zoom(factor)
            app.cameras.top.zoom(factor)

    def _hud(self) -> None:
        imgui, app = self.imgui, self.app
        width = imgui.get_io().display_size.x
        imgui.set_next_window_pos((width - 12, 12), imgui.Cond_.always, (1.0, 0.0))
        imgui.set_next_window_bg_alpha(0.62)
        flags = (imgui.WindowFlags_.no_decoration | imgui.WindowFlags_.always_auto_resize
                 | imgui.WindowFlags_.no_saved_settings | imgui.WindowFlags_.no_focus_on_appearing
                 | imgui.WindowFlags_.no_nav | imgui.WindowFlags_.no_move)
        imgui.begin("HUD", None, flags)
        i = app.state.selected
        track = app.scene.tracks[i]
        pb = app.playback
        if app.live is not None:
            speed, steer, flags_now = app.live.speed, app.live.steer, app.live.limit_flags
            mode = "DRIVE" + (" (R)" if app.live.reverse else "")
        else:
            motion = app.view.motions[i]
            f = app.view.frames.clamp(pb.frame)
            speed, steer = float(motion.speed[f]), float(motion.steer[f])
            flags_now = int(motion.limit_flags[f])
            mode = "PLAY" if pb.playing else "PAUSED"
        imgui.text_colored((*track.color, 1.0), f"{track.name}")
        imgui.same_line()
        imgui.text_disabled(f"  {mode}")
        imgui.text(f"{abs(speed) / KMH:6.1f} km/h   steer {math.degrees(steer):+5.1f} deg")
        active = limit_names(flags_now)
        if active:
            imgui.text_colored(LIMIT_RGBA, "limits: " + ", ".join(active))
        else:
            imgui.text_disabled("limits: none active")
        imgui.text(f"frame {pb.frame:4d} / {pb.last_frame}   t {pb.time:6.2f} s")
        imgui.text_disabled(f"{app.state.fps:5.1f} fps   camera: {app.cameras.mode}")
        self._performance_line()
        if app.live is not None:
            c = app.controls
            imgui.progress_bar(c.throttle, (200, 6), "")
            imgui.progress_bar(c.brake, (200, 6), "")
        imgui.end()

    def _performance_line(self) -> None:
        """The 3D view's internal resolution and tier; a warning when time runs slow."""
        imgui, app = self.imgui, self.app
        imgui.text_disabled(f"3D {app.scaled.describe()}")
        ratio = app.sim_clock.ratio
        if not app.sim_clock.keeps_up:
            imgui.text_colored(LIMIT_RGBA, f"slow frames: time runs at {ratio:.2f}x real time")

    def _scene_panel(self) -> None:
        imgui, app = self.imgui, self.app
        imgui.set_next_window_pos((12, 12), imgui.Cond_.first_use_ever)
        imgui.set_next_window_size((260, 0), imgui.Cond_.first_use_ever)
        imgui.set_next_window_bg_alpha(0.8)
        imgui.begin(f"Scene: {app.scene.name}")
        imgui.separator_text("Vehicles")
        for index, track in enumerate(app.scene.tracks):
            imgui.color_button(f"##c{index}", (*track.color, 1.0), 0, (14, 14))
            imgui.same_line()
            bites = app.view.motions[index].limit_frames()
            label = track.name + ("  !" if any(bites.values()) else "")
            if imgui.selectable(f"{label}##v{index}", index == app.state.selected)[0]:
                app.select(index)
        driving = app.state.mode == "drive"
        if imgui.button("Stop driving (Enter)" if driving else "Drive selected (Enter)"):
            app.stop_drive() if driving else app.start_drive()
        if app.poller.gamepad_name:
            imgui.text_disabled(f"gamepad: {app.poller.gamepad_name}")
        imgui.separator_text("Camera (C)")
        for mode in ("chase", "orbit", "top", "scene"):
            if imgui.radio_button(mode, app.cameras.mode == mode):
                app.cameras.set_mode(mode)
            imgui.same_line()
        imgui.new_line()
        if app.cameras.mode == "scene" and app.cameras.scene_cameras:
            names = [c.name for c in app.cameras.scene_cameras]
            _, app.cameras.scene_index = imgui.combo("view", app.cameras.scene_index, names)
        imgui.separator_text("Show")
        changed_p, app.state.show_paths = imgui.checkbox("paths", app.state.show_paths)
        imgui.same_line()
        changed_k, app.state.show_keys = imgui.checkbox("keys", app.state.show_keys)
        if changed_p or changed_k:
            app.view.refresh_overlays(app.state.show_paths, app.state.show_keys)
        imgui.text_colored(INTENT_RGBA, "intent")
        imgui.same_line()
        imgui.text_colored(FEASIBLE_RGBA, "feasible")
        imgui.same_line()
        imgui.text_colored(LIMIT_RGBA, "limit bites")
        errors = app.view.renderer.shaders.errors
        if errors:
            imgui.separator_text("Shader errors (F5 reloads)")
            for name, message in errors.items():
                imgui.text_wrapped(f"{name}: {message[:300]}")
        imgui.end()

    def _timeline(self) -> None:
        imgui, implot, app = self.imgui, self.implot, self.app
        io = imgui.get_io()
        height = 190.0
        imgui.set_next_window_pos((0, io.display_size.y - height), imgui.Cond_.always)
        imgui.set_next_window_size((io.display_size.x, height), imgui.Cond_.always)
        imgui.set_next_window_bg_alpha(0.85)
        flags = imgui.WindowFlags_.no_title_bar | imgui.WindowFlags_.no_resize | \
            imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_saved_settings
        imgui.begin("Timeline", None, flags)
        pb = app.playback
        if imgui.button("Pause" if pb.playing else "Play", (64, 0)):
            pb.playing = not pb.playing
        imgui.same_line()
        _, pb.loop = imgui.checkbox("loop", pb.loop)
        imgui.same_line()
        imgui.set_next_item_width(110)
        _, pb.rate = imgui.slider_float("rate", pb.rate, 0.1, 2.0, "%.2fx")
        imgui.same_line()
        imgui.set_next_item_width(-1)
        changed, frame = imgui.slider_int("##frame", pb.frame, 0, pb.last_frame, "frame %d")
        if changed:
            pb.playing = False
            pb.scrub(frame)
        motion = app.view.motions[app.state.selected]
        if implot.begin_plot("##curves", (-1, -1), implot.Flags_.no_menus):
            implot.setup_axes("time (s)", "km/h")
            implot.setup_axes_limits(0.0, max(pb.duration, 1e-3), 0.0,
                                     max(float(np.max(np.abs(motion.speed))) / KMH * 1.15, 10.0))
            t = motion.time.astype(np.float64)
            kmh = np.abs(motion.speed) / KMH
            bite = np.where(motion.limit_flags != 0, kmh, np.nan)
            implot.plot_shaded("limit bites", t, np.where(np.isnan(bite), 0.0, bite), 0.0,
                               implot.Spec(fill_color=LIMIT_RGBA, fill_alpha=0.35))
            implot.plot_line("speed", t, kmh.astype(np.float64))
            keys = np.array([k.t for k in app.scene.tracks[app.state.selected].keys])
            implot.plot_inf_lines("keys", keys.astype(np.float64))
            result = implot.drag_line_x(0, pb.time, (1.0, 1.0, 1.0, 0.9), 2.0)
            if result[0]:
                pb.playing = False
                pb.scrub(int(round(result[1] * pb.fps)))
            implot.end_plot()
        imgui.end()

    def shutdown(self) -> None:
        self.backend.shutdown()
        self.implot.destroy_context()
        self.imgui.destroy_context()
