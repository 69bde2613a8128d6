"""The one GL context factory: a glfw window for the program, standalone EGL for headless work.

Nothing else in the code base creates a GL context. ``standalone_context()`` gives a
headless moderngl context through EGL (Mesa's llvmpipe on a machine without a GPU);
``open_window()`` opens a glfw window with a core-profile context and wraps it for
moderngl. ``display_problem()`` says, before anything is opened, why a window cannot be
shown (no display server), so callers can fall back to headless work.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from typing import Any

import moderngl

from realtime.errors import RealtimeError

GL_VERSION = 330


class NoDisplayError(RealtimeError):
    """A window was asked for where no display is available."""


def standalone_context() -> moderngl.Context:
    """A headless GL 3.3+ context through EGL (no display needed)."""
    try:
        ctx = moderngl.create_standalone_context(require=GL_VERSION, backend="egl")
    except Exception as exc:  # moderngl raises plain Exception subclasses here
        raise RealtimeError(
            f"cannot create a headless OpenGL context through EGL ({exc}); install Mesa's "
            "EGL drivers (Debian: libegl1 libegl-mesa0 libgl1-mesa-dri)"
        ) from None
    return ctx


def display_problem() -> str | None:
    """Why no window can be opened here, or ``None`` when a display looks available."""
    if sys.platform.startswith("linux"):
        if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
            return "no display available (neither DISPLAY nor WAYLAND_DISPLAY is set)"
    return None


@dataclass
class Window:
    """A glfw window and the moderngl context wrapping its GL context.

    The framebuffer's size is asked of the display once and then kept from glfw's
    framebuffer-size events: asking costs a round trip to the X server (a millisecond
    under load), and the window loop needs it every frame.
    """

    handle: Any
    ctx: moderngl.Context
    _size: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        import glfw

        width, height = glfw.get_framebuffer_size(self.handle)
        self._size = (int(width), int(height))

        def resized(_window: Any, width: int, height: int) -> None:
            self._size = (int(width), int(height))

        self._on_resize = resized  # glfw keeps no reference of its own
        glfw.set_framebuffer_size_callback(self.handle, resized)

    @property
    def framebuffer_size(self) -> tuple[int, int]:
        return self._size

    def swap(self) -> None:
        import glfw

        glfw.swap_buffers(self.handle)

    def close(self) -> None:
        import glfw

        self.ctx.release()
        glfw.destroy_window(self.handle)
        glfw.terminate()


def open_window(width: int, height: int, title: str, vsync: bool = True,
                visible: bool = True) -> Window:
    """Open a glfw window with a GL 3.3 core context; raises :class:`NoDisplayError`."""
    problem = display_problem()
    if problem is not None:
        raise NoDisplayError(problem)
    import glfw

    glfw.set_error_callback(None)
    if not glfw.init():
        raise NoDisplayError("glfw could not connect to a display")
    glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
    glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
    glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
    glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
    # No multisampling in the window: the 3D view is drawn offscreen at the quality tier's
    # own anti-aliasing (realtime.render.quality) and scaled in; panels draw their own.
    glfw.window_hint(glfw.SAMPLES, 0)
    # No depth or stencil either: the window only receives the scaled 3D view and the
    # panels, and without them llvmpipe copies those on its fast 2D path.
    glfw.window_hint(glfw.DEPTH_BITS, 0)
    glfw.window_hint(glfw.STENCIL_BITS, 0)
    glfw.window_hint(glfw.VISIBLE, visible)
    handle = glfw.create_window(int(width), int(height), title, None, None)
    if not handle:
        glfw.terminate()
        raise NoDisplayError("the display refused an OpenGL 3.3 core window")
    glfw.make_context_current(handle)
    glfw.swap_interval(1 if vsync else 0)
    return Window(handle=handle, ctx=moderngl.create_context(require=GL_VERSION))
