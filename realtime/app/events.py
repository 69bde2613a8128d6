"""Window events, owned by the program: every key and mouse event of a frame, in order.

glfw calls back on each event; :class:`EventQueue` keeps them all until the frame's
``drain()`` (so a burst of key presses at a low frame rate takes effect on the next
frame, not one per frame for a minute afterwards). It also decides what the panels
(imgui) see: mouse events always, key presses only while a panel's text field has the
keyboard. So a hotkey never moves imgui's focus (Tab!) and a focused field keeps its keys.
Key releases and modifier keys always reach imgui, so it never sees a key stuck down.
:class:`InputCounts` counts what arrived, for the frame trace (:mod:`realtime.app.trace`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import glfw

MODIFIER_KEYS = frozenset({
    glfw.KEY_LEFT_SHIFT, glfw.KEY_RIGHT_SHIFT, glfw.KEY_LEFT_CONTROL, glfw.KEY_RIGHT_CONTROL,
    glfw.KEY_LEFT_ALT, glfw.KEY_RIGHT_ALT, glfw.KEY_LEFT_SUPER, glfw.KEY_RIGHT_SUPER,
})


@dataclass(frozen=True)
class KeyPress:
    """A key going down (``repeat``: the key's auto-repeat) with glfw MOD_* bits."""

    key: int
    mods: int
    repeat: bool = False


@dataclass(frozen=True)
class Click:
    """A mouse button going down or up at a window position (pixels, y down)."""

    button: int
    down: bool
    x: float
    y: float
    mods: int


@dataclass(frozen=True)
class Mouse:
    """The mouse on one frame: where it is, what is held, what happened."""

    x: float = 0.0
    y: float = 0.0
    held: frozenset[int] = frozenset()
    clicks: tuple[Click, ...] = ()
    scroll: float = 0.0
    mods: int = 0
    over_ui: bool = False  # the panels want this mouse (it is over one of them)


@dataclass
class InputCounts:
    """Window events received so far: every key press, repeat and release (modifiers
    included), every mouse button press and release, every wheel step."""

    keys: int = 0
    buttons: int = 0
    scrolls: int = 0
    leaves: int = 0  # the mouse left the window


@dataclass(frozen=True)
class FrameEvents:
    """Everything the window reported since the last frame."""

    keys: tuple[KeyPress, ...] = ()
    mouse: Mouse = field(default_factory=Mouse)
    close_requested: bool = False


class UiSink(Protocol):
    """What the panels' backend takes (imgui-bundle's python glfw backend has these)."""

    def keyboard_callback(self, window: Any, key: int, scancode: int, action: int,
                          mods: int) -> None: ...
    def char_callback(self, window: Any, char: int) -> None: ...
    def mouse_callback(self, *args: Any) -> None: ...
    def mouse_button_callback(self, window: Any, button: int, action: int,
                              mods: int) -> None: ...
    def scroll_callback(self, window: Any, x: float, y: float) -> None: ...
    def cursor_enter_callback(self, window: Any, entered: int) -> None: ...
    def resize_callback(self, window: Any, width: int, height: int) -> None: ...


class EventQueue:
    """glfw callbacks of one window -> queued events; forwards the panels' share to imgui.

    ``text_focus`` tells whether a panel's text field has the keyboard; ``mouse_over_ui``
    whether the panels want the mouse. Both are read when an event arrives.
    """

    def __init__(self, window: Any) -> None:
        self.window = window
        self.sink: UiSink | None = None
        self.text_focus = lambda: False
        self.mouse_over_ui = lambda: False
        self._keys: list[KeyPress] = []
        self._clicks: list[Click] = []
        self._scroll = 0.0
        self._close = False
        self.counts = InputCounts()
        glfw.set_key_callback(window, self._on_key)
        glfw.set_char_callback(window, self._on_char)
        # The cursor as its motion events leave it (asking glfw costs a round trip to the X
        # server each frame): asked once here.
        self._cursor = tuple(float(v) for v in glfw.get_cursor_pos(window))
        glfw.set_cursor_pos_callback(window, self._on_cursor)
        glfw.set_mouse_button_callback(window, self._on_button)
        glfw.set_scroll_callback(window, self._on_scroll)
        glfw.set_cursor_enter_callback(window, self._on_enter)
        glfw.set_window_size_callback(window, self._on_resize)
        glfw.set_window_close_callback(window, self._on_close)

    def attach(self, sink: UiSink, text_focus, mouse_over_ui) -> None:
        """Route the panels' events to ``sink`` (the imgui backend)."""
        self.sink, self.text_focus, self.mouse_over_ui = sink, text_focus, mouse_over_ui

    # -- glfw callbacks ------------------------------------------------------------------

    def _on_key(self, window: Any, key: int, scancode: int, action: int, mods: int) -> None:
        self.counts.keys += 1
        to_ui = self.sink is not None and (
            action == glfw.RELEASE or key in MODIFIER_KEYS or self.text_focus())
        if to_ui:
            self.sink.keyboard_callback(window, key, scancode, action, mods)
        if action != glfw.RELEASE and key not in MODIFIER_KEYS and not to_ui:
            self._keys.append(KeyPress(key, mods, action == glfw.REPEAT))

    def _on_char(self, window: Any, char: int) -> None:
        if self.sink is not None and self.text_focus():
            self.sink.char_callback(window, char)

    def _on_cursor(self, window: Any, x: float, y: float) -> None:
        self._cursor = (float(x), float(y))
        if self.sink is not None:
            self.sink.mouse_callback(window, x, y)

    def _on_button(self, window: Any, button: int, action: int, mods: int) -> None:
        self.counts.buttons += 1
        if self.sink is not None:
            self.sink.mouse_button_callback(window, button, action, mods)
        x, y = glfw.get_cursor_pos(window)
        self._clicks.append(Click(button, action == glfw.PRESS, float(x), float(y), mods))

    def _on_scroll(self, window: Any, dx: float, dy: float) -> None:
        self.counts.scrolls += 1
        if self.sink is not None:
            self.sink.scroll_callback(window, dx, dy)
        self._scroll += dy

    def _on_enter(self, window: Any, entered: int) -> None:
        # The panels must hear that the mouse left: what it hovered (a plot's coordinates,
        # a tooltip) would stay drawn otherwise.
        if not entered:
            self.counts.leaves += 1
        if self.sink is not None:
            self.sink.cursor_enter_callback(window, entered)

    def _on_resize(self, window: Any, width: int, height: int) -> None:
        if self.sink is not None:
            self.sink.resize_callback(window, width, height)

    def _on_close(self, window: Any) -> None:
        # The program decides (it may ask about unsaved work first).
        glfw.set_window_should_close(window, False)
        self._close = True

    # -- once per frame ------------------------------------------------------------------

    def drain(self) -> FrameEvents:
        """Every event since the last call; the queue is empty afterwards."""
        x, y = self._cursor
        held = frozenset(b for b in (glfw.MOUSE_BUTTON_LEFT, glfw.MOUSE_BUTTON_RIGHT,
                                     glfw.MOUSE_BUTTON_MIDDLE)
                         if glfw.get_mouse_button(self.window, b) == glfw.PRESS)
        mods = 0
        for keys, bit in (((glfw.KEY_LEFT_SHIFT, glfw.KEY_RIGHT_SHIFT), glfw.MOD_SHIFT),
                          ((glfw.KEY_LEFT_CONTROL, glfw.KEY_RIGHT_CONTROL), glfw.MOD_CONTROL),
                          ((glfw.KEY_LEFT_ALT, glfw.KEY_RIGHT_ALT), glfw.MOD_ALT)):
            if any(glfw.get_key(self.window, k) == glfw.PRESS for k in keys):
                mods |= bit
        mouse = Mouse(float(x), float(y), held, tuple(self._clicks), self._scroll, mods,
                      bool(self.mouse_over_ui()))
        out = FrameEvents(tuple(self._keys), mouse, self._close)
        self._keys.clear()
        self._clicks.clear()
        self._scroll = 0.0
        self._close = False
        return out
