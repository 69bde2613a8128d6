"""The zero rig on keys it cannot follow: no stalls, limits hold, lands on stop keys,
never cut off, honest flags."""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from realtime.bench.limits_cases import SCENARIOS, deviation, scenario
from realtime.model.motion import (
    LIMIT_ACCEL,
    LIMIT_BRAKE,
    LIMIT_SPEED,
    LIMIT_STEER,
    LIMIT_STEER_RATE,
    Motion,
)
from realtime.model.rig import Limits
from realtime.model.take import DriverKey as K
from realtime.solver import solve
from realtime.solver.path import forward
from tests.render_scenes import REPO, write_scene

NAMES = [s.name for s in SCENARIOS]


@pytest.fixture(scope="module")
def solved() -> dict[str, Motion]:
    return {s.name: solve(s.rig, s.keys) for s in SCENARIOS}


def _state_flags(m: Motion, rig) -> np.ndarray:
    """The limits the motion's state is at on each frame, from the state alone."""
    dt = 1.0 / m.fps
    tol = 1e-6
    flags = np.zeros(m.frame_count, dtype=np.int64)
    speed, steer = np.abs(m.speed), m.steer
    flags[speed >= rig.max_speed * (1 - tol) - 1e-12] |= LIMIT_SPEED
    flags[np.abs(steer) >= rig.max_steer * (1 - tol) - 1e-12] |= LIMIT_STEER
    rate = np.r_[0.0, np.abs(np.diff(steer))]
    flags[rate >= rig.max_steer_rate * dt * (1 - tol) - 1e-12] |= LIMIT_STEER_RATE
    same = np.r_[True, m.speed[1:] * m.speed[:-1] >= 0]
    change = np.r_[0.0, np.diff(speed)]
    flags[same & (change > 0) & (change >= rig.max_accel * dt * (1 - tol) - 1e-12)] |= LIMIT_ACCEL
    flags[same & (change < 0) & (-change >= rig.max_brake * dt * (1 - tol) - 1e-12)] |= (
        LIMIT_BRAKE)
    return flags


@pytest.mark.parametrize("name", NAMES)
def test_every_limit_holds_on_every_frame(solved, name):
    m, rig = solved[name], scenario(name).rig
    dt = 1.0 / m.fps
    assert np.abs(m.steer).max() <= rig.max_steer + 1e-9
    assert np.abs(np.diff(m.steer)).max() <= rig.max_steer_rate * dt + 1e-9
    assert np.abs(m.speed).max() <= rig.max_speed + 1e-9
    speed = np.abs(m.speed)
    same = m.speed[1:] * m.speed[:-1] >= 0
    change = np.diff(speed)[same]
    assert change.max() <= rig.max_accel * dt + 1e-9
    assert change.min() >= -rig.max_brake * dt - 1e-9


@pytest.mark.parametrize("name", NAMES)
def test_no_lateral_slip(solved, name):
    m = solved[name]
    step = np.diff(m.zero_xy, axis=0)
    moving = np.linalg.norm(step, axis=1) * m.fps > 0.1
    mid = m.heading[:-1] + 0.5 * np.angle(np.exp(1j * np.diff(m.heading)))
    f = forward(mid)
    cross = f[:, 0] * step[:, 1] - f[:, 1] * step[:, 0]
    dot = np.sum(f * step, axis=1)
    assert np.degrees(np.abs(np.arctan2(cross, np.abs(dot))))[moving].max() < 0.1


@pytest.mark.parametrize("name", NAMES)
def test_no_stall_outside_holds_cusps_and_stops(solved, name):
    """Speed reaches zero only where the intent itself stops (a hold, a cusp, the end)."""
    m = solved[name]
    keys = scenario(name).keys
    last_key = np.array([keys[-1].x, keys[-1].y])
    stopped = np.abs(m.speed) < 1e-6
    # the end: at the last key, or the final rest where the keys left no room for it
    at_end = np.linalg.norm(m.zero_xy - last_key, axis=1) < 0.1
    at_end |= np.flip(np.cumprod(np.flip(stopped))).astype(bool)
    intent_stops = np.zeros(m.frame_count, dtype=bool)
    for k in keys[1:-1]:  # cusps: the gear changes at this key
        near = np.linalg.norm(m.zero_xy - [k.x, k.y], axis=1) < 1.0
        intent_stops |= near
    moved = np.cumsum(np.r_[0.0, np.linalg.norm(np.diff(m.zero_xy, axis=0), axis=1)]) > 0
    stall = stopped & moved & ~at_end & ~intent_stops
    assert not stall.any(), f"{name} stands still at frames {np.flatnonzero(stall)[:10]}"


