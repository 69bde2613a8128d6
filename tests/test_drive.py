"""The live vehicle: kinematics under its rig's limits, the recording, and its drawn pose."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from realtime.app.input import Controls, ControlScript
from realtime.capture.drive import DriveLimits, DriveSettings, LiveVehicle
from realtime.model.motion import LIMIT_SPEED, LIMIT_STEER_RATE
from realtime.model.rig import DEFAULT_MAX_STEER_DEG, KMH, Limits, Rig, load_rig
from realtime.model.scene import load_scene
from realtime.solver import pose_from_trajectory, solve
from realtime.terrain import HeightField, Terrain

DT = 1.0 / 120.0
RIGS = Path(__file__).resolve().parents[1] / "scenes" / "default" / "rigs"
LIMITED = Rig(
    name="limited",
    limits=Limits(max_speed_kmh=90.0, max_steer_deg=32.0, max_steer_rate_deg=80.0,
                  max_accel=4.0, max_brake=7.0),
)


def drive(car: LiveVehicle, controls: Controls, seconds: float) -> None:
    for _ in range(int(round(seconds / DT))):
        car.step(controls, DT)


def forward_left(psi: float) -> tuple[np.ndarray, np.ndarray]:
    return np.array([-math.sin(psi), math.cos(psi)]), np.array([-math.cos(psi), -math.sin(psi)])


def scene_rig(name: str) -> Rig:
    return load_rig(RIGS / f"{name}.rig.toml")


def test_full_throttle_reaches_max_speed_and_no_more():
    car = LiveVehicle(LIMITED, (3.0, -2.0, 0.4))
    drive(car, Controls(throttle=1.0), 20.0)
    traj = car.trajectory()
    assert car.speed == pytest.approx(LIMITED.max_speed, abs=1e-9)
    assert traj.speed.max() <= LIMITED.max_speed + 1e-12
    assert np.all(np.diff(traj.speed) >= -1e-12)
    assert np.diff(traj.speed).max() <= LIMITED.max_accel * DT + 1e-12
    assert traj.limit_flags[-1] & LIMIT_SPEED
    # Straight ahead along the start heading.
    fwd, left = forward_left(0.4)
    moved = np.array([car.x - 3.0, car.y + 2.0])
    assert moved @ fwd > 100.0
    assert abs(moved @ left) < 1e-9
    assert car.psi == pytest.approx(0.4)


@pytest.mark.parametrize("psi0", [0.0, 2.5, -1.0])
def test_steer_left_ends_ahead_and_to_the_left(psi0):
    car = LiveVehicle(LIMITED, (0.0, 0.0, psi0))
    drive(car, Controls(throttle=1.0), 1.5)
    drive(car, Controls(throttle=0.3, steer=1.0), 1.0)
    fwd, left = forward_left(psi0)
    p = np.array([car.x, car.y])
    assert p @ fwd > 1.0 and p @ left > 0.5
    assert car.psi > psi0 and car.steer > 0


@pytest.mark.parametrize("rig_name", ["limited", "template", "bus", "city_car", "muscle"])
def test_random_driving_stays_within_limits_every_step(rig_name):
    rig = LIMITED if rig_name == "limited" else Rig() if rig_name == "template" else (
        scene_rig(rig_name))
    car = LiveVehicle(rig, (0.0, 0.0, 0.0))
    lim = car.limits
    rng = np.random.default_rng(7)
    for _ in range(40):  # 40 random half-second segments
        controls = Controls(
            throttle=float(rng.uniform(0, 1) * (rng.uniform() < 0.6)),
            brake=float(rng.uniform(0, 1) * (rng.uniform() < 0.3)),
            steer=float(rng.uniform(-1, 1)),
            handbrake=bool(rng.uniform() < 0.1),
            reverse=bool(rng.uniform() < 0.2),
        )
        drive(car, controls, 0.5)
    t = car.trajectory()
    assert len(t) == 40 * 60 + 1
    assert np.abs(t.steer).max() <= lim.max_steer + 1e-12
    assert np.abs(np.diff(t.steer)).max() <= lim.steer_rate * DT + 1e-12
    assert t.speed.max() <= lim.max_speed + 1e-12
    assert -t.speed.min() <= lim.max_reverse_speed + 1e-12
    # Speed changes, measured along the direction of motion, within accel and brake.
    dv = np.diff(t.speed)
    direction = np.where(t.speed[:-1] != 0, np.sign(t.speed[:-1]), np.sign(dv))
    along = dv * direction
    assert along.max() <= lim.accel * DT + 1e-12
    assert along.min() >= -lim.brake * DT - 1e-12
    if rig_name != "template":
        assert lim.max_speed == rig.max_speed and lim.accel == rig.max_accel
        assert lim.brake == rig.max_brake and lim.max_steer == pytest.approx(rig.max_steer)
        assert lim.steer_rate == rig.max_steer_rate


def test_no_lateral_slip_and_bicycle_curvature():
    car = LiveVehicle(scene_rig("sedan"), (5.0, 5.0, 1.0))
    script = ControlScript.parse("0:throttle=1; 2:throttle=0.5,steer=1; 3.5:steer=-0.6,brake=0.3;"
                                 "5:reverse=1,throttle=1,steer=0.8")
    for i in range(int(7.0 / DT)):
        car.step(script.at(i * DT), DT)
    t = car.trajectory()
    step = np.stack([np.diff(t.x), np.diff(t.y)], axis=1)
    mid = 0.5 * (t.psi[1:] + t.psi[:-1])
    fwd = np.stack([-np.sin(mid), np.cos(mid)], axis=1)
    lateral = fwd[:, 0] * step[:, 1] - fwd[:, 1] * step[:, 0]
    assert np.abs(lateral).max() < 1e-12, "the rear axle must move along its heading"
    # Yaw per distance is the bicycle curvature tan(delta) / L of the step.
    ds = 0.5 * (t.speed[1:] + t.speed[:-1]) * DT
    kappa = np.tan(0.5 * (t.steer[1:] + t.steer[:-1])) / car.limits.wheelbase
    assert np.allclose(np.diff(t.psi), ds * kappa, atol=1e-12)
    # Each step is an exact arc: chord = ds * sin(dpsi/2) / (dpsi/2).
    chord = ds * np.sinc(ds * kappa / 2 / np.pi)
    assert np.allclose(np.sum(step * fwd, axis=1), chord, rtol=0, atol=1e-12)


@pytest.mark.parametrize("rig_name", ["city_car", "bus", "muscle"])
def test_braking_stops_within_the_brake_limit_distance(rig_name):
    rig = scene_rig(rig_name)
    car = LiveVehicle(rig, (0.0, 0.0, 0.0))
    drive(car, Controls(throttle=1.0), 12.0)
    v0, y0 = car.speed, car.y
    assert v0 > 10.0
    stop_steps = 0
    while car.speed > 0.0:
        car.step(Controls(brake=1.0), DT)
        stop_steps += 1
        assert stop_steps < 10_000
    distance = car.y - y0
    ideal = v0**2 / (2 * rig.max_brake)
    assert ideal - v0 * DT <= distance <= ideal + v0 * DT
    drive(car, Controls(brake=1.0), 1.0)  # brakes hold: no creeping backwards
    assert car.speed == 0.0 and car.y == pytest.approx(y0 + distance)


def test_coasting_slows_gently_and_stops_without_reversing():
    car = LiveVehicle(LIMITED)
    drive(car, Controls(throttle=1.0), 6.0)
    v0 = car.speed
    drive(car, Controls(), 2.0)
    decel = (v0 - car.speed) / 2.0
    assert 0.1 < decel < 0.5 * LIMITED.max_brake
    slow = LiveVehicle(LIMITED, speed=3.0)
    drive(slow, Controls(), 25.0)
    assert slow.speed == 0.0 and slow.y > 3.0


def test_reverse_gear_drives_backwards_and_spins_wheels_backwards():
    car = LiveVehicle(LIMITED, (0.0, 0.0, math.pi / 2))  # facing -X
    drive(car, Controls(throttle=1.0, reverse=True), 5.0)
    assert car.speed < 0 and car.reverse
    assert car.x > 5.0  # backwards = +X
    assert -car.speed == pytest.approx(DriveSettings().reverse_max_speed_kmh * KMH)
    assert np.all(car.wheel_spin < 0)
    # Throttle in reverse gear while rolling forwards slows the car within the brake limit.
    car = LiveVehicle(LIMITED, speed=10.0)
    car.step(Controls(throttle=1.0, brake=1.0, reverse=True), DT)
    assert 10.0 - LIMITED.max_brake * DT - 1e-12 <= car.speed < 10.0


def test_handbrake_stops_and_holds_against_throttle():
    car = LiveVehicle(LIMITED, speed=15.0)
    drive(car, Controls(throttle=1.0, handbrake=True), 5.0)
    assert car.speed == 0.0
    y = car.y
    drive(car, Controls(throttle=1.0, handbrake=True), 1.0)
    assert car.y == y


def test_steering_is_rate_limited_and_speed_sensitive():
    rig = LIMITED
    car = LiveVehicle(rig)
    car.step(Controls(steer=1.0), DT)
    assert car.steer == pytest.approx(rig.max_steer_rate * DT)
    assert car.limit_flags & LIMIT_STEER_RATE
    drive(car, Controls(steer=1.0), 1.0)
    assert car.steer == pytest.approx(rig.max_steer)  # full lock at standstill
    fast = LiveVehicle(rig, speed=rig.max_speed)
    drive(fast, Controls(throttle=1.0, steer=1.0), 2.0)
    grip = DriveSettings().lateral_grip
    lateral = fast.speed**2 * math.tan(fast.steer) / rig.dimensions.wheelbase
    assert lateral == pytest.approx(grip, rel=1e-6)
    off = LiveVehicle(rig, speed=rig.max_speed, settings=DriveSettings(lateral_grip=math.inf))
    drive(off, Controls(throttle=1.0, steer=1.0), 2.0)
    assert off.steer == pytest.approx(rig.max_steer)


def test_rig_without_limits_gets_live_driving_defaults():
    s = DriveSettings()
    lim = DriveLimits.resolve(Rig(), s)
    assert lim.max_speed == pytest.approx(s.default_max_speed_kmh * KMH)
    assert lim.accel == s.default_accel and lim.brake == s.default_brake
    assert lim.max_steer == pytest.approx(math.radians(DEFAULT_MAX_STEER_DEG))
    assert lim.max_steer == Rig().max_steer  # one steering default for driving and solving
    assert lim.steer_rate == pytest.approx(2 * lim.max_steer / s.lock_to_lock_s)
    turning = replace(Rig(), limits=Limits(turning_circle=11.0))
    assert DriveLimits.resolve(turning, s).max_steer == pytest.approx(turning.max_steer)
    with pytest.raises(ValueError, match="lateral_grip"):
        DriveSettings(lateral_grip=0.0)


def test_recording_grows_and_matches_the_state():
    car = LiveVehicle(LIMITED, (1.0, 2.0, 0.0), time=3.0)
    drive(car, Controls(throttle=0.7, steer=0.2), 15.0)  # 1800 steps > initial capacity
    t = car.trajectory()
    assert len(t) == 1801 == car.sample_count
    assert t.time[0] == 3.0 and np.allclose(np.diff(t.time), DT)
    assert (t.x[-1], t.y[-1], t.psi[-1], t.speed[-1], t.steer[-1]) == (
        car.x, car.y, car.psi, car.speed, car.steer)
    assert np.all(t.throttle[1:] == 0.7) and t.throttle[0] == 0.0
    assert t.duration == pytest.approx(15.0)
    car.step(Controls(reset=True), DT)
    assert (car.x, car.y, car.psi, car.speed, car.time) == (1.0, 2.0, 0.0, 0.0, 3.0)
    assert car.sample_count == 1


def test_wheel_spin_follows_each_wheels_rolling_distance():
    rig = scene_rig("sedan")
    car = LiveVehicle(rig)
    drive(car, Controls(throttle=1.0), 3.0)
    d = rig.dimensions
    radius = np.array([d.wheel_radius_front] * 2 + [d.wheel_radius_rear] * 2)
    assert np.allclose(car.wheel_spin * radius, car.y)
    before = car.wheel_spin.copy()
    drive(car, Controls(steer=1.0), 2.0)
    turned = car.wheel_spin - before
    fl, fr, rl, rr = turned
    assert fr > fl > 0 and rr > rl > 0 and fl > rl  # outer and front wheels roll further


def test_bad_steps_are_refused():
    car = LiveVehicle(LIMITED)
    for dt in (0.0, -DT, math.nan):
        with pytest.raises(ValueError, match="dt"):
            car.step(Controls(), dt)
    with pytest.raises(ValueError, match="finite"):
        LiveVehicle(LIMITED, (math.nan, 0.0, 0.0))


# -- the drawn pose: ground, secondary motion and wheels from the solver's stages ---------


def test_motion_is_the_current_frame_on_the_ground():
    rig = scene_rig("sedan")
    car = LiveVehicle(rig, (2.0, -4.0, 0.3), time=1.5)
    first = car.motion()  # before any step: standing at the start, settled
    assert first.frame_count == 1 and first.time[0] == 1.5
    assert np.allclose(first.position[0], [2.0, -4.0, rig.dimensions.wheel_radius_rear])
    assert np.allclose(first.secondary, 0.0) and np.allclose(first.wheel_spin, 0.0)
    drive(car, Controls(throttle=1.0, steer=0.4), 2.0)
    m = car.motion()
    assert m.time[0] == pytest.approx(3.5) and m.name == "sedan"
    assert np.allclose(m.position[0, :2], [car.x, car.y])
    assert m.heading[0] == car.psi and m.speed[0] == car.speed and m.steer[0] == car.steer
    assert np.all(np.isfinite(m.body)) and np.all(np.isfinite(m.wheels))
    assert m.wheels.shape == (1, 4, 4, 4) and m.limit_flags[0] == car.limit_flags


def test_body_pitches_and_rolls_like_a_solved_car():
    car = LiveVehicle(scene_rig("sedan"))
    drive(car, Controls(throttle=1.0), 1.5)
    assert car.motion().secondary[0, 0] > 0  # nose up while accelerating
    drive(car, Controls(throttle=0.4, steer=1.0), 2.0)
    assert car.motion().secondary[0, 1] > 0  # leans out of a left turn: right side down
    drive(car, Controls(brake=1.0), 0.5)
    assert car.motion().secondary[0, 0] < 0  # nose dives under braking


def test_live_pose_matches_the_solver_stages_on_the_whole_drive():
    rig = scene_rig("muscle")
    car = LiveVehicle(rig, (0.0, 0.0, 0.2))
    script = ControlScript.parse("0:throttle=1; 2:throttle=0.5,steer=0.7; 4:brake=0.6,steer=-0.5")
    for i in range(int(5.0 / DT)):
        car.step(script.at(i * DT), DT)
    live = car.motion()
    t = car.trajectory()
    full = pose_from_trajectory(rig, t.time, t.x, t.y, t.psi, t.speed, t.steer)
    assert np.allclose(live.body[0], full.body[-1], atol=1e-5)
    assert np.allclose(live.chassis[0], full.chassis[-1], atol=1e-9)
    assert np.allclose(live.wheel_spin[0], full.wheel_spin[-1], atol=2e-3)
    assert np.allclose(live.wheels[0], full.wheels[-1], atol=2e-3)


def test_wheel_spin_is_continuous_across_frames():
    rig = scene_rig("city_car")
    car = LiveVehicle(rig)
    drive(car, Controls(throttle=1.0), 4.0)  # longer than the pose window
    before = car.motion()
    car.step(Controls(throttle=1.0), DT)
    after = car.motion()
    expected = car.speed * DT / rig.dimensions.wheel_radius_rear
    delta = after.wheel_spin[0] - before.wheel_spin[0]
    assert np.allclose(delta, expected, rtol=0.01)
    # The drawn hub turned by that angle about its axle.
    rel = np.linalg.inv(before.wheels[0]) @ after.wheels[0]
    angle = np.arctan2(rel[:, 2, 1], rel[:, 1, 1])
    assert np.allclose(-angle, delta, atol=1e-6)


def test_take_over_a_solved_vehicle_mid_take():
    scene = load_scene(Path(__file__).resolve().parents[1] / "scenes" / "default")
    track = scene.tracks[0]
    solved = solve(track.rig, track.keys, fps=scene.fps)
    frame = solved.frame_count // 3
    car = LiveVehicle.from_motion(track.rig, solved, frame)
    assert car.time == solved.time[frame] and car.speed == solved.speed[frame]
    m = car.motion()
    assert np.allclose(m.chassis[0], solved.chassis[frame], atol=1e-9)
    assert np.allclose(m.wheels[0], solved.wheels[frame], atol=1e-9)
    v0 = car.speed
    drive(car, Controls(throttle=1.0), 0.5)
    assert car.speed > v0 > 0 and car.time == pytest.approx(solved.time[frame] + 0.5)
    with pytest.raises(ValueError, match="outside"):
        LiveVehicle.from_motion(track.rig, solved, solved.frame_count)


def test_live_car_follows_the_terrain_like_the_solver():
    slope = 0.1
    xs, ys = np.arange(-30.0, 31.0), np.arange(-20.0, 121.0)
    heights = slope * np.maximum(ys, 0.0)[:, None] + 0.3 * np.sin(xs / 3.0)[None, :]
    terrain = Terrain.from_heightfield(HeightField(heights, (xs[0], ys[0]), (1.0, 1.0)))
    rig = scene_rig("sedan")
    car = LiveVehicle(rig, (0.0, 0.0, 0.0), terrain)
    drive(car, Controls(throttle=0.6, steer=0.1), 4.0)
    live = car.motion()
    t = car.trajectory()
    full = pose_from_trajectory(rig, t.time, t.x, t.y, t.psi, t.speed, t.steer, terrain=terrain)
    assert np.allclose(live.chassis[0], full.chassis[-1], atol=1e-9)
    assert np.allclose(live.body[0], full.body[-1], atol=1e-5)
    assert np.allclose(live.suspension[0], full.suspension[-1], atol=1e-9)
    assert not live.off_terrain.any()
    # Uphill: the chassis sits above the slope and its nose points up it.
    ground_z = float(terrain.height(np.array([car.x]), np.array([car.y]))[0])
    assert live.position[0, 2] > ground_z + 0.5 * rig.dimensions.wheel_radius_rear
    forward = live.chassis[0, :3, 1]
    uphill = forward[2] / np.hypot(forward[0], forward[1])
    fwd, _ = forward_left(car.psi)
    wb = rig.dimensions.wheelbase
    axles = terrain.height(np.array([car.x, car.x + wb * fwd[0]]),
                           np.array([car.y, car.y + wb * fwd[1]]))
    assert uphill == pytest.approx((axles[1] - axles[0]) / wb, rel=0.2)
