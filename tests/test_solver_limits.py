"""The zero rig: equal to the intent where free, within every limit where not."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from solver_cases import CITY, FREE, GENTLE, HAIRPIN, ROOMY, SEDAN, THREE_POINT

from realtime.model.conventions import KMH
from realtime.model.motion import LIMIT_STEER
from realtime.model.rig import Limits
from realtime.solver import solve, solve_many
from realtime.solver.path import forward


def _heading_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(np.angle(np.exp(1j * (a - b))))


def test_zero_rig_equals_bezier_rig_when_no_limit_binds() -> None:
    for rig in (FREE, ROOMY):
        for keys in (GENTLE,):
            m = solve(rig, keys)
            assert m.limit_flags.max() == 0
            assert np.max(np.linalg.norm(m.zero_xy - m.intent_xy, axis=1)) < 1e-3
            assert np.degrees(_heading_error(m.heading, m.intent_heading)).max() < 0.01
            assert all(r.lateness == 0 and r.miss < 1e-3 for r in m.key_report)


def test_binding_limits_are_respected_on_every_frame() -> None:
    m = solve(SEDAN, HAIRPIN)
    assert np.count_nonzero(m.limit_flags & LIMIT_STEER) > 0
    assert np.abs(m.steer).max() <= SEDAN.max_steer + 1e-9
    assert np.abs(m.speed).max() <= SEDAN.max_speed + 1e-9
    rate = np.abs(np.diff(m.steer)) * m.fps
    assert rate.max() <= SEDAN.max_steer_rate + 1e-6
    accel = np.diff(np.abs(m.speed)) * m.fps
    assert accel.max() <= SEDAN.limits.max_accel + 1e-6
    assert accel.min() >= -SEDAN.limits.max_brake - 1e-6
    slow = replace(SEDAN, limits=replace(SEDAN.limits, max_speed_kmh=30.0))
    ms = solve(slow, HAIRPIN)
    assert np.abs(ms.speed).max() <= 30 * KMH + 1e-9
    assert ms.limit_frames()["speed"] > 0


def test_hairpin_stays_close_rejoins_and_reports_lateness() -> None:
    m = solve(SEDAN, HAIRPIN)
    steer_frames = np.flatnonzero(m.limit_flags & LIMIT_STEER)
    # The hairpin turns left around a centre near (-3.5, 0), tighter than the sedan can
    # steer. The closest motion it can make cuts inside before the apex and runs outside
    # after it, and leaves the intent by little (the stepping tracker alone swung metres
    # wide).
    centre = np.array([-3.5, 0.0])
    radius = np.linalg.norm(m.zero_xy[steer_frames] - centre, axis=1)
    intent = np.linalg.norm(m.intent_xy[steer_frames] - centre, axis=1)
    assert np.min(radius - intent) < -0.05 and np.max(radius - intent) > 0.05
    assert np.max(np.linalg.norm(m.zero_xy - m.intent_xy, axis=1)) < 0.75
    # Rejoined well before the end: the last second is on the intent.
    tail = m.time > m.time[-1] - 1.0
    assert np.max(np.linalg.norm(m.zero_xy[tail] - m.intent_xy[tail], axis=1)) < 1e-3
    report = {r.index: r for r in m.key_report}
    assert 0.0 < report[2].miss < 0.75  # it passes near the hairpin's apex key, not on it
    assert report[4].lateness < 0.05 and report[4].miss < 0.01


def test_no_lateral_slip() -> None:
    for rig, keys in ((SEDAN, HAIRPIN), (CITY, THREE_POINT), (SEDAN, THREE_POINT), (FREE, GENTLE)):
        m = solve(rig, keys)
        step = np.diff(m.zero_xy, axis=0)
        speed = np.linalg.norm(step, axis=1) * m.fps
        mid = m.heading[:-1] + 0.5 * np.angle(np.exp(1j * np.diff(m.heading)))
        f = forward(mid)
        cross = f[:, 0] * step[:, 1] - f[:, 1] * step[:, 0]
        dot = np.sum(f * step, axis=1)
        angle = np.degrees(np.abs(np.arctan2(cross, np.abs(dot))))
        assert angle[speed > 0.1].max() < 0.1


def test_three_point_turn_reverses_and_reaches_its_keys() -> None:
    m = solve(CITY, THREE_POINT)
    reverse = (m.time > 6.5) & (m.time < 9.2)
    assert np.all(m.speed[reverse] < 0)
    assert np.all(m.speed[m.time > 10.0] >= 0)
    assert all(r.miss < 0.3 and r.lateness < 0.5 for r in m.key_report)
    assert np.abs(m.steer).max() <= CITY.max_steer + 1e-9


def test_solve_many_equals_solving_each_vehicle_alone() -> None:
    rigs = [SEDAN, FREE, SEDAN]
    takes = [HAIRPIN, GENTLE, THREE_POINT]
    together = solve_many(rigs, takes)
    frames = together[0].frame_count
    for rig, keys, m in zip(rigs, takes, together, strict=True):
        alone = solve(rig, keys, frames=frames)
        assert np.array_equal(alone.zero_xy, m.zero_xy)
        assert np.array_equal(alone.wheels, m.wheels)


def test_vehicle_holds_before_its_first_and_after_its_last_key() -> None:
    keys = tuple(replace(k, t=k.t + 2.0) for k in GENTLE)
    m = solve(FREE, keys, frames=24 * 22)
    before = m.time < 2.0
    after = m.time > keys[-1].t
    assert np.allclose(m.zero_xy[before], [GENTLE[0].x, GENTLE[0].y])
    assert np.allclose(m.zero_xy[after], [GENTLE[-1].x, GENTLE[-1].y])
    assert np.all(m.speed[before] == 0) and np.allclose(m.speed[after], 0)


def test_a_track_ending_on_the_move_rolls_to_a_stop() -> None:
    keys = GENTLE[:-1]  # ends at 20 km/h
    m = solve(SEDAN, keys, frames=24 * 20)
    assert np.allclose(m.speed[-10:], 0)
    decel = -np.diff(np.abs(m.speed)) * m.fps
    assert decel.max() <= SEDAN.limits.max_brake + 1e-6
    assert m.key_report[-1].lateness == 0


def test_steering_angle_limit_from_turning_circle_binds() -> None:
    tight = replace(SEDAN, limits=Limits(turning_circle=11.5))
    m = solve(tight, HAIRPIN)
    assert np.abs(m.steer).max() <= tight.max_steer + 1e-9
    assert m.limit_frames()["steer"] > 0
