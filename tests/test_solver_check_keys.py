"""The solver's key check: its quick test of plain keys never accepts what the field by
field check refuses, and refused keys get the same message either way."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from realtime.errors import InputError
from realtime.model.bounds import MAX_COORD, MAX_HANDLE, MAX_KEY_TIME, MAX_SPEED_KMH
from realtime.model.take import DriverKey
from realtime.solver.intent import _check_each_key, check_keys

# Values on, inside and just outside every range, of the types a caller might pass.
EDGES = [0.0, -0.0, 1e-300, 0.005, 0.01, 0.5, 1.0, 1.5, 90.0, -90.0, 1e6, -1e6, 1e6 + 1,
         MAX_COORD, -MAX_COORD, MAX_KEY_TIME, MAX_KEY_TIME + 1, MAX_HANDLE, MAX_HANDLE * 2,
         MAX_SPEED_KMH, MAX_SPEED_KMH + 1, math.nan, math.inf, -math.inf, -1.0]
VALUES = st.one_of(st.sampled_from(EDGES), st.sampled_from(EDGES).map(np.float64),
                   st.sampled_from([None, True, 2, -1, "1"]))
FIELDS = ("x", "y", "heading_deg", "tan_in", "tan_out", "speed_kmh", "ease_in", "ease_out")
GAPS = [1.0, 1e-3, 1e-3 - 1e-9, 1e-3 - 1e-8, 0.0, -1.0, math.nan]


def outcome(check, keys) -> str | None:
    try:
        check(keys, "'car'")
    except InputError as e:
        return str(e)
    return None


@st.composite
def tracks(draw) -> list[DriverKey]:
    """Good keys (3 s apart, 10 m, plain handles, speeds and eases), each with none, one
    or two of its fields and the gap before it moved onto an edge."""
    keys, t = [], draw(st.sampled_from([0.0, 1.0, MAX_KEY_TIME, -1.0, math.nan]))
    for i in range(draw(st.integers(1, 3))):
        fields = {"t": t, "x": 10.0 * i, "y": 0.0, "heading_deg": 0.0, "tan_in": 1.0,
                  "tan_out": 2.0, "speed_kmh": 30.0, "ease_in": 0.3, "ease_out": 0.5}
        for name in draw(st.lists(st.sampled_from(FIELDS), max_size=2)):
            fields[name] = draw(VALUES)
        keys.append(DriverKey(**fields))
        t = t + draw(st.sampled_from(GAPS + [3.0] * 4))
    return keys


@settings(max_examples=600, deadline=None)
@given(tracks())
def test_quick_check_agrees_with_the_full_check(keys):
    assert outcome(check_keys, keys) == outcome(_check_each_key, keys)


def test_every_edge_of_every_field_agrees():
    good = {"t": 3.0, "x": 10.0, "y": 0.0, "heading_deg": 0.0, "tan_in": 1.0, "tan_out": 2.0,
            "speed_kmh": 30.0, "ease_in": 0.3, "ease_out": 0.5}
    plain = EDGES + [np.float64(v) for v in EDGES] + [None, True, 2, -1, "1"]
    for name in ("t", *FIELDS):
        for value in plain:
            keys = [DriverKey(0.0, 0.0, 0.0), DriverKey(**{**good, name: value})]
            assert outcome(check_keys, keys) == outcome(_check_each_key, keys), (name, value)
    for gap in GAPS:
        keys = [DriverKey(1.0, 0.0, 0.0), DriverKey(1.0 + gap, 10.0, 0.0)]
        assert outcome(check_keys, keys) == outcome(_check_each_key, keys), gap


@pytest.mark.parametrize("field", ["t", "x", "heading_deg", "tan_in", "speed_kmh", "ease_out"])
def test_a_bad_field_is_named(field):
    values = {"t": 1.0, "x": 0.0, "y": 0.0, "heading_deg": 0.0, field: math.nan}
    keys = [DriverKey(0.0, 0.0, 0.0), DriverKey(**values)]
    with pytest.raises(InputError, match=f"track 'car': key 1: {field} must be a finite"):
        check_keys(keys, "'car'")
