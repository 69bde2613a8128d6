"""Each track's key check and intent kept between solves (``realtime.solver.intentcache``):
a kept intent is the one computed, a changed track is computed afresh, and keys that may
change (a list) are never kept."""

from __future__ import annotations

from dataclasses import fields, replace

import numpy as np
import pytest
from solver_cases import GENTLE, HAIRPIN

from realtime.errors import InputError
from realtime.solver import intentcache, zerocache
from realtime.solver.intent import intent_block

TIME = np.arange(300) / 24.0
COAST = np.array([3.0, 4.0, 3.0])
SHIFTED = tuple(replace(k, x=k.x + 30.0) for k in GENTLE)


@pytest.fixture
def computed(monkeypatch) -> list[int]:
    """How many tracks each call of the intent computed (the real kernel)."""
    counts: list[int] = []
    original = intentcache.intent_block

    def counting(keys_list, *args, **kwargs):
        counts.append(len(keys_list))
        return original(keys_list, *args, **kwargs)

    monkeypatch.setattr(intentcache, "intent_block", counting)
    intentcache.forget()
    return counts


def _same(a, b) -> None:
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        assert x.shape == y.shape and x.dtype == y.dtype, f.name
        assert np.array_equal(x, y, equal_nan=True), f.name


def test_a_kept_intent_is_the_one_computed_and_only_changed_tracks_are_computed(computed):
    takes = [HAIRPIN, GENTLE, SHIFTED]
    first = intentcache.intent(takes, TIME, COAST)
    _same(first, intent_block(takes, TIME, COAST))
    again = intentcache.intent(takes, TIME, COAST)
    assert computed == [3], "the second call computed nothing"
    _same(again, first)
    edited = (HAIRPIN[0], replace(HAIRPIN[1], x=HAIRPIN[1].x + 0.5), *HAIRPIN[2:])
    mixed = intentcache.intent([edited, GENTLE, SHIFTED], TIME, COAST)
    assert computed == [3, 1], "only the edited track is computed again"
    _same(mixed, intent_block([edited, GENTLE, SHIFTED], TIME, COAST))


def test_another_grid_coast_or_batch_width_is_computed_afresh(computed):
    takes = [GENTLE, SHIFTED]
    intentcache.intent(takes, TIME, COAST[:2])
    longer = np.arange(400) / 24.0
    _same(intentcache.intent(takes, longer, COAST[:2]), intent_block(takes, longer, COAST[:2]))
    _same(intentcache.intent(takes, TIME, COAST[:2] + 1.0),
          intent_block(takes, TIME, COAST[:2] + 1.0))
    wider = [GENTLE, SHIFTED, HAIRPIN + (replace(HAIRPIN[-1], t=HAIRPIN[-1].t + 2.0),)]
    _same(intentcache.intent(wider, TIME, COAST), intent_block(wider, TIME, COAST))
    assert computed == [2, 2, 2, 3]


def test_keys_in_a_list_are_never_kept(computed):
    keys = list(GENTLE)
    intentcache.intent([keys], TIME, COAST[:1])
    keys[1] = replace(keys[1], y=keys[1].y + 2.0)  # the owner changes the list in place
    _same(intentcache.intent([keys], TIME, COAST[:1]), intent_block([keys], TIME, COAST[:1]))
    assert computed == [1, 1]


def test_forget_drops_the_kept_intents(computed):
    intentcache.intent([GENTLE], TIME, COAST[:1])
    zerocache.forget()  # the benchmarks' "nothing remembered"
    intentcache.intent([GENTLE], TIME, COAST[:1])
    assert computed == [1, 1]


def test_good_keys_are_checked_once_and_bad_ones_refused_every_time(monkeypatch):
    looks: list[int] = []
    original = intentcache.check_keys
    monkeypatch.setattr(intentcache, "check_keys",
                        lambda keys, track: (looks.append(len(keys)), original(keys, track)))
    intentcache.forget()
    bad = (GENTLE[0], replace(GENTLE[1], t=GENTLE[0].t))
    for _ in range(2):
        with pytest.raises(InputError, match="duplicate"):
            intentcache.checked(bad, "'car'")
    for _ in range(3):
        intentcache.checked(GENTLE, "'car'")
    intentcache.checked(list(GENTLE), "'car'")  # a list: looked at every time
    assert looks == [2, 2, len(GENTLE), len(GENTLE)]