@pytest.mark.parametrize("name", NAMES)
def test_lands_on_the_stop_key_where_there_is_room(solved, name):
    s, m = scenario(name), solved[name]
    d = deviation(m.time, m.zero_xy, m.heading, m.intent_xy, m.intent_heading, m.limit_flags,
                  s.keys[-1])
    assert abs(m.speed[-1]) < 1e-9  # the default range ends at rest
    report = m.key_report[-1]
    if s.has_room:
        assert d.stop_miss < 0.05 and d.stop_heading < 1.0
        assert math.isfinite(report.lateness)
    else:  # the report says it missed
        assert report.miss > 0.05 or not math.isfinite(report.lateness)


@pytest.mark.parametrize("name", NAMES)
def test_rests_on_each_cusp_key(solved, name):
    """Where the gear changes at a key the car comes to rest within 5 cm and 1 degree of
    it (the refinement may rest it anywhere within that, to prepare the way out)."""
    s, m = scenario(name), solved[name]
    rests = np.flatnonzero(np.abs(m.speed) < 1e-9)
    for key, after in zip(s.keys[1:-1], s.keys[2:], strict=True):
        if key.reverse == after.reverse:
            continue
        miss = np.hypot(m.zero_xy[rests, 0] - key.x, m.zero_xy[rests, 1] - key.y)
        at = rests[np.argmin(miss)]
        turn = np.degrees(abs(np.angle(np.exp(1j * (m.heading[at] - key.heading)))))
        assert miss.min() <= 0.05 and turn <= 1.0, (name, key, miss.min(), turn)


@pytest.mark.parametrize("name", NAMES)
def test_limit_flags_match_the_state_on_every_frame(solved, name):
    m, rig = solved[name], scenario(name).rig
    assert np.array_equal(m.limit_flags, _state_flags(m, rig))


def test_the_hairpin_prepares_before_the_turn_and_stays_close(solved):
    """The van leaves the intent before the turn-in key (it turns in early, as the closest
    feasible motion does) and its widest swing off the path is far less than the 9 m of a car
    that waits for the bend (about 3.4 m would do: the difference of the turning radii)."""
    m = solved["hairpin"]
    approach = m.time < 2.7
    off = np.linalg.norm(m.zero_xy - m.intent_xy, axis=1)
    assert off[approach].max() > 0.05
    path = m.intent_xy
    gap = np.linalg.norm(m.zero_xy[:, None] - path[None], axis=2).min(axis=1)
    assert gap.max() < 3.4


def test_a_late_vehicle_completes_its_path_and_frames_cut_it():
    s = scenario("hairpin")
    hurried = tuple(replace(k, t=k.t * 0.8) for k in s.keys)
    m = solve(s.rig, hurried)
    last = hurried[-1]
    assert m.time[-1] > last.t  # ran on past the last key...
    assert abs(m.speed[-1]) < 1e-9  # ...until at rest at it
    assert np.hypot(*(m.zero_xy[-1] - (last.x, last.y))) < 0.05
    assert math.isfinite(m.key_report[-1].lateness) and m.key_report[-1].lateness > 0
    cut = solve(s.rig, hurried, frames=int(last.t * 24) + 1)
    assert cut.frame_count == int(last.t * 24) + 1
    assert abs(cut.speed[-1]) > 1.0  # cut mid-manoeuvre where asked
    assert np.array_equal(cut.zero_xy, m.zero_xy[: cut.frame_count])


def test_the_run_on_is_capped(monkeypatch):
    import realtime.solver as solver

    monkeypatch.setattr(solver, "SETTLE_CAP", 1.0)
    s = scenario("hairpin")
    hurried = tuple(replace(k, t=k.t * 0.4) for k in s.keys)  # (at 0.5 it lands within 1 s)
    m = solver.solve(s.rig, hurried)
    assert m.frame_count == int(hurried[-1].t * 24) + 1 + 24
    assert any("still moving" in line for line in solver.settle_report([m], [hurried]))


def test_solve_and_export_take_a_frame_range(tmp_path):
    keys = [{"t": k.t * 0.8, "x": k.x, "y": k.y, "heading_deg": k.heading_deg}
            for k in scenario("hairpin").keys[:3]] + [
        {"t": 4.0, "x": -7.0, "y": -30.0, "heading_deg": 180.0}]
    folder = write_scene(tmp_path / "late", [{"name": "van", "keys": keys}], rig="bus")
    run = [sys.executable, str(REPO / "run.py"), "solve", str(folder)]
    full = subprocess.run(run, capture_output=True, text=True, check=True).stdout
    assert "late" in full or "rest" in full
    frames = int(full.split("\nvan: ")[1].split(" frames")[0])
    assert frames > 4 * 24 + 1  # ran on past the last key
    cut = subprocess.run(run + ["--frames", "0-50"], capture_output=True, text=True,
                         check=True).stdout
    assert "van: 51 frames" in cut


