"""The zero-rig cache keyed by what the zero rig is computed from (the packed keys, the
coast deceleration, the frame rate and count, the limits, the iteration count): a
remembered answer is the one computed, and any one of those changed is a fresh answer."""

from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np
import pytest
from solver_cases import GENTLE, HAIRPIN, ROOMY, SEDAN, assert_same_motions

import realtime.solver as solver
from realtime.solver import zerocache
from realtime.solver.intent import pack_keys

FPS = 24.0
GENTLE_BESIDE = tuple(replace(k, x=k.x + 30.0) for k in GENTLE[:3])


@pytest.fixture
def integrated(monkeypatch) -> list[int]:
    """How many vehicles each call of the zero-rig kernel computed (the real kernel)."""
    counts: list[int] = []
    original = zerocache._integrate

    def counting(dt, pick, *args):
        counts.append(len(pick))
        return original(dt, pick, *args)

    monkeypatch.setattr(zerocache, "_integrate", counting)
    return counts


def test_a_remembered_answer_is_the_one_computed(integrated) -> None:
    rigs, takes = [SEDAN, ROOMY], [HAIRPIN, GENTLE_BESIDE]
    zerocache.forget()
    first = solver.solve_many(rigs, takes, fps=FPS)
    assert sum(integrated) > 0
    integrated.clear()
    again = solver.solve_many(rigs, takes, fps=FPS)
    assert sum(integrated) == 0  # every zero rig remembered
    zerocache.forget()
    fresh = solver.solve_many(rigs, takes, fps=FPS)
    assert_same_motions(again, first)
    assert_same_motions(fresh, first)
    # one vehicle changed: only its zero rig is computed again
    moved = (*GENTLE_BESIDE[:2], replace(GENTLE_BESIDE[2], x=GENTLE_BESIDE[2].x + 1.0))
    solver.solve_many(rigs, takes, fps=FPS)
    integrated.clear()
    solver.solve_many(rigs, [HAIRPIN, moved], fps=FPS)
    assert sum(integrated) == 1


def _variant(name: str, monkeypatch) -> dict:
    """The base solve's arguments with one input of the zero rig changed."""
    rigs, takes = [SEDAN, ROOMY], [HAIRPIN, GENTLE_BESIDE]
    args = {"rigs": rigs, "keys_list": takes, "fps": FPS, "frames": None}
    if name == "key":
        args["keys_list"] = [(*HAIRPIN[:2], replace(HAIRPIN[2], x=HAIRPIN[2].x - 0.5),
                              *HAIRPIN[3:]), GENTLE_BESIDE]
    elif name == "key speed":
        args["keys_list"] = [(replace(HAIRPIN[0], speed_kmh=35), *HAIRPIN[1:]), GENTLE_BESIDE]
    elif name == "fps":
        args["fps"] = 25.0
    elif name == "frames":
        count = solver.frame_count_for(takes, FPS)
        args["frames"] = count + 48  # a longer range than the default's
    elif name == "limit":
        limits = replace(SEDAN.limits, max_steer_rate_deg=45.0)
        args["rigs"] = [replace(SEDAN, limits=limits), ROOMY]
    elif name == "coast":
        limits = replace(SEDAN.limits, max_brake=3.0)  # the coast deceleration with it
        args["rigs"] = [replace(SEDAN, limits=limits), ROOMY]
    elif name == "iterations":
        monkeypatch.setattr(solver, "zero_rig",
                            functools.partial(zerocache.zero_rig, iterations=0))
    return args


@pytest.mark.parametrize("name", ["key", "key speed", "fps", "frames", "limit", "coast",
                                  "iterations"])
def test_any_input_changed_is_a_fresh_answer(name, monkeypatch) -> None:
    """The base solve remembered, then one input changed: the motions are those of a solve
    with nothing remembered, and not the base's."""
    zerocache.forget()
    base = solver.solve_many([SEDAN, ROOMY], [HAIRPIN, GENTLE_BESIDE], fps=FPS)
    args = _variant(name, monkeypatch)
    after_base = solver.solve_many(**args)
    zerocache.forget()
    fresh = solver.solve_many(**args)
    assert_same_motions(after_base, fresh)
    changed = after_base[0]
    assert (changed.zero_xy.shape != base[0].zero_xy.shape
            or not np.array_equal(changed.zero_xy, base[0].zero_xy)
            or not np.array_equal(changed.limit_flags, base[0].limit_flags))


def test_key_digests_differ_wherever_an_input_does() -> None:
    packed, counts = pack_keys([HAIRPIN, GENTLE_BESIDE])
    coast = np.array([solver.COAST_DECEL, 4.0])
    limits = np.arange(2 * 7, dtype=float).reshape(2, 7)

    def digests(packed=packed, counts=counts, coast=coast, fps=FPS, frames=300,
                limits=limits) -> list[bytes]:
        return zerocache.key_digests(packed, counts, coast, fps, frames, limits)

    base = digests()
    assert base == digests(packed.copy(), counts.copy(), coast.copy(), FPS, 300, limits.copy())
    assert base[0] != base[1]
    moved = packed.copy()
    moved[1, 1, 1] += 1e-12
    padded = np.full((2, packed.shape[1] + 1, packed.shape[2]), np.nan)
    padded[:, : packed.shape[1]] = packed  # the same keys in a batch with a longer track
    tighter = limits.copy()
    tighter[1, 3] *= 0.5
    others = [digests(packed=moved), digests(counts=counts + [0, 1]),
              digests(coast=coast + [0.0, 0.5]), digests(fps=25.0), digests(frames=301),
              digests(limits=tighter), digests(packed=padded)]
    for other in others:
        assert other[1] != base[1]
    assert others[0][0] == base[0]  # the other vehicle's inputs, and digest, are the same
    seen = set(base)
    for other in others:
        seen.update(other)
    assert len(seen) == 2 + len(others) + 3  # fps, frames and padding change both vehicles'
