"""One kinematics for driving and solving: the arc step, the clamps, the slope."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from realtime.app.input import Controls
from realtime.capture.drive import LiveVehicle
from realtime.model.motion import (
    LIMIT_ACCEL,
    LIMIT_BRAKE,
    LIMIT_SPEED,
    LIMIT_STEER,
    LIMIT_STEER_RATE,
)
from realtime.model.rig import DEFAULT_MAX_STEER_DEG, Limits, Rig, load_rig
from realtime.model.take import DriverKey
from realtime.solver import solve
from realtime.solver.kinematics import (
    NO_LIMIT,
    advance,
    arc_step,
    clamp_speed,
    clamp_steer,
    slope_accel,
)
from realtime.terrain import HeightField, Terrain

DT = 1.0 / 120.0
SEDAN = load_rig(Path(__file__).resolve().parents[1] / "scenes" / "default" / "rigs"
                 / "sedan.rig.toml")


def ramp(angle_deg: float) -> Terrain:
    """A plane rising along +Y at ``angle_deg`` from y = 0 (flat before)."""
    xs, ys = np.arange(-40.0, 41.0), np.arange(-20.0, 301.0)
    heights = math.tan(math.radians(angle_deg)) * np.maximum(ys, 0.0)[:, None] + 0 * xs
    return Terrain.from_heightfield(HeightField(heights, (xs[0], ys[0]), (1.0, 1.0)))


def test_arc_step_lands_on_the_circle_with_the_tangent_heading():
    kappa, s = 0.2, 3.0
    x, y, psi = arc_step(0.0, 0.0, 0.0, s, kappa)
    # Left turn from the origin facing +Y: the centre is at (-1/kappa, 0).
    assert math.hypot(x + 1 / kappa, y) == pytest.approx(1 / kappa, abs=1e-12)
    assert psi == pytest.approx(s * kappa)
    # The heading is the tangent: at right angles to the radius.
    radial = np.array([x + 1 / kappa, y])
    assert radial @ np.array([-math.sin(psi), math.cos(psi)]) == pytest.approx(0.0, abs=1e-12)
    back = arc_step(x, y, psi, -s, kappa)
    assert np.allclose(back, (0.0, 0.0, 0.0), atol=1e-12)


def test_clamps_flag_only_the_limits_the_result_lies_on():
    steer, bits = clamp_steer(1.0, 0.0, 0.5, 2.0, 0.1)
    assert steer == pytest.approx(0.2) and bits == LIMIT_STEER_RATE  # rate, not angle
    steer, bits = clamp_steer(1.0, 0.45, 0.5, 2.0, 0.1)
    assert steer == 0.5 and bits & LIMIT_STEER
    steer, bits = clamp_steer(0.1, 0.0, 0.5, NO_LIMIT, 0.1)
    assert steer == 0.1 and bits == 0
    speed, bits = clamp_speed(10.0, 30.0, 20.0, 3.0, 8.0, 0.1)
    assert speed == pytest.approx(10.3) and bits == LIMIT_ACCEL
    speed, bits = clamp_speed(10.0, 0.0, 20.0, 3.0, 8.0, 0.1)
    assert speed == pytest.approx(9.2) and bits == LIMIT_BRAKE
    speed, bits = clamp_speed(19.9, 30.0, 20.0, 3.0, 8.0, 0.1)
    assert speed == 20.0 and bits == LIMIT_SPEED
    speed, bits = clamp_speed(5.0, 30.0, NO_LIMIT, NO_LIMIT, NO_LIMIT, 0.1)
    assert speed == 30.0 and bits == 0


def test_one_steering_default_for_driving_and_solving():
    rig = Rig(limits=Limits())
    assert rig.max_steer == pytest.approx(math.radians(DEFAULT_MAX_STEER_DEG))
    assert LiveVehicle(rig).limits.max_steer == rig.max_steer


def test_the_live_car_steps_through_the_shared_kinematics():
    car = LiveVehicle(SEDAN, (1.0, 2.0, 0.3))
    for i in range(600):
        car.step(Controls(throttle=0.7, steer=math.sin(i / 60.0), brake=float(i > 450)), DT)
    t = car.trajectory()
    x, y, psi = t.x[0], t.y[0], t.psi[0]
    for i in range(1, len(t)):
        x, y, psi, _, _ = advance(x, y, psi, t.speed[i - 1], t.speed[i], t.steer[i - 1],
                                  t.steer[i], SEDAN.dimensions.wheelbase, DT)
        assert (x, y, psi) == (t.x[i], t.y[i], t.psi[i])


def test_slope_accel_is_gravity_along_the_slope():
    assert slope_accel(1.0, 0.0, 1.0) == pytest.approx(-9.81 * math.sin(math.pi / 4))
    assert slope_accel(0.0, 1.0, 1.0) == pytest.approx(9.81 * math.sin(math.pi / 4))
    assert slope_accel(float("nan"), 0.0, 2.0) == 0.0


def test_a_25_degree_climb_at_part_throttle_loses_speed():
    def run(terrain: Terrain | None, heading: float = 0.0, start_y: float = 5.0) -> LiveVehicle:
        car = LiveVehicle(SEDAN, (0.0, start_y, heading), terrain, speed=12.0)
        for _ in range(240):
            car.step(Controls(throttle=0.4), DT)
        return car

    flat, climb = run(None), run(ramp(25.0))
    descent = run(ramp(25.0), math.pi, 150.0)
    assert flat.speed > 12.0  # part throttle gains speed on the flat...
    assert climb.speed < 12.0 - 4.0  # ...but loses it up a 25 degree slope
    assert -descent.speed < 0 and descent.speed > flat.speed  # and gains more going down
    # About g sin(25 deg) of difference per second, less the climb's rolling differences.
    assert flat.speed - climb.speed == pytest.approx(2 * 9.81 * math.sin(math.radians(25)),
                                                     rel=0.05)
    # Still within its limits going down at full throttle.
    car = LiveVehicle(SEDAN, (0.0, 280.0, math.pi), ramp(25.0), speed=60.0)
    for _ in range(600):
        car.step(Controls(throttle=1.0), DT)
        assert car.speed <= SEDAN.max_speed + 1e-9
    dv = np.diff(car.trajectory().speed)
    assert dv.max() <= SEDAN.max_accel * DT + 1e-12


def test_a_stopped_car_stays_parked_on_a_slope():
    car = LiveVehicle(SEDAN, (0.0, 50.0, 0.0), ramp(25.0))
    for _ in range(120):
        car.step(Controls(), DT)
    assert car.speed == 0.0 and car.y == 50.0


def test_a_drive_and_the_solve_of_its_trajectory_agree():
    """Keys sampled from a flat drive (every 0.5 s, with speed) solve back to the drive."""
    car = LiveVehicle(SEDAN, (0.0, 0.0, 0.0), speed=8.0)
    script = [(2.0, Controls(throttle=0.5, steer=0.6)), (2.0, Controls(throttle=0.2, steer=-1.0)),
              (2.0, Controls(brake=0.3, steer=0.3))]
    for seconds, controls in script:
        for _ in range(int(round(seconds / DT))):
            car.step(controls, DT)
    t = car.trajectory()
    every = int(round(0.5 / DT))
    keys = [DriverKey(t=float(t.time[i]), x=float(t.x[i]), y=float(t.y[i]),
                      heading_deg=math.degrees(t.psi[i]), speed_kmh=float(t.speed[i]) * 3.6)
            for i in range(0, len(t), every)]
    m = solve(SEDAN, keys, fps=24, frames=int(t.time[-1] * 24) + 1)
    drive_x = np.interp(m.time, t.time, t.x)
    drive_y = np.interp(m.time, t.time, t.y)
    intent_err = np.hypot(m.intent_xy[:, 0] - drive_x, m.intent_xy[:, 1] - drive_y)
    assert intent_err.max() < 0.05
    # The keys' path is only G1 (its curvature jumps at keys, so the steering rate bites
    # there): the zero rig leaves it briefly and comes back.
    err = np.hypot(m.zero_xy[:, 0] - drive_x, m.zero_xy[:, 1] - drive_y)
    assert err.max() < 0.1
    # It steers like the drive did, within the same limits.
    assert np.abs(m.steer).max() <= SEDAN.max_steer + 1e-9
    assert np.abs(m.steer).max() == pytest.approx(np.abs(t.steer).max(), abs=math.radians(2))
