"""The hotkey table: keys by context, exact modifiers, rebinding and its errors."""

from __future__ import annotations

import glfw
import pytest

from realtime.app.actions import Act, ActionTable, key_text, load_bindings, parse_key
from realtime.errors import RealtimeError

CTRL, SHIFT = glfw.MOD_CONTROL, glfw.MOD_SHIFT


def test_one_key_means_what_its_context_says():
    table = ActionTable.default()
    assert table.resolve(glfw.KEY_X, 0, "edit") == Act.DELETE_KEY
    assert table.resolve(glfw.KEY_X, 0, "drag") == Act.LOCK_X
    assert table.resolve(glfw.KEY_X, 0, "play") is None
    assert table.resolve(glfw.KEY_SPACE, 0, "play") == Act.PLAY_PAUSE
    assert table.resolve(glfw.KEY_SPACE, 0, "drive") is None  # the handbrake there
    assert table.resolve(glfw.KEY_R, 0, "drive") is None  # the reverse gear there
    assert table.resolve(glfw.KEY_ENTER, 0, "drag") == Act.CONFIRM
    assert table.resolve(glfw.KEY_Y, 0, "confirm") == Act.ANSWER_SAVE
    assert table.resolve(glfw.KEY_H, 0, "confirm") is None  # only the question's keys


@pytest.mark.parametrize("context", ["play", "drive", "edit", "drag", "confirm"])
def test_escape_is_live_everywhere(context):
    assert ActionTable.default().resolve(glfw.KEY_ESCAPE, 0, context) == Act.ESCAPE


def test_modifiers_must_match():
    table = ActionTable.default()
    assert table.resolve(glfw.KEY_Z, CTRL, "edit") == Act.UNDO
    assert table.resolve(glfw.KEY_Z, CTRL | SHIFT, "edit") == Act.REDO
    assert table.resolve(glfw.KEY_Y, CTRL, "play") == Act.REDO
    assert table.resolve(glfw.KEY_Z, 0, "edit") is None
    assert table.resolve(glfw.KEY_S, CTRL, "drive") == Act.SAVE
    assert table.resolve(glfw.KEY_RIGHT, SHIFT, "play") == Act.STEP_FORWARD  # Shift falls back
    assert table.resolve(glfw.KEY_TAB, SHIFT, "play") == Act.PREVIOUS_VEHICLE


def test_auto_repeat_only_fires_repeatable_actions():
    table = ActionTable.default()
    assert table.resolve(glfw.KEY_RIGHT, 0, "play", repeat=True) == Act.STEP_FORWARD
    assert table.resolve(glfw.KEY_H, 0, "play", repeat=True) is None


def test_rebinding_replaces_the_keys_and_keeps_the_contexts():
    table = ActionTable.default().rebind("next_camera", ["v", "ctrl+shift+c"])
    assert table.resolve(glfw.KEY_V, 0, "play") == Act.NEXT_CAMERA
    assert table.resolve(glfw.KEY_C, CTRL | SHIFT, "drive") == Act.NEXT_CAMERA
    assert table.resolve(glfw.KEY_C, 0, "play") is None
    assert ActionTable.default().resolve(glfw.KEY_C, 0, "play") == Act.NEXT_CAMERA
    assert table.keys_for(Act.NEXT_CAMERA) == ["V", "Ctrl+Shift+C"]


def test_key_text_round_trips():
    for text in ("ctrl+shift+z", "f5", "escape", "tab", "x", "alt+h"):
        assert parse_key(key_text(*parse_key(text))) == parse_key(text)


def test_bad_bindings_say_what_is_wrong(tmp_path):
    with pytest.raises(RealtimeError, match="unknown modifier 'cmd'"):
        parse_key("cmd+z")
    with pytest.raises(RealtimeError, match="unknown key 'banana'"):
        parse_key("ctrl+banana")
    with pytest.raises(RealtimeError, match="unknown action"):
        ActionTable.default().rebind("fly", ["f"])
    path = tmp_path / "keys.toml"
    path.write_text('undo = ["ctrl+u"]\nnext_camera = "c"\n', encoding="utf-8")
    with pytest.raises(RealtimeError, match=r"keys.toml.*next_camera"):
        load_bindings(path)
    path.write_text('undo = ["ctrl+u"]\n', encoding="utf-8")
    assert load_bindings(path).resolve(glfw.KEY_U, CTRL, "edit") == Act.UNDO
