"""Shared test fixtures: the one session EGL context, checked for GL errors around each test,
and the one private X server for the window tests.

Only this file creates a GL context for the test session (moderngl's own test layout):
``gl`` gives the session context, reset to the default GL state before and after each
test, and fails a test that leaves a GL error behind.
``xvfb`` starts Xvfb on a free display number and gives its ``DISPLAY`` name.
Every test is checked for leaving the shipped scenes (``scenes/``) as they were: a test
that saves must save copies.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import moderngl
import pytest

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "scenes"


def _shipped_files() -> dict[Path, tuple[int, int]]:
    return {p: (p.stat().st_mtime_ns, p.stat().st_size) for p in SHIPPED.rglob("*")
            if p.is_file()}


@pytest.fixture(autouse=True)
def shipped_scenes_unchanged() -> Iterator[None]:
    """Fail a test that wrote, added or removed a file of the shipped scenes."""
    before = _shipped_files()
    yield
    after = _shipped_files()
    changed = sorted(str(p.relative_to(REPO)) for p in before.keys() | after.keys()
                     if before.get(p) != after.get(p))
    assert not changed, (f"the shipped scene files {changed} changed during this test (or one "
                         "running beside it); tests that save must work on copies")


@pytest.fixture(scope="session")
def gl_session() -> moderngl.Context:
    from realtime.render.context import standalone_context

    ctx = standalone_context()
    yield ctx
    ctx.release()


def reset_state(ctx: moderngl.Context) -> None:
    """GL state back to its defaults (as moderngl's own tests do between tests), so a test
    that leaves blending, culling or a depth test behind cannot change the next."""
    ctx.enable_only(moderngl.NOTHING)
    ctx.blend_func = moderngl.DEFAULT_BLENDING
    ctx.blend_equation = moderngl.FUNC_ADD
    ctx.depth_func = "<"
    ctx.front_face = "ccw"
    ctx.cull_face = "back"
    ctx.wireframe = False
    ctx.polygon_offset = 0.0, 0.0
    ctx.point_size = 1.0


@pytest.fixture
def gl(gl_session: moderngl.Context) -> moderngl.Context:
    """The session EGL context in its default state; GL errors before or after the test
    fail it."""
    assert gl_session.error == "GL_NO_ERROR", "a GL error was pending before this test"
    reset_state(gl_session)
    yield gl_session
    assert gl_session.error == "GL_NO_ERROR", "the test left a GL error behind"
    reset_state(gl_session)


@pytest.fixture(scope="session")
def xvfb() -> Iterator[str]:
    """A private X server on a free display number (Xvfb picks it and tells us): ``":N"``."""
    exe = shutil.which("Xvfb")
    assert exe, "Xvfb is required for the window tests (Debian: apt-get install xvfb)"
    read_fd, write_fd = os.pipe()
    server = subprocess.Popen([exe, "-displayfd", str(write_fd), "-screen", "0", "1024x768x24",
                               "-nolisten", "tcp"], pass_fds=(write_fd,),
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write_fd)
    number = b""
    deadline = time.monotonic() + 10.0
    while not number.endswith(b"\n") and time.monotonic() < deadline:
        chunk = os.read(read_fd, 16)
        if not chunk:
            break
        number += chunk
    os.close(read_fd)
    try:
        assert number.strip(), "Xvfb did not report a display number"
        yield ":" + number.decode().strip()
    finally:
        server.terminate()
        server.wait(timeout=10)
