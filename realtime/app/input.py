"""Keyboard and gamepad -> one :class:`Controls` snapshot per frame.

The vehicle reads actions, never keys: an action table maps keyboard keys and glfw
standard-gamepad buttons and axes to driving actions (raylib's input actions). The
mapping is pure: :class:`InputMapper` takes a set of pressed key codes and a gamepad
state (``buttons``, ``axes`` as ``glfw.get_gamepad_state`` returns them), so tests and
scripts feed synthetic states through the same path the window does.
:class:`GlfwInputPoller` is the thin part that reads glfw once per frame.

Conventions: ``steer`` is -1..1 with +1 = full left (a positive steering angle turns
left); ``throttle`` and ``brake`` are 0..1; ``reverse`` is the selected gear (toggled by
an action, so it is state, not a held key); ``reset`` is true for the one frame on which
its button went down.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import Any, Protocol

import glfw

from realtime.errors import RealtimeError


@dataclass(frozen=True)
class Controls:
    """What the driver asks for on one frame. Immutable; build a new one per frame."""

    throttle: float = 0.0  # 0..1
    brake: float = 0.0  # 0..1
    steer: float = 0.0  # -1..1, +1 = full left
    handbrake: bool = False
    reverse: bool = False  # reverse gear selected
    reset: bool = False  # put the vehicle back at its start (one frame, on press)
    record: bool = False  # start / stop recording (one frame, on press: the gamepad's Y)

    def __post_init__(self) -> None:
        for name, low in (("throttle", 0.0), ("brake", 0.0), ("steer", -1.0)):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and low <= value <= 1.0):
                raise ValueError(f"Controls.{name} must lie in [{low:g}, 1], got {value!r}")


NEUTRAL = Controls()


class Action(StrEnum):
    """Driving actions that keys and gamepad buttons are bound to."""

    THROTTLE = "throttle"
    BRAKE = "brake"
    STEER_LEFT = "steer_left"
    STEER_RIGHT = "steer_right"
    HANDBRAKE = "handbrake"
    REVERSE_GEAR = "reverse_gear"  # toggles the gear on press
    RESET = "reset"  # fires once on press
    RECORD = "record"  # fires once on press: arm / stop a recording


DEFAULT_KEYS: Mapping[Action, tuple[int, ...]] = {
    Action.THROTTLE: (glfw.KEY_UP, glfw.KEY_W),
    Action.BRAKE: (glfw.KEY_DOWN, glfw.KEY_S),
    Action.STEER_LEFT: (glfw.KEY_LEFT, glfw.KEY_A),
    Action.STEER_RIGHT: (glfw.KEY_RIGHT, glfw.KEY_D),
    Action.HANDBRAKE: (glfw.KEY_SPACE,),
    Action.REVERSE_GEAR: (glfw.KEY_R,),
    Action.RESET: (glfw.KEY_BACKSPACE,),
}

DEFAULT_BUTTONS: Mapping[Action, tuple[int, ...]] = {
    Action.HANDBRAKE: (glfw.GAMEPAD_BUTTON_A,),
    Action.REVERSE_GEAR: (glfw.GAMEPAD_BUTTON_B,),
    Action.RESET: (glfw.GAMEPAD_BUTTON_BACK,),
    Action.RECORD: (glfw.GAMEPAD_BUTTON_Y,),
    Action.STEER_LEFT: (glfw.GAMEPAD_BUTTON_DPAD_LEFT,),
    Action.STEER_RIGHT: (glfw.GAMEPAD_BUTTON_DPAD_RIGHT,),
}

GAMEPAD_BUTTONS = glfw.GAMEPAD_BUTTON_LAST + 1  # 15
GAMEPAD_AXES = glfw.GAMEPAD_AXIS_LAST + 1  # 6


@dataclass(frozen=True)
class DeadZone:
    """Inner dead zone and outer saturation, rescaled so the output is continuous.

    Magnitudes below ``inner`` read 0, above ``outer`` read 1, linear in between; the
    result is raised to ``exponent`` (1 = linear; > 1 gives finer control near centre).
    ``radial`` applies the zone to the stick's length (no cross-shaped artefacts);
    otherwise to each axis on its own.
    """

    inner: float = 0.1
    outer: float = 0.95
    exponent: float = 1.0
    radial: bool = False

    def __post_init__(self) -> None:
        if not 0.0 <= self.inner < self.outer <= 1.0:
            raise ValueError(
                f"DeadZone needs 0 <= inner < outer <= 1, got inner={self.inner}, "
                f"outer={self.outer}"
            )
        if self.exponent <= 0:
            raise ValueError(f"DeadZone.exponent must be > 0, got {self.exponent}")

    def magnitude(self, m: float) -> float:
        """Rescale a non-negative magnitude to 0..1."""
        t = (m - self.inner) / (self.outer - self.inner)
        t = min(max(t, 0.0), 1.0)
        return t**self.exponent

    def axis(self, value: float) -> float:
        """A signed axis -1..1 through the zone (axial)."""
        return math.copysign(self.magnitude(abs(value)), value) if value else 0.0

    def stick(self, x: float, y: float) -> tuple[float, float]:
        """A two-axis stick through the zone, radial or axial."""
        if not self.radial:
            return self.axis(x), self.axis(y)
        m = math.hypot(x, y)
        if m <= self.inner:
            return 0.0, 0.0
        scale = self.magnitude(m) / m
        return max(-1.0, min(1.0, x * scale)), max(-1.0, min(1.0, y * scale))


def trigger_value(raw: float, zone: DeadZone) -> float:
    """A glfw trigger axis (-1 released .. +1 fully pressed) as 0..1 through ``zone``."""
    return zone.magnitude(min(max((raw + 1.0) * 0.5, 0.0), 1.0))


def ramp(current: float, target: float, dt: float, rise: float, fall: float) -> float:
    """Move ``current`` towards ``target`` by at most ``rise * dt`` away from zero and
    ``fall * dt`` back towards zero (both per second); crossing zero uses both."""
    if target == current:
        return current
    if abs(target) > abs(current) and target * current >= 0:
        step = rise * dt
    elif target * current < 0:
        # Counter-steering: return to centre, then build up the other way.
        to_zero = abs(current) / fall if fall > 0 else math.inf
        if dt <= to_zero:
            return current - math.copysign(fall * dt, current)
        rest = min((dt - to_zero) * rise, abs(target))
        return math.copysign(rest, target)
    else:
        step = fall * dt
    if abs(target - current) <= step:
        return target
    return current + math.copysign(step, target - current)


@dataclass(frozen=True)
class InputTuning:
    """How raw device states become controls."""

    steer_zone: DeadZone = field(default_factory=lambda: DeadZone(0.12, 0.95, radial=True))
    trigger_zone: DeadZone = field(default_factory=lambda: DeadZone(0.04, 0.97))
    key_steer_rise: float = 3.0  # per second: full lock in 1/3 s when a steer key is held
    key_steer_return: float = 5.0  # per second: self-centring when no steer key is held
    ignore_untouched_triggers: bool = True  # see InputMapper

    def __post_init__(self) -> None:
        if self.key_steer_rise <= 0 or self.key_steer_return <= 0:
            raise ValueError("InputTuning key steer rates must be > 0 per second")


class GamepadState(Protocol):
    """What ``glfw.get_gamepad_state`` returns: 15 buttons (0/1) and 6 axes (-1..1)."""

    buttons: Sequence[int]
    axes: Sequence[float]


@dataclass(frozen=True)
class GamepadBindings:
    """Which standard-mapping axes and buttons drive (glfw GAMEPAD_* indices)."""

    steer_axis: int = glfw.GAMEPAD_AXIS_LEFT_X
    steer_axis_y: int = glfw.GAMEPAD_AXIS_LEFT_Y  # for the radial dead zone only
    throttle_axis: int = glfw.GAMEPAD_AXIS_RIGHT_TRIGGER
    brake_axis: int = glfw.GAMEPAD_AXIS_LEFT_TRIGGER
    buttons: Mapping[Action, tuple[int, ...]] = field(default_factory=lambda: dict(DEFAULT_BUTTONS))

    def __post_init__(self) -> None:
        for name in ("steer_axis", "steer_axis_y", "throttle_axis", "brake_axis"):
            if not 0 <= getattr(self, name) < GAMEPAD_AXES:
                raise ValueError(f"GamepadBindings.{name} must be 0..{GAMEPAD_AXES - 1}")
        _check_table(self.buttons, GAMEPAD_BUTTONS, "gamepad button")


def _check_table(table: Mapping[Action, Iterable[int]], limit: int | None, what: str) -> None:
    for action, codes in table.items():
        if not isinstance(action, Action):
            names = [a.value for a in Action]
            raise ValueError(f"unknown action {action!r}; expected one of {names}")
        for code in codes:
            if limit is not None and not 0 <= code < limit:
                raise ValueError(f"{what} {code} for {action.value} is out of range 0..{limit - 1}")


def actions_from_keys(
    keys: Collection[int], table: Mapping[Action, tuple[int, ...]]
) -> set[Action]:
    """The actions whose bound keys are in ``keys`` (a set of pressed key codes)."""
    return {action for action, codes in table.items() if any(c in keys for c in codes)}


def _unpack_gamepad(state: GamepadState | tuple) -> tuple[Sequence[int], Sequence[float]]:
    if isinstance(state, tuple) and len(state) == 2 and not hasattr(state, "axes"):
        buttons, axes = state
    else:
        buttons, axes = state.buttons, state.axes
    if len(buttons) < GAMEPAD_BUTTONS or len(axes) < GAMEPAD_AXES:
        raise ValueError(
            f"gamepad state needs {GAMEPAD_BUTTONS} buttons and {GAMEPAD_AXES} axes "
            f"(glfw standard mapping), got {len(buttons)} and {len(axes)}"
        )
    return buttons, axes


class InputMapper:
    """Turns raw device states into one :class:`Controls` per frame.

    Holds the little state input needs: the eased keyboard steering, the gear, the
    previous frame's actions (for press edges) and which triggers have been touched.
    Some drivers report an untouched trigger as 0 (half pressed) until it first moves;
    with ``ignore_untouched_triggers`` a trigger counts as released until it has read a
    value other than exactly 0.
    """

    def __init__(
        self,
        keys: Mapping[Action, tuple[int, ...]] | None = None,
        gamepad: GamepadBindings | None = None,
        tuning: InputTuning | None = None,
    ) -> None:
        self.keys = dict(DEFAULT_KEYS if keys is None else keys)
        _check_table(self.keys, None, "key")
        self.gamepad = gamepad or GamepadBindings()
        self.tuning = tuning or InputTuning()
        self.reset_state()

    def reset_state(self, reverse: bool = False) -> None:
        """Forget held keys, eased steering and trigger history; set the gear."""
        self._key_steer = 0.0
        self._reverse = reverse
        self._previous: set[Action] = set()
        self._trigger_seen = [False] * GAMEPAD_AXES

    @property
    def reverse(self) -> bool:
        return self._reverse

    def gamepad_lost(self) -> None:
        """Call when the gamepad disconnects: its triggers are untouched again."""
        self._trigger_seen = [False] * GAMEPAD_AXES

    def update(
        self,
        dt: float,
        keys: Collection[int] = (),
        gamepad: GamepadState | tuple | None = None,
    ) -> Controls:
        """Controls for a frame of length ``dt`` (s) from pressed keys and a gamepad state."""
        if not dt >= 0 or not math.isfinite(dt):
            raise ValueError(f"InputMapper.update: dt must be a finite time >= 0 s, got {dt!r}")
        held = actions_from_keys(keys, self.keys)
        pad_steer = pad_throttle = pad_brake = 0.0
        if gamepad is not None:
            buttons, axes = _unpack_gamepad(gamepad)
            held |= {
                a for a, codes in self.gamepad.buttons.items() if any(buttons[c] for c in codes)
            }
            pad_steer, pad_throttle, pad_brake = self._gamepad_axes(axes)

        digital = (Action.STEER_LEFT in held) - (Action.STEER_RIGHT in held)
        t = self.tuning
        self._key_steer = ramp(self._key_steer, float(digital), dt, t.key_steer_rise,
                               t.key_steer_return)
        pressed = held - self._previous
        self._previous = held
        if Action.REVERSE_GEAR in pressed:
            self._reverse = not self._reverse
        return Controls(
            throttle=max(float(Action.THROTTLE in held), pad_throttle),
            brake=max(float(Action.BRAKE in held), pad_brake),
            steer=max(-1.0, min(1.0, self._key_steer + pad_steer)),
            handbrake=Action.HANDBRAKE in held,
            reverse=self._reverse,
            reset=Action.RESET in pressed,
            record=Action.RECORD in pressed,
        )

    def _gamepad_axes(self, axes: Sequence[float]) -> tuple[float, float, float]:
        b, t = self.gamepad, self.tuning
        x, _ = t.steer_zone.stick(float(axes[b.steer_axis]), float(axes[b.steer_axis_y]))
        pedals = []
        for index in (b.throttle_axis, b.brake_axis):
            raw = float(axes[index])
            if raw != 0.0:
                self._trigger_seen[index] = True
            if t.ignore_untouched_triggers and not self._trigger_seen[index]:
                pedals.append(0.0)
            else:
                pedals.append(trigger_value(raw, t.trigger_zone))
        # glfw's stick X is -1 at full left; steer +1 is full left.
        return -x, pedals[0], pedals[1]


class GlfwInputPoller:
    """Reads the keyboard of a glfw window and the first standard gamepad once per frame.

    ``poll(dt, keyboard=False)`` ignores the keyboard (e.g. while a UI text field has
    focus). The window gets glfw's sticky keys, so a tap shorter than a frame (a gear
    toggle) is still seen once. Gamepads are found by scanning glfw's joystick slots; the
    scan repeats every ``rescan_s`` seconds while none is connected.
    """

    def __init__(self, window: Any, mapper: InputMapper | None = None,
                 rescan_s: float = 1.0) -> None:
        self.window = window
        glfw.set_input_mode(window, glfw.STICKY_KEYS, glfw.TRUE)
        self.mapper = mapper or InputMapper()
        self.rescan_s = rescan_s
        self._joystick: int | None = None
        self._since_scan = math.inf
        self._bound_keys = sorted({k for codes in self.mapper.keys.values() for k in codes})

    @property
    def gamepad_name(self) -> str | None:
        """The connected gamepad's name, or ``None``."""
        if self._joystick is None:
            return None
        name = glfw.get_gamepad_name(self._joystick)
        return name.decode() if isinstance(name, bytes) else name

    def pressed_keys(self) -> set[int]:
        return {k for k in self._bound_keys if glfw.get_key(self.window, k) == glfw.PRESS}

    def gamepad_state(self, dt: float = 0.0) -> GamepadState | None:
        if self._joystick is not None and not glfw.joystick_is_gamepad(self._joystick):
            self._joystick = None
            self.mapper.gamepad_lost()
        if self._joystick is None:
            self._since_scan += dt
            if self._since_scan < self.rescan_s:
                return None
            self._since_scan = 0.0
            self._joystick = next(
                (j for j in range(glfw.JOYSTICK_1, glfw.JOYSTICK_LAST + 1)
                 if glfw.joystick_is_gamepad(j)),
                None,
            )
            if self._joystick is None:
                return None
        return glfw.get_gamepad_state(self._joystick)

    def poll(self, dt: float, keyboard: bool = True, gamepad: bool = True) -> Controls:
        keys = self.pressed_keys() if keyboard else set()
        state = self.gamepad_state(dt) if gamepad else None
        return self.mapper.update(dt, keys, state)


