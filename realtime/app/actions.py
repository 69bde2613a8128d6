"""The hotkey table: key presses -> named program actions, by context, rebindable.

Driving keys (throttle, steer, ...) live in :mod:`realtime.app.input`; this table holds
everything else the program does on a key press. A binding names a key, its modifiers
and the contexts it is live in, so one key can mean different things where it is used
(X deletes keys in edit mode and locks the X axis while a key is grabbed, as in
Blender). Contexts: the modes ``play``, ``drive``, ``record``, ``edit``, plus ``drag``
(a grab, rotate or handle drag is in progress) and ``confirm`` (the program asks a
question, e.g. whether to save before quitting). Only one context is live at a time;
bindings with no contexts are live in all but ``confirm`` and ``drag``.

Bindings are written as text (``"ctrl+shift+z"``) so a user file can rebind them:
``ActionTable.default().rebind("undo", ["ctrl+z", "alt+backspace"])``.
"""

from __future__ import annotations

import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path

import glfw

from realtime.errors import FileFormatError, RealtimeError

MODES = ("play", "drive", "record", "edit")
CONTEXTS = (*MODES, "drag", "confirm")
MOD_MASK = glfw.MOD_SHIFT | glfw.MOD_CONTROL | glfw.MOD_ALT | glfw.MOD_SUPER


class Act(StrEnum):
    """Everything a hotkey or a panel button can ask the program to do."""

    PLAY_PAUSE = "play_pause"
    STEP_FORWARD = "step_forward"
    STEP_BACK = "step_back"
    FIRST_FRAME = "first_frame"
    LAST_FRAME = "last_frame"
    TOGGLE_LOOP = "toggle_loop"
    DRIVE = "drive"  # start / stop driving the selected vehicle
    RECORD = "record"  # arm / stop recording the selected vehicle
    RECORD_SPEED = "record_speed"  # recording speed: 1x, 0.5x, 0.25x (slow motion)
    USE_TAKE = "use_take"  # make one of the selected track's takes active (panel)
    ADD_VEHICLE = "add_vehicle"  # a parked vehicle with a scene rig, to record next
    EDIT = "edit"  # enter / leave edit mode
    NEXT_VEHICLE = "next_vehicle"
    PREVIOUS_VEHICLE = "previous_vehicle"
    NEXT_CAMERA = "next_camera"
    TOGGLE_UI = "toggle_ui"
    RELOAD_SHADERS = "reload_shaders"
    SCREENSHOT = "screenshot"
    ESCAPE = "escape"  # leave the current mode, cancel a drag, or ask to quit
    QUIT = "quit"
    UNDO = "undo"
    REDO = "redo"
    SAVE = "save"
    GRAB = "grab"
    ROTATE = "rotate"
    LOCK_X = "lock_x"
    LOCK_Y = "lock_y"
    CONFIRM = "confirm"  # finish a drag
    INSERT_KEY = "insert_key"
    DELETE_KEY = "delete_key"
    TOGGLE_REVERSE = "toggle_reverse"
    RESET_HANDLES = "reset_handles"
    SELECT_ALL = "select_all"
    ANSWER_SAVE = "answer_save"  # the quit question: save, then quit
    ANSWER_DISCARD = "answer_discard"  # quit without saving
    # Panel-only actions (no default key); their value travels in Request.value.
    SET_MODE = "set_mode"
    SELECT_VEHICLE = "select_vehicle"
    SELECT_KEYS = "select_keys"
    SCRUB = "scrub"
    SET_RATE = "set_rate"
    SET_LOOP = "set_loop"
    SET_CAMERA = "set_camera"
    SET_SCENE_CAMERA = "set_scene_camera"
    SET_SHOW = "set_show"
    SET_PLAY_RANGE = "set_play_range"
    SAVE_RIG_AS = "save_rig_as"


@dataclass(frozen=True)
class Request:
    """One thing to do this frame: an action and its value (a frame, a name, ...)."""

    act: Act
    value: object = None


@dataclass(frozen=True)
class Binding:
    """A key with exact modifiers (glfw MOD_* bits), live in ``contexts`` (empty: all)."""

    key: int
    mods: int = 0
    contexts: frozenset[str] = frozenset()
    repeat: bool = False  # also fire on the key's auto-repeat

    def live_in(self, context: str) -> bool:
        if self.contexts:
            return context in self.contexts
        return context not in ("confirm", "drag")


