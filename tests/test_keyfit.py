"""Key fitting: scripted drives become few keys whose solve reproduces the drive."""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from realtime.bench.keyfit import incremental, path_error, rdp_baseline, uniform_baseline
from realtime.capture import scripted
from realtime.capture.fitreport import fit_report
from realtime.capture.keyfit import FitSettings, Samples, fit_keys
from realtime.model.rig import load_rig
from realtime.model.scene import load_scene
from realtime.solver import solve

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "scenes" / "default" / "rigs" / "sedan.rig.toml"
DRIVES = {d.name: d for d in scripted.drives()}


@cache
def rig():
    return load_rig(RIG)


@cache
def hills():
    return load_scene(ROOT / "scenes" / "default").terrain


@cache
def drive(name: str):
    d = DRIVES[name]
    terrain = hills() if d.on_terrain else None
    samples = Samples.from_trajectory(scripted.replay(rig(), d.controls, d.start, terrain))
    return samples, terrain


@cache
def fitted(name: str):
    samples, _ = drive(name)
    return fit_keys(samples, rig())


@pytest.mark.parametrize("name", list(DRIVES))
def test_keys_reproduce_the_drive_within_tolerance(name):
    """Solving the fitted keys with the same rig (and terrain) stays within 5 cm at
    matched time and 1 deg of heading while moving, at every frame of the drive, and
    never hits a limit the drive was not at."""
    samples, terrain = drive(name)
    keys = fitted(name)
    report = fit_report(rig(), keys, samples, terrain)
    settings = FitSettings()
    assert report.intent_position_error <= settings.tolerance + 1e-9
    assert report.max_position_error <= settings.tolerance + 1e-3, report.summary()
    assert report.max_heading_error_deg <= settings.heading_tolerance_deg + 0.05
    assert report.limit_trips == 0, report.summary()


@pytest.mark.parametrize("name", list(DRIVES))
def test_fewer_than_half_the_keys_of_either_baseline(name):
    samples, _ = drive(name)
    keys = fitted(name)
    error = path_error(keys, samples)
    assert 2 * len(keys) <= uniform_baseline(samples, error)
    assert 2 * len(keys) <= rdp_baseline(samples, error)


@pytest.mark.parametrize("name", ["slalom", "three-point-turn"])
def test_incremental_fit_gives_the_batch_keys(name):
    samples, _ = drive(name)
    keys, costs = incremental(samples, rig())
    assert keys == fitted(name)
    assert len(costs) > 100


def test_stops_become_holds_and_gear_changes_reverse_keys():
    keys = fitted("three-point-turn")
    samples, _ = drive("three-point-turn")
    holds = [i for i in range(1, len(keys)) if (keys[i].x, keys[i].y) == (keys[i - 1].x,
                                                                        keys[i - 1].y)]
    assert len(holds) >= 2  # stands while the wheels turn, twice
    reverse = [k.reverse for k in keys]
    assert any(reverse) and not all(reverse)
    # A parked start holds too: the stop-and-go drive stands for its first second.
    first = fitted("stop-and-go")[:2]
    assert (first[0].x, first[0].y) == (first[1].x, first[1].y) and first[1].t >= 0.9


def test_tolerances_are_settable():
    samples, _ = drive("slalom")
    loose = fit_keys(samples, rig(), FitSettings(tolerance=0.3, heading_tolerance_deg=4.0))
    tight = fit_keys(samples, rig(), FitSettings(tolerance=0.01, heading_tolerance_deg=0.3))
    assert len(loose) < len(fitted("slalom")) < len(tight)
    assert path_error(tight, samples) <= 0.01 + 1e-9


def test_keys_carry_fitted_handles_and_speed_pins():
    keys = fitted("hills-2min")
    moving = [k for k in keys[1:-1] if k.speed_kmh]
    assert moving and all(k.tan_in is not None and k.tan_in > 0 for k in keys[1:] if k.tan_in)
    assert any(k.tan_out is not None for k in keys)


def test_bad_samples_are_refused_with_a_reason():
    with pytest.raises(ValueError, match="increasing"):
        Samples.of([0, 1, 1], [0, 1, 2], [0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="NaN"):
        Samples.of([0, 1, 2], [0, math.nan, 2], [0, 0, 0], [0, 0, 0])
    assert len(fit_keys(Samples.of([0.0], [1.0], [2.0], [0.0]), rig())) == 1


def test_a_standing_vehicle_is_one_hold():
    t = np.linspace(0, 5, 601)
    samples = Samples.of(t, np.full_like(t, 3.0), np.full_like(t, -2.0), np.full_like(t, 0.5))
    keys = fit_keys(samples, rig())
    assert len(keys) == 2 and keys[-1].t == pytest.approx(5.0)
    assert (keys[0].x, keys[0].y) == (keys[1].x, keys[1].y)


def test_a_drive_ending_moving_ends_its_last_key_on_a_frame():
    """The take is solved to its last whole frame: a drive that ends moving puts its last
    key there (the vehicle runs on from it), so the key is reached, not reported missed."""
    fps = FitSettings().fps
    samples = Samples.from_trajectory(
        scripted.replay(rig(), DRIVES["slalom"].controls, duration=6.03))
    keys = fit_keys(samples, rig())
    last = keys[-1]
    assert last.speed_kmh and last.speed_kmh > 10
    assert samples.time[-1] - 1.0 / fps < last.t < samples.time[-1]
    assert last.t * fps == pytest.approx(round(last.t * fps), abs=1e-6)
    motion = solve(rig(), keys, fps=fps, frames=int(math.floor(last.t * fps + 1e-9)) + 1)
    report = motion.key_report[-1]
    assert math.isfinite(report.lateness) and report.lateness < 0.01
    assert report.miss <= FitSettings().tolerance


def test_the_warm_up_reaches_the_kernel_a_recording_runs():
    """The window calls warm_up at start so that a first recording does not wait on the
    fit's compile: it must go through the same kernel with the same argument types."""
    from realtime.capture import keyfit

    keyfit.warm_up()
    warmed = set(keyfit.fit_segment.signatures)
    assert warmed
    fitter = keyfit.KeyFitter(rig())
    for i in range(48):
        fitter.push(i / 24.0, 0.0, 8.0 * i / 24.0, 0.0, 8.0)
        fitter.advance()
    fitter.finish()
    assert set(keyfit.fit_segment.signatures) == warmed  # nothing new compiled
