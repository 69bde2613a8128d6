"""Intent path and timing: through every key with its heading, G1, monotone, on time."""

from __future__ import annotations

import re

import numpy as np
import pytest
from solver_cases import FREE, GENTLE, THREE_POINT

from realtime.model.take import DriverKey as K
from realtime.solver import solve
from realtime.solver.intent import intent_block, pack_keys
from realtime.solver.layout import I_SPEED, I_X, I_Y
from realtime.solver.path import TABLE_SAMPLES, build_segments, evaluate, forward, pose_on_segment
from realtime.solver.timing import build_slopes, evaluate_timing


def _segments(keys):
    packed, counts = pack_keys([keys])
    n = int(counts[0])
    control = np.zeros((n, 4, 2))
    direction, length = np.zeros(n), np.zeros(n)
    table = np.zeros((n, TABLE_SAMPLES))
    build_segments(packed[0], n, control, direction, length, table)
    return control[: n - 1], direction[: n - 1], length[: n - 1], table[: n - 1]


def _angle(a: float, b: float) -> float:
    return abs(float(np.angle(np.exp(1j * (a - b)))))


def test_path_passes_through_every_key_with_its_heading_and_is_g1() -> None:
    for keys in (GENTLE, THREE_POINT):
        control, direction, length, _ = _segments(keys)
        for i, key in enumerate(keys):
            for seg, u in ((i - 1, 1.0), (i, 0.0)):
                if not 0 <= seg < len(control):
                    continue
                x, y, heading, _ = pose_on_segment(control[seg], direction[seg],
                                                   length[seg] <= 0, key.heading, u)
                assert np.allclose([x, y], [key.x, key.y], atol=1e-12)
                # both sides of a key face the key's heading: G1, heading as keyed
                assert _angle(heading, key.heading) < 1e-9


def test_arc_length_tables_match_dense_sampling() -> None:
    control, _, length, table = _segments(GENTLE)
    u = np.linspace(0, 1, 20001)
    for seg in range(len(control)):
        pts = np.array([evaluate(control[seg], float(t))[:2] for t in u])
        dense = np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1))
        assert abs(dense - length[seg]) < 1e-3 * max(1.0, dense)
        assert np.all(np.diff(table[seg]) >= 0)


def test_timing_is_monotone_and_reaches_each_key_at_its_time() -> None:
    for keys in (GENTLE, THREE_POINT):
        time = np.linspace(0, keys[-1].t, 4001)
        block = intent_block([keys], time, np.array([3.0]))
        assert np.all(np.diff(block.frames[0, 5]) >= -1e-12)
        at_keys = intent_block([keys], np.array([k.t for k in keys]), np.array([3.0]))
        xy = at_keys.frames[0, I_X:I_Y + 1].T
        assert np.allclose(xy, [[k.x, k.y] for k in keys], atol=1e-9)


def test_pinned_speed_holds_and_cusps_stop() -> None:
    keys = (K(0, 0, 0, 0), K(2, 0, 10, 0, speed_kmh=36), K(4, 0, 20, 0), K(6, 0, 20, 0),
            K(8, 0, 12, 0, reverse=True))
    speed = intent_block([keys], np.array([k.t for k in keys]), np.array([3.0])).frames[0, I_SPEED]
    assert np.isclose(abs(speed[1]), 10.0)  # 36 km/h
    assert speed[0] == 0 and speed[-1] == 0  # starts and ends at rest
    hold = intent_block([keys], np.linspace(4, 6, 50), np.array([3.0])).frames[0]
    assert np.allclose(hold[I_SPEED], 0) and np.allclose(hold[I_X:I_Y + 1].T, [0, 20])
    rev = intent_block([keys], np.linspace(6.01, 7.99, 50), np.array([3.0])).frames[0]
    assert np.all(rev[I_SPEED] < 0)  # reverse segments drive backwards


def test_monotone_even_with_an_extreme_pinned_speed() -> None:
    times, dist = np.array([0, 1, 2.0]), np.array([0, 1, 2.0])
    slope = np.zeros(3)
    build_slopes(times, dist, np.array([1, 1.0]), np.array([np.nan, 50.0, np.nan]), 3, slope)
    s, v = evaluate_timing(np.linspace(0, 2, 2001), times, dist, slope)
    assert np.all(np.diff(s) >= -1e-12) and np.all(v >= -1e-12)
    assert slope[1] == 3.0  # clamped to three times the secant (Fritsch-Carlson)


def test_heading_follows_the_tangent_and_reverse_faces_away() -> None:
    motion = solve(FREE, THREE_POINT, fps=96)
    step = np.diff(motion.intent_xy, axis=0)
    sign = np.sign(motion.speed)
    steady = (sign[1:] == sign[:-1]) & (np.abs(motion.speed[1:]) > 0.05)
    mid = 0.5 * (motion.intent_heading[1:] + motion.intent_heading[:-1])
    along = np.sum(step * forward(mid), axis=1)
    assert np.all(np.sign(along[steady]) == sign[1:][steady])
    assert np.any(sign < 0) and np.any(sign > 0)


def test_bad_keys_name_the_track_and_the_key():
    good = [K(0.0, 0.0, 0.0), K(2.0, 0.0, 10.0)]
    cases = [
        ([], "track 'bus' has no keys"),
        ([good[0], K(float("nan"), 0.0, 5.0)], "track 'bus', key 1: t must be a finite"),
        ([good[0], K(1.0, 0.0, float("inf"))], "track 'bus', key 1: y must be a finite"),
        ([good[1], good[0]], "track 'bus', key 1: time 0 s is not after key 0's 2 s"),
        ([good[0], K(0.0, 5.0, 5.0)], "track 'bus', key 1: time 0 s is not after"),
    ]
    for keys, message in cases:
        with pytest.raises(ValueError, match=re.escape(message)):
            pack_keys([good, keys], names=["car", "bus"])
    with pytest.raises(ValueError, match=re.escape("track 1 has no keys")):
        pack_keys([good, []])
