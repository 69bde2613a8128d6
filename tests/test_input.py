"""Keyboard and gamepad states -> Controls: bindings, dead zones, easing, gear toggle."""

from __future__ import annotations

import glfw
import numpy as np
import pytest

from realtime.app.input import (
    NEUTRAL,
    Action,
    Controls,
    ControlScript,
    DeadZone,
    GamepadBindings,
    InputMapper,
    InputTuning,
    ramp,
    trigger_value,
)
from realtime.errors import RealtimeError

DT = 1.0 / 60.0
RELEASED = -1.0  # glfw reports a released trigger as -1


def pad(lx: float = 0.0, ly: float = 0.0, lt: float = RELEASED, rt: float = RELEASED,
        buttons: tuple[int, ...] = ()):
    """A real glfw gamepad-state value (the type glfw.get_gamepad_state returns)."""
    state = glfw._GLFWgamepadstate()
    b = [0] * 15
    for i in buttons:
        b[i] = 1
    axes = [0.0] * 6
    axes[glfw.GAMEPAD_AXIS_LEFT_X] = lx
    axes[glfw.GAMEPAD_AXIS_LEFT_Y] = ly
    axes[glfw.GAMEPAD_AXIS_LEFT_TRIGGER] = lt
    axes[glfw.GAMEPAD_AXIS_RIGHT_TRIGGER] = rt
    state.wrap((b, axes))
    return state.unwrap()


def test_nothing_pressed_is_neutral():
    mapper = InputMapper()
    assert mapper.update(DT) == NEUTRAL
    assert mapper.update(DT, set(), pad()) == NEUTRAL


@pytest.mark.parametrize(
    ("key", "expected"),
    [
        (glfw.KEY_W, Controls(throttle=1.0)),
        (glfw.KEY_UP, Controls(throttle=1.0)),
        (glfw.KEY_S, Controls(brake=1.0)),
        (glfw.KEY_DOWN, Controls(brake=1.0)),
        (glfw.KEY_SPACE, Controls(handbrake=True)),
        (glfw.KEY_Q, NEUTRAL),  # unbound
    ],
)
def test_keyboard_pedals_and_handbrake(key, expected):
    assert InputMapper().update(DT, {key}) == expected


@pytest.mark.parametrize(("key", "sign"), [(glfw.KEY_A, 1), (glfw.KEY_LEFT, 1),
                                           (glfw.KEY_D, -1), (glfw.KEY_RIGHT, -1)])
def test_keyboard_steering_ramps_up_then_self_centres(key, sign):
    tuning = InputTuning()
    mapper = InputMapper(tuning=tuning)
    held = [mapper.update(DT, {key}).steer for _ in range(60)]
    assert sign * held[0] == pytest.approx(tuning.key_steer_rise * DT)
    assert np.all(sign * np.diff(held) >= 0), "steering must build up monotonically"
    frames_to_lock = int(np.argmax(np.abs(held) >= 1.0)) + 1
    assert frames_to_lock == pytest.approx(1.0 / (tuning.key_steer_rise * DT), abs=1)
    assert held[-1] == sign * 1.0
    released = [mapper.update(DT, set()).steer for _ in range(30)]
    assert sign * released[0] == pytest.approx(1.0 - tuning.key_steer_return * DT)
    assert np.all(sign * np.diff(released) <= 0)
    assert np.all(sign * np.asarray(released) >= 0), "self-centring must not overshoot"
    assert released[-1] == 0.0


def test_counter_steer_crosses_centre_without_jumping():
    tuning = InputTuning()
    mapper = InputMapper(tuning=tuning)
    for _ in range(30):
        mapper.update(DT, {glfw.KEY_A})
    steer = [mapper.update(DT, {glfw.KEY_D}).steer for _ in range(60)]
    steps = np.abs(np.diff([1.0, *steer]))
    assert steps.max() <= (tuning.key_steer_rise + tuning.key_steer_return) * DT + 1e-12
    assert steer[-1] == -1.0


def test_both_steer_keys_centre():
    mapper = InputMapper()
    for _ in range(10):
        mapper.update(DT, {glfw.KEY_A})
    for _ in range(60):
        c = mapper.update(DT, {glfw.KEY_A, glfw.KEY_D})
    assert c.steer == 0.0