@dataclass(frozen=True)
class ControlScript:
    """Piecewise-constant controls over time, for scripted drives and smoke tests.

    ``ControlScript.parse("0:throttle=1; 2:throttle=1,steer=1; 4:brake=1")`` holds each
    entry's controls from its time until the next entry's time. Fields not named take
    their neutral value; ``reverse``/``handbrake`` take 0/1 or true/false.
    """

    times: tuple[float, ...]
    controls: tuple[Controls, ...]

    def __post_init__(self) -> None:
        if len(self.times) != len(self.controls) or not self.times:
            raise ValueError("ControlScript needs one Controls per time, at least one")
        if any(b <= a for a, b in zip(self.times, self.times[1:], strict=False)):
            raise ValueError(f"ControlScript times must increase, got {list(self.times)}")

    def at(self, t: float) -> Controls:
        """The controls in effect at time ``t`` (neutral before the first entry)."""
        current = NEUTRAL
        for start, controls in zip(self.times, self.controls, strict=True):
            if t < start:
                break
            current = controls
        return current

    @property
    def duration(self) -> float:
        return self.times[-1]

    @staticmethod
    def parse(text: str, where: str = "control script") -> ControlScript:
        """Parse ``"T:field=value,...; T:..."``; errors name ``where`` and the entry."""
        times: list[float] = []
        controls: list[Controls] = []
        for n, entry in enumerate(e.strip() for e in text.split(";")):
            if not entry:
                continue
            head, sep, body = entry.partition(":")
            try:
                t = float(head)
            except ValueError:
                t = math.nan
            if not sep or not math.isfinite(t):
                raise RealtimeError(
                    f"{where}: entry {n + 1} {entry!r}: expected TIME:field=value,... "
                    f"e.g. '0:throttle=1,steer=0.5'"
                )
            controls.append(_parse_controls(body, f"{where}: entry {n + 1}"))
            times.append(t)
        try:
            return ControlScript(tuple(times), tuple(controls))
        except ValueError as exc:
            raise RealtimeError(f"{where}: {exc}") from None


_BOOL = {"1": True, "true": True, "yes": True, "0": False, "false": False, "no": False}
_FIELDS: dict[str, Callable[[str], Any]] = {
    "throttle": float, "brake": float, "steer": float,
    "handbrake": lambda s: _BOOL[s.lower()], "reverse": lambda s: _BOOL[s.lower()],
}


def _parse_controls(body: str, where: str) -> Controls:
    values: dict[str, Any] = {}
    for item in (i.strip() for i in body.split(",")):
        if not item:
            continue
        name, _, raw = (p.strip() for p in item.partition("="))
        if name not in _FIELDS:
            raise RealtimeError(f"{where}: unknown field {name!r}; expected one of {list(_FIELDS)}")
        try:
            values[name] = _FIELDS[name](raw)
        except (ValueError, KeyError):
            raise RealtimeError(f"{where}: {name}={raw!r} is not a valid value") from None
    try:
        return replace(NEUTRAL, **values)
    except ValueError as exc:
        raise RealtimeError(f"{where}: {exc}") from None