_NAMED_KEYS = {
    "space": glfw.KEY_SPACE, "enter": glfw.KEY_ENTER, "return": glfw.KEY_ENTER,
    "kp_enter": glfw.KEY_KP_ENTER, "tab": glfw.KEY_TAB, "escape": glfw.KEY_ESCAPE,
    "esc": glfw.KEY_ESCAPE, "backspace": glfw.KEY_BACKSPACE, "delete": glfw.KEY_DELETE,
    "insert": glfw.KEY_INSERT, "home": glfw.KEY_HOME, "end": glfw.KEY_END,
    "left": glfw.KEY_LEFT, "right": glfw.KEY_RIGHT, "up": glfw.KEY_UP, "down": glfw.KEY_DOWN,
    "comma": glfw.KEY_COMMA, "period": glfw.KEY_PERIOD, ",": glfw.KEY_COMMA,
    ".": glfw.KEY_PERIOD, "page_up": glfw.KEY_PAGE_UP, "page_down": glfw.KEY_PAGE_DOWN,
}
_NAMED_KEYS.update({f"f{n}": getattr(glfw, f"KEY_F{n}") for n in range(1, 13)})
_MODS = {"ctrl": glfw.MOD_CONTROL, "shift": glfw.MOD_SHIFT, "alt": glfw.MOD_ALT,
         "super": glfw.MOD_SUPER}


def parse_key(text: str, where: str = "key binding") -> tuple[int, int]:
    """``"ctrl+shift+z"`` -> (glfw key, mods). Raises RealtimeError naming ``where``."""
    parts = [p.strip().lower() for p in text.split("+") if p.strip()]
    if not parts:
        raise RealtimeError(f"{where}: empty key {text!r}; expected e.g. 'ctrl+z' or 'f5'")
    mods = 0
    for name in parts[:-1]:
        if name not in _MODS:
            raise RealtimeError(f"{where}: {text!r}: unknown modifier {name!r}; expected "
                                f"one of {sorted(_MODS)}")
        mods |= _MODS[name]
    name = parts[-1]
    if len(name) == 1 and (name.isalpha() or name.isdigit()):
        return ord(name.upper()), mods
    if name in _NAMED_KEYS:
        return _NAMED_KEYS[name], mods
    raise RealtimeError(f"{where}: {text!r}: unknown key {name!r}; expected a letter, a digit "
                        f"or one of {sorted(_NAMED_KEYS)}")


def key_text(key: int, mods: int = 0) -> str:
    """The inverse of :func:`parse_key`, for menus and the README (``Ctrl+Shift+Z``)."""
    names = {v: k for k, v in _NAMED_KEYS.items() if k not in ("return", "esc", ",", ".")}
    base = chr(key) if 32 < key < 127 and chr(key).isalnum() else names.get(key, f"key{key}")
    prefix = [m.capitalize() for m, bit in _MODS.items() if mods & bit]
    return "+".join([*prefix, base.upper() if len(base) == 1 else base.capitalize()])


def _b(text: str, contexts: Iterable[str] = (), repeat: bool = False) -> Binding:
    key, mods = parse_key(text, "default hotkeys")
    return Binding(key, mods, frozenset(contexts), repeat)


VIEW = ("play", "edit")  # the modes where the playhead is the user's (not driving)
EDIT = ("edit",)