def test_reverse_gear_toggles_on_press_and_reset_fires_once():
    mapper = InputMapper()
    gears = [mapper.update(DT, keys).reverse
             for keys in ({glfw.KEY_R}, {glfw.KEY_R}, set(), {glfw.KEY_R}, set())]
    assert gears == [True, True, True, False, False]
    resets = [mapper.update(DT, keys).reset
              for keys in ({glfw.KEY_BACKSPACE}, {glfw.KEY_BACKSPACE}, set(), {glfw.KEY_BACKSPACE})]
    assert resets == [True, False, False, True]


def test_custom_key_table():
    mapper = InputMapper(keys={Action.THROTTLE: (glfw.KEY_I,), Action.BRAKE: (glfw.KEY_K,)})
    assert mapper.update(DT, {glfw.KEY_I}).throttle == 1.0
    assert mapper.update(DT, {glfw.KEY_W}) == NEUTRAL
    with pytest.raises(ValueError, match="unknown action"):
        InputMapper(keys={"throttle": (glfw.KEY_I,)})


def test_stick_steer_direction_dead_zone_and_full_range():
    zone = DeadZone(0.12, 0.95, radial=True)
    mapper = InputMapper(tuning=InputTuning(steer_zone=zone))
    assert mapper.update(DT, (), pad(lx=-1.0)).steer == 1.0  # stick left = steer left
    assert mapper.update(DT, (), pad(lx=1.0)).steer == -1.0
    assert mapper.update(DT, (), pad(lx=0.1)).steer == 0.0  # inside the dead zone
    assert mapper.update(DT, (), pad(lx=-0.97)).steer == 1.0  # beyond outer saturates
    # Noise on the other axis inside the zone does not steer.
    assert mapper.update(DT, (), pad(lx=0.05, ly=0.08)).steer == 0.0
    mid = mapper.update(DT, (), pad(lx=-(0.12 + 0.95) / 2)).steer
    assert mid == pytest.approx(0.5)


@pytest.mark.parametrize("radial", [False, True])
def test_dead_zone_output_is_continuous_monotone_and_reaches_one(radial):
    zone = DeadZone(0.15, 0.9, radial=radial, exponent=1.5)
    x = np.linspace(-1.0, 1.0, 4001)
    out = np.array([zone.stick(v, 0.0)[0] for v in x])
    assert out[0] == -1.0 and out[-1] == 1.0
    assert np.all(np.diff(out) >= -1e-12)
    assert np.all(out[np.abs(x) <= 0.15] == 0.0)
    # Continuity: no step bigger than the steepest slope of the curve allows.
    slope = 1.5 / (0.9 - 0.15)
    assert np.abs(np.diff(out)).max() <= slope * (x[1] - x[0]) + 1e-12


def test_radial_dead_zone_keeps_direction_and_length_on_diagonals():
    zone = DeadZone(0.2, 1.0, radial=True)
    x, y = zone.stick(0.6, 0.6)
    m = np.hypot(0.6, 0.6)
    assert np.hypot(x, y) == pytest.approx((m - 0.2) / 0.8)
    assert x == pytest.approx(y)
    assert zone.stick(0.1, 0.1) == (0.0, 0.0)  # |(0.1, 0.1)| < 0.2
    axial = DeadZone(0.2, 1.0)
    assert axial.stick(0.1, 0.9)[0] == 0.0


def test_triggers_map_glfw_range_to_pedals():
    zone = DeadZone(0.04, 0.97)
    raw = np.linspace(-1.0, 1.0, 201)
    values = np.array([trigger_value(r, zone) for r in raw])
    assert values[0] == 0.0 and values[-1] == 1.0
    assert np.all(np.diff(values) >= 0)
    assert trigger_value(0.0, zone) == pytest.approx((0.5 - 0.04) / (0.97 - 0.04))
    mapper = InputMapper(tuning=InputTuning(trigger_zone=zone))
    c = mapper.update(DT, (), pad(rt=1.0, lt=RELEASED))
    assert (c.throttle, c.brake) == (1.0, 0.0)
    c = mapper.update(DT, (), pad(rt=RELEASED, lt=0.0))
    assert c.throttle == 0.0 and c.brake == pytest.approx(trigger_value(0.0, zone))


