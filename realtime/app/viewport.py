"""Mouse and modal edits in the 3D view: camera moves, picking, grabbing keys.

Conventions from Blender and Maya: click a key (or a vehicle) to select it, Shift+click
adds or removes, a drag on empty ground draws a selection box; drag a key to move it, a
handle end to turn and stretch its tangent, a path segment to bend it; G grabs and R
rotates the selection until a click or Enter confirms, Esc or a right click cancels;
X / Y lock the grab to the world axis; Shift is fine control (a tenth); digits typed
during G / R set the exact distance (m) or angle (deg). Ctrl+click on the path or I
inserts a key; X / Delete deletes the selection; V flips reverse; Alt+H resets handles.

While a drag goes on, the edited vehicle alone is re-solved each frame (a preview); the
release puts one command on the history. Right-drag orbits, the wheel zooms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import glfw
import numpy as np

from realtime.app import edit, pick
from realtime.app.events import KeyPress, Mouse
from realtime.errors import RealtimeError

if TYPE_CHECKING:
    from realtime.app.loop import App

SELECT_RGBA = (1.0, 0.62, 0.1, 1.0)
DRAG_START_PX = 4.0
FINE = 0.1


@dataclass(frozen=True)
class PanelEdit:
    """An edit a panel asks for: ``final=False`` previews it (re-solve, no history)."""

    command: edit.Command
    final: bool = True


@dataclass
class Op:
    """A drag in progress."""

    kind: str  # grab | rotate | handle | bend | box
    track: int
    keys: tuple[int, ...]
    base: edit.Document
    start_px: tuple[float, float]
    start_xy: np.ndarray | None = None  # ground point under the cursor at the start
    held: bool = False  # started by a mouse press: the release confirms
    lock: str | None = None
    typed: str = ""
    side: str = ""  # handle: in | out
    segment: int = 0  # bend
    u: float = 0.5
    command: edit.Command | None = None
    moved: bool = False
    box_end: tuple[float, float] = (0.0, 0.0)
    extra: dict = field(default_factory=dict)


class Viewport:
    """The 3D view's mouse and modal edits for one :class:`realtime.app.loop.App`."""

    def __init__(self, app: App) -> None:
        self.app = app
        self.op: Op | None = None
        self.mouse = Mouse()
        self._orbit_from: tuple[float, float] | None = None
        self._pending: tuple[float, float, int] | None = None  # press on a key: drag or click

    @property
    def dragging(self) -> bool:
        return self.op is not None and self.op.kind != "box"

    @property
    def status(self) -> str:
        """What the drag in progress does, for the screen: ``grab X 5 m``."""
        op = self.op
        if op is None or op.kind == "box":
            return ""
        text = op.kind + (f" along {op.lock.upper()}" if op.lock else "")
        if op.typed:
            text += f"  {op.typed} " + ("deg" if op.kind == "rotate" else "m")
        return text

    @property
    def box(self) -> tuple[tuple[float, float], tuple[float, float]] | None:
        if self.op is not None and self.op.kind == "box":
            return self.op.start_px, self.op.box_end
        return None

    # -- geometry of the current view ---------------------------------------------------

    def size(self) -> tuple[int, int]:
        """The window in pixels (what the cursor and picking use)."""
        return self._size()

    def _size(self) -> tuple[int, int]:
        w, h = glfw.get_window_size(self.app.window.handle)
        return max(int(w), 1), max(int(h), 1)

    def _ray(self, x: float, y: float) -> tuple[np.ndarray, np.ndarray]:
        return pick.ray(self.app.cameras.view(), x, y, *self._size())

    def ground_xy(self, x: float, y: float, plane_z: float = 0.0) -> np.ndarray | None:
        origin, direction = self._ray(x, y)
        hit = pick.ground_point(origin, direction, self.app.scene.terrain, plane_z)
        return None if hit is None else hit[:2]

    def _keys_px(self, track: int) -> np.ndarray:
        app = self.app
        points = pick.key_points(app.shown_doc.tracks[track].keys, app.view.motions[track])
        return pick.screen_points(app.cameras.view(), points, *self._size())

    # -- per frame ------------------------------------------------------------------------

    def update(self, mouse: Mouse) -> None:
        self.mouse = mouse
        app = self.app
        if mouse.scroll and not mouse.over_ui:
            factor = 0.9 ** mouse.scroll
            app.cameras.orbit.zoom(factor)
            app.cameras.top.zoom(factor)
        for click in mouse.clicks:
            if click.button == glfw.MOUSE_BUTTON_RIGHT:
                self._right(click.down, click.x, click.y, mouse.over_ui)
            elif click.button == glfw.MOUSE_BUTTON_LEFT:
                if click.down:
                    self._press(click.x, click.y, click.mods, mouse.over_ui)
                else:
                    self._release(click.x, click.y)
        if self._orbit_from is not None:
            if glfw.MOUSE_BUTTON_RIGHT in mouse.held:
                dx, dy = mouse.x - self._orbit_from[0], mouse.y - self._orbit_from[1]
                if dx or dy:
                    if app.cameras.mode != "orbit":
                        app.cameras.set_mode("orbit")
                    app.cameras.orbit.orbit(dx * 0.006, dy * 0.006)
                self._orbit_from = (mouse.x, mouse.y)
            else:
                self._orbit_from = None
        if self._pending is not None:
            x0, y0, key = self._pending
            if glfw.MOUSE_BUTTON_LEFT not in mouse.held:
                self._pending = None
            elif math.hypot(mouse.x - x0, mouse.y - y0) > DRAG_START_PX:
                self._pending = None
                self.begin("grab", held=True, at=(x0, y0))
        if self.op is not None:
            self._move(mouse.x, mouse.y, bool(mouse.mods & glfw.MOD_SHIFT),
                       bool(mouse.mods & glfw.MOD_CONTROL))

    def _right(self, down: bool, x: float, y: float, over_ui: bool) -> None:
        if down and self.op is not None:
            self.cancel()
        elif down and not over_ui:
            self._orbit_from = (x, y)

    def _press(self, x: float, y: float, mods: int, over_ui: bool) -> None:
        app = self.app
        if self.op is not None and not self.op.held:
            self.confirm()  # a click ends G / R
            return
        if over_ui or app.state.mode == "drive" or app.state.question is not None:
            return
        shift, ctrl = bool(mods & glfw.MOD_SHIFT), bool(mods & glfw.MOD_CONTROL)
        i = app.state.selected
        if ctrl:
            self._insert_on_path(x, y)
            return
        if app.state.mode == "edit" and app.state.selected_keys:
            hit = self._pick_handle(x, y)
            if hit is not None:
                key, side = hit
                self.op = Op("handle", i, (key,), app.history.doc, (x, y), held=True, side=side)
                return
        track, key = self._pick_key(x, y)
        if key is not None:
            if track != i:
                app.select(track)
            keys = app.state.selected_keys
            if shift:
                keys = keys ^ {key}
            elif key not in keys:
                keys = frozenset({key})
            self.select_keys(keys)
            app.set_mode("edit")
            if key in app.state.selected_keys:
                self._pending = (x, y, key)
            return
        if app.state.mode == "edit":
            seg = self._pick_segment(x, y)
            if seg is not None:
                self.op = Op("bend", i, (), app.history.doc, (x, y), held=True,
                             segment=seg[0], u=seg[1])
                return
        vehicle = self._pick_vehicle(x, y)
        if vehicle is not None:
            if vehicle != i:
                app.select(vehicle)
            return
        if app.state.mode == "edit":
            if not shift:
                self.select_keys(frozenset())
            self.op = Op("box", i, (), app.history.doc, (x, y), held=True, box_end=(x, y),
                         extra={"add": shift})

    def _release(self, x: float, y: float) -> None:
        self._pending = None
        op = self.op
        if op is None or not op.held:
            return
        if op.kind == "box":
            self.op = None
            inside = pick.in_rect(self._keys_px(op.track), op.start_px, (x, y))
            keys = set(np.flatnonzero(inside).tolist())
            if op.extra.get("add"):
                keys |= self.app.state.selected_keys
            self.select_keys(frozenset(keys))
            return
        self.confirm()

    # -- picking ----------------------------------------------------------------------------

    def _pick_key(self, x: float, y: float) -> tuple[int, int | None]:
        app = self.app
        if not app.state.show_keys:
            return app.state.selected, None
        order = [app.state.selected] + [t for t in range(len(app.scene.tracks))
                                         if t != app.state.selected]
        for track in order:
            key = pick.nearest(self._keys_px(track), x, y)
            if key is not None:
                return track, key
        return app.state.selected, None

    def _pick_handle(self, x: float, y: float) -> tuple[int, str] | None:
        app = self.app
        i = app.state.selected
        keys = app.shown_doc.tracks[i].keys
        h_in, h_out = pick.handle_world(keys, app.view.motions[i])
        view, size = app.cameras.view(), self._size()
        best = None
        for side, points in (("in", h_in), ("out", h_out)):
            px = pick.screen_points(view, points, *size)
            for k in sorted(app.state.selected_keys):
                if k >= len(keys) or (side == "in" and k == 0) or (
                        side == "out" and k == len(keys) - 1):
                    continue
                d = math.hypot(px[k, 0] - x, px[k, 1] - y)
                if d <= pick.PICK_PX and (best is None or d < best[0]):
                    best = (d, k, side)
        return None if best is None else (best[1], best[2])

    def _pick_segment(self, x: float, y: float) -> tuple[int, float] | None:
        app = self.app
        i = app.state.selected
        keys = app.shown_doc.tracks[i].keys
        xy, segs, u = pick.bezier_samples(keys)
        if len(segs) == 0:
            return None
        z = pick.key_heights(keys, app.view.motions[i])
        zz = np.repeat(((z[:-1] + z[1:]) / 2)[:, None], len(u), axis=1)
        pts = np.c_[xy.reshape(-1, 2), zz.reshape(-1)]
        px = pick.screen_points(app.cameras.view(), pts, *self._size())
        hit = pick.nearest(px, x, y)
        if hit is None:
            return None
        return int(segs[hit // len(u)]), float(u[hit % len(u)])

    def _pick_vehicle(self, x: float, y: float) -> int | None:
        app = self.app
        pose = app.current_pose()
        low, high = [], []
        for rig in app.shown_doc.rigs:
            d = rig.dimensions
            half = max(d.track_front, d.track_rear) / 2 + 0.2
            r = max(d.wheel_radius_front, d.wheel_radius_rear)
            low.append((-half, -r - 0.8, -r))
            high.append((half, d.wheelbase + r + 0.8, d.ride_height + 1.4))
        origin, direction = self._ray(x, y)
        return pick.pick_box(origin, direction, pose.chassis, np.array(low), np.array(high))

    # -- modal drags --------------------------------------------------------------------------

    def begin(self, kind: str, held: bool = False,
              at: tuple[float, float] | None = None) -> None:
        app = self.app
        if app.state.mode != "edit" or not app.state.selected_keys:
            app.say(f"{kind}: select keys first (click a key in edit mode, E)")
            return
        x, y = at if at is not None else (self.mouse.x, self.mouse.y)
        i = app.state.selected
        keys = tuple(sorted(app.state.selected_keys))
        self.op = Op(kind, i, keys, app.history.doc, (x, y), held=held)
        plane = float(pick.key_heights([app.history.doc.tracks[i].keys[keys[0]]],
                                       app.view.motions[i])[0])
        self.op.extra["plane"] = plane
        self.op.start_xy = self.ground_xy(x, y, plane)
        app.say(f"{kind}: move the mouse; click or Enter confirms, Esc or right click cancels"
                + ("; X / Y lock an axis, Shift fine, digits type a value" if kind == "grab"
                   else "; Shift fine, digits type degrees"))

    def lock(self, axis: str) -> None:
        if self.op is None or self.op.kind != "grab":
            return
        self.op.lock = None if self.op.lock == axis else axis
        self.op.moved = True
        self._move(self.mouse.x, self.mouse.y, False, False, force=True)

    def typed(self, press: KeyPress) -> bool:
        """Digits, '.', '-' and Backspace while grabbing or rotating type an exact value."""
        op = self.op
        if op is None or op.kind not in ("grab", "rotate"):
            return False
        chars = {glfw.KEY_PERIOD: ".", glfw.KEY_KP_DECIMAL: ".", glfw.KEY_MINUS: "-",
                 glfw.KEY_KP_SUBTRACT: "-"}
        chars.update({glfw.KEY_0 + n: str(n) for n in range(10)})
        chars.update({glfw.KEY_KP_0 + n: str(n) for n in range(10)})
        if press.key == glfw.KEY_BACKSPACE:
            op.typed = op.typed[:-1]
        elif press.key in chars:
            op.typed += chars[press.key]
        else:
            return False
        self._move(self.mouse.x, self.mouse.y, False, False, force=True)
        return True

    def _move(self, x: float, y: float, fine: bool, ctrl: bool, force: bool = False) -> None:
        op = self.op
        if op is None:
            return
        if op.kind == "box":
            op.box_end = (x, y)
            return
        last = op.extra.get("last")
        if not force and last == (x, y, fine, ctrl):
            return
        op.extra["last"] = (x, y, fine, ctrl)
        try:
            command = self._command(op, x, y, fine, ctrl)
        except RealtimeError:
            return
        if command is None:
            return
        op.command = command
        op.moved = True
        self.app.show(command.apply(op.base), command.touched(op.base))

    def _command(self, op: Op, x: float, y: float, fine: bool,
                 ctrl: bool) -> edit.Command | None:
        doc, i = op.base, op.track
        value = _number(op.typed)
        if op.kind in ("grab", "rotate"):
            plane = op.extra.get("plane", 0.0)
            g = self.ground_xy(x, y, plane)
            if value is None and (g is None or op.start_xy is None):
                return None
            if op.kind == "grab":
                if value is not None:
                    d = np.array([0.0, value]) if op.lock == "y" else np.array([value, 0.0])
                else:
                    d = (g - op.start_xy) * (FINE if fine else 1.0)
                    if op.lock == "x":
                        d[1] = 0.0
                    elif op.lock == "y":
                        d[0] = 0.0
                return edit.move_keys(doc, i, op.keys, float(d[0]), float(d[1]))
            track = doc.tracks[i]
            pivot = np.mean([[track.keys[k].x, track.keys[k].y] for k in op.keys], axis=0)
            if value is not None:
                angle = value
            else:
                a0 = op.start_xy - pivot
                a1 = g - pivot
                if min(np.hypot(*a0), np.hypot(*a1)) < 1e-3:
                    return None
                angle = math.degrees(math.atan2(a1[1], a1[0]) - math.atan2(a0[1], a0[0]))
                angle = (angle + 180.0) % 360.0 - 180.0
                angle *= FINE if fine else 1.0
            return edit.rotate_keys(doc, i, op.keys, angle, (float(pivot[0]), float(pivot[1])))
        keys = doc.tracks[i].keys
        z = pick.key_heights(keys, self.app.view.motions[i])
        if op.kind == "handle":
            g = self.ground_xy(x, y, float(z[op.keys[0]]))
            if g is None:
                return None
            return edit.drag_handle(doc, i, op.keys[0], op.side, float(g[0]), float(g[1]),
                                    keep_heading=ctrl)
        if op.kind == "bend":
            g = self.ground_xy(x, y, float(z[op.segment]))
            if g is None:
                return None
            op.extra["target"] = g
            return edit.bend_segment(doc, i, op.segment, op.u, float(g[0]), float(g[1]))
        return None

    def confirm(self) -> None:
        op, self.op = self.op, None
        if op is None or op.kind == "box":
            return
        app = self.app
        if op.command is None or not op.moved:
            app.show(app.history.doc, ())
            return
        if op.kind == "bend" and not _bends_towards(op, app.shown_doc):
            app.show(app.history.doc, (op.track,))
            app.say("this stretch cannot bend that way: its keys face along it (handles stay "
                    "on a key's axis); drag a handle end to turn a key, or Ctrl+click the "
                    "path to add one")
            return
        try:
            app.history.do(op.command)
        except RealtimeError as exc:
            app.say(f"cannot {op.command.label}: {exc}")
            app.show(app.history.doc, (op.track,))
            return
        app.show(app.history.doc, ())
        app.say(f"{op.command.label}  (Ctrl+Z undoes)")

    def cancel(self) -> None:
        op, self.op = self.op, None
        self._pending = None
        if op is None:
            return
        if op.command is not None:
            self.app.show(self.app.history.doc, op.command.touched(op.base))
        if op.kind != "box":
            self.app.say(f"{op.kind} cancelled")

    def panel_edit(self, request: object) -> None:
        """An edit from a panel (timeline, curve, rig): preview or commit."""
        if not isinstance(request, PanelEdit):
            raise TypeError(f"unknown panel request {request!r}")
        app = self.app
        cmd = request.command
        if request.final:
            if app.do_edit(cmd):
                app.say(f"{cmd.label}  (Ctrl+Z undoes)")
            return
        try:
            doc = cmd.apply(app.history.doc)
        except RealtimeError as exc:
            app.say(str(exc))
            return
        app.show(doc, cmd.touched(app.history.doc))

    # -- one-shot edits ---------------------------------------------------------------------

    def select_keys(self, keys: object) -> None:
        app = self.app
        count = len(app.shown_doc.tracks[app.state.selected].keys)
        app.state.selected_keys = frozenset(int(k) for k in keys if 0 <= int(k) < count)  # type: ignore[attr-defined]
        self.refresh_selection()

    def select_all(self) -> None:
        app = self.app
        count = len(app.shown_doc.tracks[app.state.selected].keys)
        everything = frozenset(range(count))
        self.select_keys(frozenset() if app.state.selected_keys == everything else everything)

    def _selected(self, what: str) -> tuple[int, tuple[int, ...]] | None:
        app = self.app
        if not app.state.selected_keys:
            app.say(f"{what}: select keys first (click a key)")
            return None
        return app.state.selected, tuple(sorted(app.state.selected_keys))

    def delete_selected(self) -> None:
        chosen = self._selected("delete")
        if chosen is not None:
            try:
                cmd = edit.delete_keys(self.app.history.doc, *chosen)
            except RealtimeError as exc:
                self.app.say(str(exc))
                return
            self.app.state.selected_keys = frozenset()
            if self.app.do_edit(cmd):
                self.app.say(f"deleted {len(chosen[1])} key(s)  (Ctrl+Z undoes)")

    def toggle_reverse(self) -> None:
        chosen = self._selected("reverse")
        if chosen is not None:
            self.app.do_edit(edit.toggle_reverse(self.app.history.doc, *chosen))

    def reset_handles(self) -> None:
        chosen = self._selected("reset handles")
        if chosen is not None:
            self.app.do_edit(edit.reset_handles(self.app.history.doc, *chosen))

    def insert_at_playhead(self) -> None:
        app = self.app
        i = app.state.selected
        motion = app.view.motions[i]
        f = min(max(app.playback.frame, 0), motion.frame_count - 1)
        self._insert(i, app.playback.frame / app.playback.fps, motion.intent_xy[f],
                     float(motion.intent_heading[f]))

    def _insert_on_path(self, x: float, y: float) -> None:
        app = self.app
        i = app.state.selected
        motion = app.view.motions[i]
        z = pick.LIFT + motion.contact[:, 2:4, 2].mean(axis=1)
        px = pick.screen_points(app.cameras.view(), np.c_[motion.intent_xy, z], *self._size())
        f = pick.nearest(px, x, y, pick.PICK_PX * 1.5)
        if f is None:
            app.say("Ctrl+click on the selected vehicle's path to insert a key there")
            return
        self._insert(i, f / motion.fps, motion.intent_xy[f], float(motion.intent_heading[f]))

    def _insert(self, i: int, t: float, xy: np.ndarray, heading: float) -> None:
        app = self.app
        try:
            cmd = edit.insert_key(app.history.doc, i, t, float(xy[0]), float(xy[1]),
                                  math.degrees(heading))
        except RealtimeError as exc:
            app.say(str(exc))
            return
        if app.do_edit(cmd):
            new = [k for k, key in enumerate(app.history.doc.tracks[i].keys)
                   if abs(key.t - t) < 1e-9]
            app.set_mode("edit")
            self.select_keys(frozenset(new))
            app.say(f"inserted a key at {t:.2f} s  (Ctrl+Z undoes)")

    # -- drawing what is selected -----------------------------------------------------------

    def refresh_selection(self) -> None:
        self.app.refresh_overlays()

    def selection_lines(self) -> tuple[np.ndarray, np.ndarray]:
        """Double orange rings on the selected keys."""
        app = self.app
        i = app.state.selected
        keys = app.shown_doc.tracks[i].keys
        chosen = [k for k in sorted(app.state.selected_keys) if k < len(keys)]
        if not chosen or not app.state.show_keys:
            return np.zeros((0, 2, 3)), np.zeros((0, 2, 4))
        points = pick.key_points(keys, app.view.motions[i])[chosen] + [0.0, 0.0, 0.02]
        ring = np.linspace(0.0, 2 * math.pi, 33)
        circle = np.stack([np.cos(ring), np.sin(ring), np.zeros_like(ring)], axis=1)
        segs = []
        for p in points:
            for radius in (0.95, 1.1):
                c = p + radius * circle
                segs.append(np.stack([c[:-1], c[1:]], axis=1))
        lines = np.concatenate(segs)
        return lines, np.tile(SELECT_RGBA, (len(lines), 2, 1))


BEND_GAIN_M = 0.05  # a bend must bring the path at least this much nearer the mouse,
BEND_NEAR_M = 0.3  # ... unless it ends this near it


def _bends_towards(op: Op, shown: edit.Document) -> bool:
    """The bend moved its segment nearer where the mouse let go (a straight stretch
    between keys that face along it cannot leave its line: its handles lie on it)."""
    target = op.extra.get("target")
    if target is None:
        return True

    def distance(doc: edit.Document) -> float:
        xy = pick.bezier_samples(doc.tracks[op.track].keys, 64)[0][op.segment]
        return float(np.hypot(*(xy - target).T).min())

    before, after = distance(op.base), distance(shown)
    return after <= BEND_NEAR_M or before - after >= BEND_GAIN_M


def _number(text: str) -> float | None:
    try:
        return float(text) if text not in ("", "-", ".", "-.") else None
    except ValueError:
        return None