def test_feasible_keys_are_still_reproduced_exactly():
    gentle = (K(0.0, 0.0, 0.0, 0.0, speed_kmh=25), K(4.0, 0.0, 30.0, 0.0),
              K(8.0, -20.0, 60.0, 60.0), K(12.0, -50.0, 70.0, 90.0))
    roomy = replace(scenario("hairpin").rig, limits=Limits(max_steer_deg=40.0))
    m = solve(roomy, gentle)
    assert m.limit_flags.max() == 0
    assert np.abs(m.zero_xy - m.intent_xy).max() < 1e-9


def test_the_swing_envelope_covers_the_need_and_bends_gently():
    from realtime.solver.preview import envelope

    h, a = 0.25, 0.05
    s = np.arange(0.0, 60.0, h)
    need = np.where(np.abs(s - 25.0) < 2.0, 1.5, 0.0) + np.where(np.abs(s - 33.0) < 1.0, 1.2, 0.0)
    out = np.zeros_like(s)
    envelope(need, h, a, out)
    assert np.all(out >= need - 1e-12)
    second = np.diff(out, 2) / h**2
    assert np.abs(second).max() <= a * (1 + 1e-6) + 1e-9  # no kink where two bumps meet
    assert out[0] == 0.0 and out[-1] == 0.0  # back on the intent at both ends


def _tracker_only(s, monkeypatch) -> Motion:
    """The scenario solved by the stepping tracker alone (no refinement)."""
    import functools

    import realtime.solver as solver
    from realtime.solver import zerocache

    monkeypatch.setattr(solver, "zero_rig", functools.partial(zerocache.zero_rig, iterations=0))
    return solver.solve(s.rig, s.keys)


@pytest.mark.parametrize("name", NAMES)
def test_refinement_brings_the_car_closer_to_the_intent(solved, name, monkeypatch):
    """Re-planned stretches are never further from the intent than the tracker's, and on
    the hairpin, the chicane and the U-turn (where the tracker swings wide) far closer."""
    s, m = scenario(name), solved[name]
    plain = _tracker_only(s, monkeypatch)
    last = s.keys[-1]
    refined = deviation(m.time, m.zero_xy, m.heading, m.intent_xy, m.intent_heading,
                        m.limit_flags, last)
    tracked = deviation(plain.time, plain.zero_xy, plain.heading, plain.intent_xy,
                        plain.intent_heading, plain.limit_flags, last)
    assert refined.integral <= tracked.integral * (1 + 1e-9)
    if name in ("hairpin", "chicane", "u_turn_one_key"):
        assert refined.integral < 0.5 * tracked.integral
        assert refined.maximum < tracked.maximum


def test_a_remembered_zero_rig_is_the_one_computed():
    from realtime.solver import zerocache

    s = scenario("chicane")
    first = solve(s.rig, s.keys)
    again = solve(s.rig, s.keys)  # its zero rig remembered
    zerocache.forget()
    fresh = solve(s.rig, s.keys)
    for m in (again, fresh):
        assert np.array_equal(m.zero_xy, first.zero_xy)
        assert np.array_equal(m.limit_flags, first.limit_flags)
    # a different rig is another answer
    slower = solve(replace(s.rig, limits=replace(s.rig.limits, max_steer_rate_deg=30.0)), s.keys)
    assert not np.array_equal(slower.zero_xy, first.zero_xy)


def test_a_stop_with_no_room_is_reported_as_missed():
    """A U-turn 2 m wide that ends at rest: the city car cannot land there without
    reversing, so it comes to rest off the key, and the key report gives that miss."""
    from realtime.bench.limits_cases import CITY

    keys = (K(0.0, 0.0, -10.0, 0.0, speed_kmh=15), K(3.0, 0.0, 0.0, 0.0),
            K(5.0, -2.0, 0.0, 180.0))
    m = solve(CITY, keys)
    assert abs(m.speed[-1]) < 1e-9
    off = float(np.hypot(*(m.zero_xy[-1] - (keys[-1].x, keys[-1].y))))
    report = m.key_report[-1]
    assert off > 0.05
    assert report.miss > 0.05 and report.miss == pytest.approx(off, abs=0.01)


@pytest.mark.parametrize("name", NAMES)
def test_parked_at_the_end_the_wheels_hold_still(solved, name):
    """Once the car rests at its path's end for good, nothing turns its wheels (solved
    on for two seconds past the frame it settles on)."""
    s = scenario(name)
    m = solve(s.rig, s.keys, frames=solved[name].frame_count + 48)
    moving = np.flatnonzero(np.abs(m.speed) >= 1e-9)
    rest = moving[-1] + 2 if moving.size else 1  # (the frame after it stops may steer)
    assert rest < m.frame_count - 1
    assert np.ptp(m.steer[rest:]) == 0.0
