"""The run-on (a vehicle not at rest by the default range's end): computed with less work,
the same motions as the plain way (a pass over the default range, then every vehicle again
over the longer one)."""

from __future__ import annotations

import dataclasses
from dataclasses import replace

import numpy as np
import pytest
from solver_cases import GENTLE, HAIRPIN, ROOMY, SEDAN, assert_same_motions

import realtime.solver as solver
from realtime.bench.limits_cases import scenario
from realtime.model.take import DriverKey as K
from realtime.solver.intent import intent_block
from realtime.solver.preview import reference_table
from realtime.solver.zerocache import forget

FPS = 24.0


def _plain_zero_rig(keys_list, arrays, limits, fps, count, cap):
    """The zero rig as computed before: every stage over ``count`` frames, and where a
    vehicle has not come to rest by then, every stage again over the run-on's ``cap``."""
    def over(frames: int) -> tuple:
        time = np.arange(frames) / fps
        block = intent_block(keys_list, time, np.minimum(solver.COAST_DECEL, arrays.max_brake))
        reference = reference_table(block, limits, 1.0 / fps)
        out, flags, settled = solver.zero_rig(1.0 / fps, block.frames, reference,
                                              block.table_count, block.run_start,
                                              block.run_direction, block.run_rests, limits)
        return time, block, out, flags, settled

    answer = over(count)
    if answer[4].max() >= count:
        answer = over(cap)
    return answer


def _solve_both(rigs, takes, monkeypatch, frames=None) -> tuple[list, list]:
    forget()  # every zero rig computed, in both
    got = solver.solve_many(rigs, takes, fps=FPS, frames=frames)
    forget()
    with monkeypatch.context() as m:
        m.setattr(solver, "_zero_rig", _plain_zero_rig)
        want = solver.solve_many(rigs, takes, fps=FPS, frames=frames)
    return got, want


# a hairpin the sedan cannot steer, at 0.8 of its time: it comes to rest after its last key
LATE = tuple(replace(k, t=k.t * 0.8) for k in HAIRPIN[:4])
# ends at 40 km/h, 10 s in: its intent rolls on to a stop past the other tracks' last keys
ROLLS_ON = (*HAIRPIN[:3], K(10.0, -7.0, -40.0, 180.0, speed_kmh=40))
# on time (at rest at its last key, 12 s in), with refined windows near its end (its motion
# over a range that ended a few frames after its last key once differed from this one)
U_TURN = scenario("u_turn_one_key")
# ends with a high pinned speed over a short last stretch (the timing caps it), so its
# intent stops long before the estimate from the pinned speed says; on time
CAPPED = (K(0.0, 0.0, 0.0, 0.0, speed_kmh=20), K(4.0, 0.0, 22.0, 0.0),
          K(5.0, 0.0, 23.0, 0.0, speed_kmh=100))


def _gentle(scale: float, dx: float = 30.0) -> tuple:
    """A drive with one braking limit at its stop (at 8 s times ``scale``): it comes to rest
    at its last key, a frame after it unless the key falls on a frame, as at 9 s."""
    return tuple(replace(k, t=k.t * scale, x=k.x + dx) for k in GENTLE[:3])


def test_the_intent_over_a_longer_range_begins_as_the_shorter_one() -> None:
    takes = [LATE, ROLLS_ON, _gentle(0.5)]
    coast = np.full(3, solver.COAST_DECEL)
    short = intent_block(takes, np.arange(200) / FPS, coast)
    long = intent_block(takes, np.arange(900) / FPS, coast)
    assert np.array_equal(long.frames[..., :200], short.frames)
    for f in dataclasses.fields(short):
        if f.name != "frames":
            assert np.array_equal(getattr(long, f.name), getattr(short, f.name), equal_nan=True)


@pytest.mark.parametrize("case", ["rolls_on", "late_at_a_stop", "late_behind", "guess_on_time",
                                  "on_time", "looks_late", "range_asked"])
