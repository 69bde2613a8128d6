"""Eases on the timing curve: per-key ease in / out shape the approach and departure,
keeping the key's time, place and speed; saved in the take, validated, undoable."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from realtime.app import edit
from realtime.errors import FileFormatError, InputError
from realtime.model.rig import Rig
from realtime.model.take import DriverKey, Take, Track, load_take, save_take
from realtime.solver import solve
from realtime.solver.timing import build_slopes, eased, evaluate_eased, evaluate_timing

TIMES = np.array([0.0, 4.0, 7.0, 10.0])
DIST = np.array([0.0, 30.0, 55.0, 70.0])


def slopes() -> np.ndarray:
    out = np.empty(4)
    build_slopes(TIMES, DIST, np.ones(4), np.full(4, np.nan), 4, out)
    return out


def curve(ease_in: dict, ease_out: dict, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    e_in, e_out = np.full(4, np.nan), np.full(4, np.nan)
    for k, v in ease_in.items():
        e_in[k] = v
    for k, v in ease_out.items():
        e_out[k] = v
    return evaluate_eased(t, TIMES, DIST, slopes(), e_in, e_out)


def test_no_ease_and_a_third_are_the_plain_curve() -> None:
    t = np.linspace(-0.5, 10.5, 221)
    plain = evaluate_timing(t, TIMES, DIST, slopes())
    none = curve({}, {}, t)
    thirds = curve({1: 1 / 3, 2: 1 / 3, 3: 1 / 3}, {0: 1 / 3, 1: 1 / 3, 2: 1 / 3}, t)
    assert np.array_equal(none[0], plain[0]) and np.array_equal(none[1], plain[1])
    np.testing.assert_allclose(thirds[0], plain[0], atol=1e-9)
    np.testing.assert_allclose(thirds[1], plain[1], atol=1e-9)


@pytest.mark.parametrize("ease", [0.05, 0.2, 0.5, 0.8, 1.0])
def test_eased_curve_keeps_keys_speeds_and_never_runs_back(ease: float) -> None:
    t = np.linspace(0.0, 10.0, 2001)
    s, v = curve({1: ease, 2: ease, 3: ease}, {0: ease, 1: ease, 2: ease}, t)
    assert np.all(np.diff(s) >= -1e-12) and np.all(v >= -1e-9)
    at_keys = curve({1: ease, 2: ease, 3: ease}, {0: ease, 1: ease, 2: ease}, TIMES)
    np.testing.assert_allclose(at_keys[0], DIST, atol=1e-9)  # each key's place, at its time
    np.testing.assert_allclose(at_keys[1], slopes(), atol=1e-6)  # and at its speed
    # Speed is continuous across every key (the same speed from either side).
    for k in (1, 2):
        _, across = curve({k: ease}, {k: 0.5}, TIMES[k] + np.array([-1e-6, 1e-6]))
        assert abs(across[0] - across[1]) < 1e-3
    # Distance over a segment matches the integral of speed (the speed is the real slope).
    np.testing.assert_allclose(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(t)), DIST[-1], rtol=1e-4)


def test_stronger_ease_in_to_a_stop_slows_earlier() -> None:
    """The last key is a stop: a stronger ease in means lower speed just before it (and, as
    the gap's distance must still be covered, more speed earlier), the same key time."""
    t = np.array([9.0, 9.5, 9.8])
    _, plain = curve({}, {}, t)
    _, strong = curve({3: 0.8}, {}, t)
    _, weak = curve({3: 0.1}, {}, t)
    assert np.all(strong < plain) and np.all(plain < weak)
    early = np.array([7.3])
    assert curve({3: 0.8}, {}, early)[1][0] > curve({}, {}, early)[1][0]


def test_stronger_ease_out_of_a_start_leaves_gently() -> None:
    t = np.array([0.2, 0.5, 1.0])
    _, plain = curve({}, {}, t)
    _, strong = curve({}, {0: 0.8}, t)
    assert np.all(strong < plain)


def test_kernel_speed_is_the_slope_of_its_distance() -> None:
    e_in, e_out = np.array([np.nan, 0.7, 0.2, 0.9]), np.array([0.6, 0.15, 0.5, np.nan])
    sl = slopes()
    for x in np.linspace(0.01, 9.99, 57):
        s0, v0, a0, _ = eased(x, TIMES, DIST, sl, e_in, e_out, 4)
        s1, v1, _, _ = eased(x + 1e-6, TIMES, DIST, sl, e_in, e_out, 4)
        assert abs((s1 - s0) / 1e-6 - v0) < 1e-3 * max(1.0, abs(v0))
        assert abs((v1 - v0) / 1e-6 - a0) < 1e-2 * max(1.0, abs(a0))


def unlimited() -> Rig:
    return Rig(name="free")


def keys(ease_in: float | None) -> tuple[DriverKey, ...]:
    return (DriverKey(0.0, 0.0, 0.0), DriverKey(4.0, 0.0, 40.0),
            DriverKey(8.0, 0.0, 70.0, ease_in=ease_in))


def test_solved_vehicle_brakes_earlier_into_an_eased_stop_and_still_arrives() -> None:
    rig = unlimited()
    plain, eased_ = solve(rig, keys(None)), solve(rig, keys(0.9))
    before = int(round(7.5 * 24))  # half a second before the stop
    assert abs(eased_.speed[before]) < abs(plain.speed[before])
    for m in (plain, eased_):  # same place at the same time: on time at every key
        assert max(abs(r.lateness) for r in m.key_report) < 1.5 / 24
        assert np.hypot(*(m.zero_xy[8 * 24] - (0.0, 70.0))) < 0.05


def test_ease_round_trips_through_the_take_file(tmp_path) -> None:
    take = Take(24.0, (Track("car", "car.rig.toml", keys(0.75)
                             + (DriverKey(9.0, 0.0, 71.0, ease_out=0.2),)),))
    path = tmp_path / "a.take.json"
    save_take(take, path)
    assert load_take(path).tracks == take.tracks
    data = json.loads(path.read_text())
    assert data["tracks"][0]["keys"][2]["ease_in"] == 0.75
    assert "ease_in" not in data["tracks"][0]["keys"][0]  # absent means the plain curve


@pytest.mark.parametrize("value", [0.0, 1.5, -0.2, "slow"])
def test_bad_ease_in_a_file_names_the_field(tmp_path, value) -> None:
    path = tmp_path / "bad.take.json"
    save_take(Take(24.0, (Track("car", "car.rig.toml", keys(0.5)),)), path)
    data = json.loads(path.read_text())
    data["tracks"][0]["keys"][2]["ease_in"] = value
    path.write_text(json.dumps(data))
    with pytest.raises(FileFormatError, match=r"keys\[2\]\.ease_in"):
        load_take(path)


def test_the_solver_refuses_an_ease_out_of_range() -> None:
    bad = keys(None)[:2] + (replace(keys(None)[2], ease_in=2.0),)
    with pytest.raises(InputError, match="ease_in"):
        solve(unlimited(), bad)


def test_ease_edit_is_one_undoable_command() -> None:
    take = Take(24.0, (Track("car", "car.rig.toml", keys(None)),))
    doc = edit.Document(take, (unlimited(),), ("car.rig.toml",))
    history = edit.History(doc)
    history.do(edit.ease_key(doc, 0, 2, "in", 5.0))  # clamped to the largest ease
    assert history.doc.tracks[0].keys[2].ease_in == 1.0
    history.do(edit.ease_key(history.doc, 0, 2, "in", None))
    assert history.doc.tracks[0].keys[2].ease_in is None
    history.undo()
    history.undo()
    assert history.doc.take == take
    history.redo()
    assert history.doc.tracks[0].keys[2].ease_in == 1.0