DEFAULT_BINDINGS: Mapping[Act, tuple[Binding, ...]] = {
    Act.PLAY_PAUSE: (_b("space", VIEW),),
    Act.STEP_FORWARD: (_b("right", VIEW, True), _b("period", VIEW, True)),
    Act.STEP_BACK: (_b("left", VIEW, True), _b("comma", VIEW, True)),
    Act.FIRST_FRAME: (_b("home", VIEW),),
    Act.LAST_FRAME: (_b("end", VIEW),),
    Act.TOGGLE_LOOP: (_b("l", ("play", "edit", "drive")),),
    Act.DRIVE: (_b("enter", ("play", "edit", "drive")), _b("kp_enter", ("play", "drive"))),
    Act.RECORD: (_b("shift+r", ("play", "record", "edit")),),
    Act.RECORD_SPEED: (_b("ctrl+shift+r", ("play", "edit")),),
    Act.ADD_VEHICLE: (_b("shift+n", ("play", "edit")),),
    Act.EDIT: (_b("e", ("play", "edit")),),
    Act.NEXT_VEHICLE: (_b("tab", ("play", "edit", "drive")),),
    Act.PREVIOUS_VEHICLE: (_b("shift+tab", ("play", "edit", "drive")),),
    Act.NEXT_CAMERA: (_b("c"),),
    Act.TOGGLE_UI: (_b("h"),),
    Act.RELOAD_SHADERS: (_b("f5"),),
    Act.SCREENSHOT: (_b("f12", CONTEXTS),),
    Act.ESCAPE: (_b("escape", CONTEXTS),),
    Act.QUIT: (_b("ctrl+q"),),
    Act.UNDO: (_b("ctrl+z", VIEW, True),),
    Act.REDO: (_b("ctrl+shift+z", VIEW, True), _b("ctrl+y", VIEW, True)),
    Act.SAVE: (_b("ctrl+s"),),
    Act.GRAB: (_b("g", EDIT),),
    Act.ROTATE: (_b("r", EDIT),),
    Act.LOCK_X: (_b("x", ("drag",)),),
    Act.LOCK_Y: (_b("y", ("drag",)),),
    Act.CONFIRM: (_b("enter", ("drag",)), _b("kp_enter", ("drag",))),
    Act.INSERT_KEY: (_b("i", VIEW),),
    Act.DELETE_KEY: (_b("x", EDIT), _b("delete", EDIT)),
    Act.TOGGLE_REVERSE: (_b("v", EDIT),),
    Act.RESET_HANDLES: (_b("alt+h", EDIT),),
    Act.SELECT_ALL: (_b("a", EDIT), _b("ctrl+a", EDIT)),
    Act.ANSWER_SAVE: (_b("y", ("confirm",)), _b("s", ("confirm",)),
                      _b("enter", ("confirm",))),
    Act.ANSWER_DISCARD: (_b("n", ("confirm",)), _b("d", ("confirm",))),
}


@dataclass
class ActionTable:
    """Which key fires which action in which context."""

    bindings: dict[Act, tuple[Binding, ...]] = field(default_factory=dict)

    @classmethod
    def default(cls) -> ActionTable:
        return cls(dict(DEFAULT_BINDINGS))

    def rebind(self, act: Act | str, keys: Sequence[str],
               contexts: Iterable[str] | None = None) -> ActionTable:
        """Replace an action's keys (text like ``"ctrl+z"``); keeps its contexts by default."""
        try:
            act = Act(act)
        except ValueError:
            raise RealtimeError(f"unknown action {act!r}; expected one of "
                                f"{[a.value for a in Act]}") from None
        old = self.bindings.get(act, ())
        if contexts is None:
            ctx = old[0].contexts if old else frozenset()
        else:
            ctx = frozenset(contexts)
            unknown = ctx - set(CONTEXTS)
            if unknown:
                raise RealtimeError(f"action {act.value}: unknown contexts {sorted(unknown)}; "
                                    f"expected some of {list(CONTEXTS)}")
        repeat = bool(old and old[0].repeat)
        new = tuple(Binding(*parse_key(k, f"action {act.value}"), ctx, repeat) for k in keys)
        return ActionTable({**self.bindings, act: new})

    def resolve(self, key: int, mods: int, context: str, repeat: bool = False) -> Act | None:
        """The action a key press fires in ``context``, or ``None``.

        Modifiers must match exactly, except that Shift alone falls back to the unshifted
        binding when no shifted one exists (Shift+Right still steps a frame).
        """
        mods &= MOD_MASK
        found = self._find(key, mods, context, repeat)
        if found is None and mods == glfw.MOD_SHIFT:
            found = self._find(key, 0, context, repeat)
        return found

    def _find(self, key: int, mods: int, context: str, repeat: bool) -> Act | None:
        for act, bindings in self.bindings.items():
            for b in bindings:
                if b.key == key and b.mods == mods and b.live_in(context) and (
                        b.repeat or not repeat):
                    return act
        return None

    def keys_for(self, act: Act) -> list[str]:
        return [key_text(b.key, b.mods) for b in self.bindings.get(act, ())]


def load_bindings(path: str | Path, base: ActionTable | None = None) -> ActionTable:
    """A TOML file of ``action = ["ctrl+z", ...]`` lines applied over ``base``."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise FileFormatError(path, None, f"cannot read: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise FileFormatError(path, None, f"not valid TOML: {exc}") from None
    table = base or ActionTable.default()
    for name, keys in data.items():
        if not (isinstance(keys, list) and all(isinstance(k, str) for k in keys)):
            raise FileFormatError(path, name, "expected a list of keys like [\"ctrl+z\"]")
        try:
            table = table.rebind(name, keys)
        except RealtimeError as exc:
            raise FileFormatError(path, name, str(exc)) from None
    return table
