"""Ackermann steering, wheel spin and secondary body motion, checked on Motion's output."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from solver_cases import FREE, GENTLE, HAIRPIN, LEFT_CIRCLE, SEDAN, THREE_POINT, with_secondary

from realtime.model.take import DriverKey as K
from realtime.model.transforms import body_angles
from realtime.solver import solve


def _local(m, frames):
    """Wheel transforms in the chassis frame (F, 4, 4, 4)."""
    inv = np.linalg.inv(m.chassis[frames])
    return inv[:, None] @ m.wheels[frames]


def test_ackermann_front_axles_meet_at_the_turning_centre() -> None:
    m = solve(SEDAN, LEFT_CIRCLE, frames=int(LEFT_CIRCLE[-1].t * 24) + 1)  # the circle only
    frames = np.flatnonzero(np.abs(m.steer) > np.radians(1))
    assert len(frames) > 50
    local = _local(m, frames)
    radius = SEDAN.dimensions.wheelbase / np.tan(m.steer[frames])  # signed, + left
    centre = np.stack([-radius, np.zeros_like(radius)], axis=1)  # on the rear axle line
    for w in (0, 1):
        origin = local[:, w, :2, 3]
        axle = local[:, w, :2, 0]
        # where the axle line crosses the rear axle line y = 0
        t = -origin[:, 1] / axle[:, 1]
        hit = origin + t[:, None] * axle
        assert np.max(np.abs(hit[:, 0] - centre[:, 0])) < 0.01
    inner = np.abs(m.wheel_steer[frames, 0])  # FL is inside a left turn
    outer = np.abs(m.wheel_steer[frames, 1])
    assert np.all(inner > outer)
    assert np.allclose(m.wheel_steer[:, 2:], 0)


def test_parallel_steer_at_ackermann_zero() -> None:
    rig = replace(SEDAN, limits=replace(SEDAN.limits, ackermann=0.0))
    m = solve(rig, LEFT_CIRCLE)
    assert np.allclose(m.wheel_steer[:, 0], m.wheel_steer[:, 1])
    assert np.allclose(m.wheel_steer[:, 0], m.steer)


def test_spin_is_rolling_distance_over_radius() -> None:
    m = solve(SEDAN, LEFT_CIRCLE)
    centre = m.wheels[:, :, :3, 3]
    rolled = np.sum(np.linalg.norm(np.diff(centre, axis=0), axis=2), axis=0)
    radius = np.array([SEDAN.dimensions.wheel_radius_front] * 2
                      + [SEDAN.dimensions.wheel_radius_rear] * 2)
    spun = (m.wheel_spin[-1] - m.wheel_spin[0]) * radius
    assert np.allclose(spun, rolled, rtol=1e-3)
    assert spun[0] < spun[1] and spun[2] < spun[3]  # inner (left) wheels turn less


def test_spin_direction_matches_the_rotation_and_reverse_spins_backwards() -> None:
    m = solve(SEDAN, THREE_POINT)
    dspin = np.diff(m.wheel_spin[:, 2])
    reverse = m.speed[1:] < -0.2
    forward = m.speed[1:] > 0.2
    assert np.all(dspin[reverse] < 0) and np.all(dspin[forward] > 0)
    # A point on the tyre's rim at the contact patch does not slide: check that the
    # transform really rolls (rotation about the axle opposes the spin sign).
    local = _local(m, np.arange(m.frame_count))
    f = int(np.flatnonzero(forward)[10])
    rot0, rot1 = local[f, 2, :3, :3], local[f + 1, 2, :3, :3]
    down = np.array([0, 0, -SEDAN.dimensions.wheel_radius_rear])
    contact_point = rot0.T @ down  # the rim point touching the ground at frame f
    moved = rot1 @ contact_point - rot0 @ contact_point
    assert moved[1] < 0  # it swings backwards relative to the hub: rolling forward


def test_body_rolls_out_of_a_turn_and_pitches_with_acceleration() -> None:
    m = solve(SEDAN, LEFT_CIRCLE)
    steady = slice(m.frame_count // 3, 2 * m.frame_count // 3)
    assert np.all(m.secondary[steady, 1] > 0)  # left turn: right side down
    _, _, roll = body_angles(m.body[:, :3, :3])
    assert np.all(roll[steady] > 0)
    launch = (K(0, 0, 0, 0), K(5, 0, 40, 0, speed_kmh=60), K(9, 0, 80, 0))
    rig = replace(SEDAN, limits=replace(SEDAN.limits, max_accel=20.0, max_brake=20.0))
    ml = solve(rig, launch)
    _, pitch, _ = body_angles(ml.body[:, :3, :3])
    accelerating = ml.accel > 1.0
    braking = ml.accel < -1.0
    assert np.mean(pitch[accelerating] > 0) > 0.9  # nose up
    assert np.mean(pitch[braking] < 0) > 0.9  # nose down
    assert np.degrees(np.abs(ml.secondary[:, 0])).max() <= SEDAN.secondary.pitch_limit_deg


def test_secondary_spring_lags_and_settles() -> None:
    keys = (K(0, 0, 0, 0, speed_kmh=36), K(3, 0, 30, 0, speed_kmh=36), K(6, 0, 60, 0, speed_kmh=72),
            K(12, 0, 180, 0, speed_kmh=72))
    rig = with_secondary(SEDAN, damping=0.7, frequency=1.5)
    rig = replace(rig, limits=replace(rig.limits, max_accel=20.0))
    m = solve(rig, keys, frames=12 * 24 + 1)  # up to the last key, still at 72 km/h
    pitch = m.secondary[:, 0]
    start = int(np.argmax(m.accel > 0.5))
    assert pitch[start] < pitch[start + 6]  # builds up over several frames
    assert abs(pitch[-1]) < np.radians(0.05)  # settles once speed is steady


def test_reference_mode_is_local_and_timeline_mode_is_not() -> None:
    keys = list(GENTLE)
    moved = keys.copy()
    moved[4] = replace(moved[4], x=moved[4].x + 6.0, y=moved[4].y - 4.0)
    base, edit = solve(FREE, keys), solve(FREE, moved)
    untouched = base.time < keys[2].t  # before the second key preceding the edited one
    assert np.array_equal(base.body[untouched], edit.body[untouched])
    assert np.array_equal(base.wheels[untouched], edit.wheels[untouched])
    assert not np.array_equal(base.body, edit.body)
    thesis = with_secondary(FREE, mode="timeline")
    tb, te = solve(thesis, keys), solve(thesis, moved)
    assert not np.allclose(tb.secondary[untouched], te.secondary[untouched], atol=1e-9)


def test_motion_is_finite_and_consistent() -> None:
    for keys in (GENTLE, HAIRPIN, THREE_POINT):
        m = solve(SEDAN, keys)
        for name in ("chassis", "body", "wheels", "wheel_spin", "secondary", "speed"):
            assert np.all(np.isfinite(getattr(m, name))), name
        rot = m.body[:, :3, :3]
        assert np.allclose(rot @ np.swapaxes(rot, 1, 2), np.eye(3), atol=1e-9)
        assert np.allclose(m.position[:, :2], m.zero_xy)