def test_the_run_on_gives_the_plain_way_s_motions(case, monkeypatch) -> None:
    """A late vehicle among vehicles on time: every motion, bit for bit, as the plain way.
    Whichever way the run-on is found: a track whose intent rolls on past the range (tried
    first, late: no pass over the default range); a vehicle late at a stop key (found by
    that pass), also behind another whose last key is later; a track that only looks as
    if it rolls on, tried first and on time (its answer from that pass is reused), beside
    a late one or with nobody late; nobody late; a range asked for. (The vehicles on time
    run on too: over the longer range a motion can differ, the u-turn's by about 0.01 mm,
    so holding one at rest would not give the same.)"""
    rigs = [SEDAN, ROOMY, ROOMY]
    frames = None
    if case == "rolls_on":
        takes = [ROLLS_ON, _gentle(1.1), _gentle(0.8, 60.0), U_TURN.keys]
        rigs = [SEDAN, ROOMY, ROOMY, U_TURN.rig]
    elif case == "late_at_a_stop":
        takes = [_gentle(0.8), LATE, _gentle(0.6, 60.0)]
        rigs = [ROOMY, SEDAN, ROOMY]
    elif case == "late_behind":  # the last key (9 s, on a frame) is on time
        takes = [LATE, _gentle(1.125)]
        rigs = [SEDAN, ROOMY]
    elif case == "guess_on_time":
        takes = [CAPPED, LATE]
        rigs = [ROOMY, SEDAN]
        # the capped track looks the latest to come to rest, and is on time on its own
        coast = np.minimum(solver.COAST_DECEL, np.array([r.limits.max_brake for r in rigs]))
        ends = solver._intent_ends(takes, coast)
        assert np.argmax(ends) == 0 and ends[0] > LATE[-1].t
        assert solver.solve(ROOMY, CAPPED).frame_count < LATE[-1].t * FPS
    elif case == "looks_late":  # the capped track tried first; nobody runs on
        takes = [_gentle(1.125), CAPPED]
        rigs = [ROOMY, ROOMY]
    elif case == "on_time":
        takes = [_gentle(1.125), _gentle(0.8, 60.0), _gentle(1.0, 90.0)]
        rigs = [ROOMY, ROOMY, ROOMY]
    else:
        takes = [ROLLS_ON, _gentle(1.1), _gentle(0.8, 60.0), U_TURN.keys]
        rigs = [SEDAN, ROOMY, ROOMY, U_TURN.rig]
        frames = 150
    got, want = _solve_both(rigs, takes, monkeypatch, frames)
    last = max(k[-1].t for k in takes)
    ran_on = got[0].frame_count > int(last * FPS) + 1
    assert ran_on == (case not in ("on_time", "looks_late", "range_asked"))
    assert_same_motions(got, want)


RANGE_CASES = [("hairpin", 0.8), ("hairpin", 0.9), ("parking", 1.2), ("slalom", 1.0),
               ("short_stop", 1.0)]


@pytest.mark.parametrize(("name", "scale"), RANGE_CASES)
def test_a_motion_is_the_same_over_any_longer_range_and_beside_any_vehicle(name, scale):
    """Solved alone, over longer ranges asked for, and beside a vehicle that runs on far
    past its keys, a vehicle's motion is the same on every frame they share: where the
    range ends (or who is solved with it) changes nothing the refinement chooses. (The
    hairpin at 0.8x and 0.9x its time and the parking bay at 1.2x once chose different
    windows when the range ended a few frames later.)"""
    s = scenario(name)
    keys = tuple(replace(k, t=k.t * scale) for k in s.keys)
    alone = solver.solve(s.rig, keys)
    rushed = (K(0.0, 100.0, 0.0, 0.0), K(keys[-1].t, 100.0, 400.0, 0.0))  # 400 m: far late
    beside = solver.solve_many([s.rig, s.rig], [keys, rushed])[0]
    assert beside.frame_count > alone.frame_count + 24, "the other vehicle is not late"
    n = alone.frame_count
    for m in [solver.solve(s.rig, keys, frames=n + extra) for extra in (1, 6, 25, 61)] + [beside]:
        assert np.array_equal(m.zero_xy[:n], alone.zero_xy)
        assert np.array_equal(m.steer[:n], alone.steer)
        assert np.array_equal(m.speed[:n], alone.speed)
        assert np.all(m.speed[n:] == 0.0) and np.ptp(m.steer[n - 1:]) == 0.0  # parked


@pytest.mark.parametrize("frames", [None, 150])
def test_the_vehicles_asked_for_alone_are_the_whole_batch_s(frames) -> None:
    """``only``: the motions of some vehicles, each the one a solve of all of them gives,
    bit for bit, on the whole batch's timeline (here on past one that rolls on), in the
    order asked; an unknown or repeated vehicle is refused."""
    rigs = [SEDAN, ROOMY, ROOMY, U_TURN.rig]
    takes = [ROLLS_ON, _gentle(1.1), _gentle(0.8, 60.0), U_TURN.keys]
    every = solver.solve_many(rigs, takes, fps=FPS, frames=frames)
    if frames is None:
        assert every[1].frame_count > int(_gentle(1.1)[-1].t * FPS) + 1 + 24, "no run-on"
    for only in ([1], [3, 0], [2, 1, 0, 3]):
        got = solver.solve_many(rigs, takes, fps=FPS, frames=frames, only=only)
        assert_same_motions(got, [every[i] for i in only])
    for bad in ([4], [1, 1], [-1]):
        with pytest.raises(ValueError, match="only must name"):
            solver.solve_many(rigs, takes, fps=FPS, only=bad)
