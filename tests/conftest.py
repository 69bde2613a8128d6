"""Shared test fixtures: the one session EGL context, checked for GL errors around each test.

Only this file creates a GL context for the test session (moderngl's own test layout):
``gl`` gives the session context and fails a test that leaves a GL error behind.
"""

from __future__ import annotations

from pathlib import Path

import moderngl
import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def gl_session() -> moderngl.Context:
    from realtime.render.context import standalone_context

    ctx = standalone_context()
    yield ctx
    ctx.release()


@pytest.fixture
def gl(gl_session: moderngl.Context) -> moderngl.Context:
    """The session EGL context; GL errors before or after the test fail it."""
    assert gl_session.error == "GL_NO_ERROR", "a GL error was pending before this test"
    yield gl_session
    assert gl_session.error == "GL_NO_ERROR", "the test left a GL error behind"
