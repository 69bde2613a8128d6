"""Intent path and timing: through every key with its heading, G1, monotone, on time."""

from __future__ import annotations

import numpy as np
from solver_cases import FREE, GENTLE, THREE_POINT

from realtime.model.take import DriverKey as K
from realtime.solver import solve
from realtime.solver.intent import intent_motion
from realtime.solver.path import build_path, forward
from realtime.solver.timing import build_timing


def test_path_passes_through_every_key_with_its_heading_and_is_g1() -> None:
    for keys in (GENTLE, THREE_POINT):
        path = build_path(keys)
        for i, key in enumerate(keys):
            seg_after = min(i, len(keys) - 2)
            seg_before = max(i - 1, 0)
            u = 0.0 if i < len(keys) - 1 else 1.0
            pos, heading, _ = path.evaluate(np.array([seg_after]), np.array([u]))
            assert np.allclose(pos[0], [key.x, key.y], atol=1e-12)
            assert abs(np.angle(np.exp(1j * (heading[0] - key.heading)))) < 1e-9
            if 0 < i < len(keys) - 1:  # both sides of an inner key share the tangent line
                _, h_in, _ = path.evaluate(np.array([seg_before]), np.array([1.0]))
                _, h_out, _ = path.evaluate(np.array([seg_after]), np.array([0.0]))
                assert abs(np.angle(np.exp(1j * (h_in[0] - h_out[0])))) < 1e-9


def test_arc_length_tables_match_dense_sampling() -> None:
    path = build_path(GENTLE)
    u = np.linspace(0, 1, 20001)
    for seg in range(len(path.length)):
        pos, _, _ = path.evaluate(np.full(len(u), seg), u)
        dense = np.sum(np.linalg.norm(np.diff(pos, axis=0), axis=1))
        assert abs(dense - path.length[seg]) < 1e-3 * max(1.0, dense)


def test_timing_is_monotone_and_reaches_each_key_at_its_time() -> None:
    for keys in (GENTLE, THREE_POINT):
        time = np.linspace(0, keys[-1].t, 4001)
        intent = intent_motion(keys, time)
        assert np.all(np.diff(intent.distance) >= -1e-12)
        at_keys = intent_motion(keys, np.array([k.t for k in keys]))
        assert np.allclose(at_keys.xy, [[k.x, k.y] for k in keys], atol=1e-9)


def test_pinned_speed_holds_and_cusps_stop() -> None:
    keys = (K(0, 0, 0, 0), K(2, 0, 10, 0, speed_kmh=36), K(4, 0, 20, 0), K(6, 0, 20, 0),
            K(8, 0, 12, 0, reverse=True))
    times = np.array([k.t for k in keys])
    intent = intent_motion(keys, times)
    assert np.isclose(abs(intent.speed[1]), 10.0)  # 36 km/h
    assert intent.speed[0] == 0 and intent.speed[-1] == 0  # starts and ends at rest
    hold = intent_motion(keys, np.linspace(4, 6, 50))
    assert np.allclose(hold.speed, 0) and np.allclose(hold.xy, [0, 20])
    rev = intent_motion(keys, np.linspace(6.01, 7.99, 50))
    assert np.all(rev.speed < 0)  # reverse segments drive backwards


def test_monotone_even_with_an_extreme_pinned_speed() -> None:
    timing = build_timing(np.array([0, 1, 2.0]), np.array([0, 1, 2.0]), np.array([1, 1.0]),
                          np.array([np.nan, 50.0, np.nan]))
    s, v, _ = timing.evaluate(np.linspace(0, 2, 2001))
    assert np.all(np.diff(s) >= -1e-12) and np.all(v >= -1e-12)


def test_heading_follows_the_tangent_and_reverse_faces_away() -> None:
    motion = solve(FREE, THREE_POINT, fps=96)
    step = np.diff(motion.intent_xy, axis=0)
    sign = np.sign(motion.speed)
    steady = (sign[1:] == sign[:-1]) & (np.abs(motion.speed[1:]) > 0.05)
    mid = 0.5 * (motion.intent_heading[1:] + motion.intent_heading[:-1])
    along = np.sum(step * forward(mid), axis=1)
    assert np.all(np.sign(along[steady]) == sign[1:][steady])
    assert np.any(sign < 0) and np.any(sign > 0)