def test_untouched_triggers_reading_zero_are_released():
    # Some drivers report 0 (half pressed) for a trigger until it first moves.
    mapper = InputMapper()
    assert mapper.update(DT, (), pad(lt=0.0, rt=0.0)) == NEUTRAL
    mapper.update(DT, (), pad(lt=0.0, rt=-1.0))  # throttle trigger moved: now trusted
    assert mapper.update(DT, (), pad(lt=0.0, rt=0.0)).throttle > 0.4
    assert mapper.update(DT, (), pad(lt=0.0, rt=0.0)).brake == 0.0
    mapper.gamepad_lost()
    assert mapper.update(DT, (), pad(lt=0.0, rt=0.0)).throttle == 0.0
    trusting = InputMapper(tuning=InputTuning(ignore_untouched_triggers=False))
    assert trusting.update(DT, (), pad(rt=0.0)).throttle > 0.4


def test_gamepad_buttons():
    mapper = InputMapper()
    assert mapper.update(DT, (), pad(buttons=(glfw.GAMEPAD_BUTTON_A,))).handbrake
    assert mapper.update(DT, (), pad(buttons=(glfw.GAMEPAD_BUTTON_B,))).reverse
    assert mapper.update(DT, (), pad()).reverse  # a toggle: stays in reverse
    assert mapper.update(DT, (), pad(buttons=(glfw.GAMEPAD_BUTTON_BACK,))).reset
    dpad = [mapper.update(DT, (), pad(buttons=(glfw.GAMEPAD_BUTTON_DPAD_LEFT,))).steer
            for _ in range(3)]
    assert 0 < dpad[0] < dpad[1] < dpad[2] < 1  # digital steering eases like keys


def test_keyboard_and_gamepad_together():
    mapper = InputMapper()
    c = mapper.update(DT, {glfw.KEY_S}, pad(rt=0.0, lx=-0.5))
    assert c.brake == 1.0 and c.steer > 0
    mapper.update(DT, (), pad(rt=-1.0))
    c = mapper.update(DT, {glfw.KEY_W}, pad(rt=0.0))
    assert c.throttle == 1.0  # the larger of the two


def test_plain_tuple_gamepad_state_and_bad_states():
    mapper = InputMapper()
    axes = [-1.0, 0.0, 0.0, 0.0, RELEASED, RELEASED]
    assert mapper.update(DT, (), ([0] * 15, axes)).steer == 1.0
    with pytest.raises(ValueError, match="15 buttons and 6 axes"):
        mapper.update(DT, (), ([0] * 4, [0.0] * 2))
    with pytest.raises(ValueError, match="dt"):
        mapper.update(float("nan"))
    with pytest.raises(ValueError, match="steer_axis"):
        GamepadBindings(steer_axis=9)


def test_controls_validate_ranges():
    with pytest.raises(ValueError, match="throttle"):
        Controls(throttle=1.5)
    with pytest.raises(ValueError, match="steer"):
        Controls(steer=float("nan"))
    with pytest.raises(ValueError, match="inner < outer"):
        DeadZone(0.5, 0.4)


def test_ramp_limits_rate():
    assert ramp(0.0, 1.0, 0.1, rise=2.0, fall=5.0) == pytest.approx(0.2)
    assert ramp(0.5, 0.0, 0.05, rise=2.0, fall=5.0) == pytest.approx(0.25)
    assert ramp(0.1, -1.0, 0.1, rise=2.0, fall=5.0) == pytest.approx(-0.16)


def test_control_script_parses_and_holds_entries():
    script = ControlScript.parse("0:throttle=1; 2:throttle=1,steer=1; 4.5:brake=1,reverse=true")
    assert script.at(-1.0) == NEUTRAL
    assert script.at(1.0) == Controls(throttle=1.0)
    assert script.at(2.0) == Controls(throttle=1.0, steer=1.0)
    assert script.at(10.0) == Controls(brake=1.0, reverse=True)
    assert script.duration == 4.5


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("throttle=1", "entry 1"),
        ("0:throttle=1; x:brake=1", "entry 2"),
        ("0:speed=3", "unknown field 'speed'"),
        ("0:throttle=2", "throttle must lie"),
        ("0:reverse=maybe", "reverse='maybe'"),
        ("2:throttle=1; 1:brake=1", "times must increase"),
        ("", "at least one"),
    ],
)
def test_control_script_errors_are_clear(text, match):
    with pytest.raises(RealtimeError, match=match):
        ControlScript.parse(text, where="--drive-script")
