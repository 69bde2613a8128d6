"""The helpers every layer shares, each in one copy: angle wrap, units, the --frames grammar."""

from __future__ import annotations

import math

import numpy as np
import pytest

from realtime.errors import RealtimeError
from realtime.export.bake import bake_scene
from realtime.model.conventions import KMH, wrap_angle
from realtime.model.frame_range import parse_frame_range
from realtime.model.scene import load_scene
from realtime.solver.angles import wrap_angle as wrap_angle_kernel
from tests.render_scenes import straight_scene


def test_wrap_angle_at_and_past_half_a_turn():
    # Both ends of a half turn land on -pi, for floats, arrays and the compiled kernel alike.
    for wrap in (wrap_angle, wrap_angle_kernel):
        assert wrap(math.pi) == -math.pi
        assert wrap(-math.pi) == -math.pi
        assert wrap(3 * math.pi) == pytest.approx(-math.pi)
        assert wrap(0.0) == 0.0
        assert wrap(math.pi - 1e-9) == pytest.approx(math.pi - 1e-9)
    a = np.array([math.pi, -math.pi, 0.5, -7.0, 7.0, 100.0])
    wrapped = wrap_angle(a)
    assert np.all((wrapped >= -math.pi) & (wrapped < math.pi))
    assert np.allclose(np.cos(wrapped), np.cos(a)) and np.allclose(np.sin(wrapped), np.sin(a))
    assert np.array_equal(wrapped, [wrap_angle_kernel(float(x)) for x in a])


def test_compiled_wrap_is_the_wrap_bit_for_bit():
    # The kernels' copy takes a shortcut within half a turn; it must give the same bits.
    rng = np.random.default_rng(5)
    edges = [math.pi, -math.pi, np.nextafter(math.pi, 0), np.nextafter(-math.pi, 0),
             np.nextafter(-math.pi, -4), np.nextafter(math.pi, 4), 0.0, -0.0, 1e-300,
             2 * math.pi, -2 * math.pi, 1e300, -1e300, math.inf, -math.inf, math.nan]
    for x in [*edges, *rng.normal(0.0, 2.0, 2000), *rng.uniform(-1e4, 1e4, 200)]:
        want, got = wrap_angle(float(x)), wrap_angle_kernel(float(x))
        assert want == got and math.copysign(1, want) == math.copysign(1, got) or (
            math.isnan(want) and math.isnan(got)), x


def test_kmh_is_metres_per_second():
    assert 36.0 * KMH == pytest.approx(10.0)


@pytest.mark.parametrize(("text", "frames"), [
    (None, range(0, 97)), ("7", range(7, 8)), ("2-5", range(2, 6)), (" 2 - 5 ", range(2, 6)),
    ("0-96", range(0, 97)),
])
def test_frame_range_grammar(text, frames):
    assert parse_frame_range(text, 97) == frames


@pytest.mark.parametrize(("text", "message"), [
    ("2:5", "expected A-B"),  # the export's old second grammar
    ("-3", "expected A-B"),
    ("-1-3", "expected A-B"),
    ("a-b", "expected A-B"),
    ("", "expected A-B"),
    ("5-2", "first frame 5 is after the last 2"),
    ("0-97", "outside the take's frames 0-96"),
])
def test_frame_range_rejects_with_one_message(text, message):
    with pytest.raises(RealtimeError, match=message):
        parse_frame_range(text, 97)


def test_render_and_export_read_frames_alike(tmp_path):
    from realtime.commands.render import render_scene

    folder = straight_scene(tmp_path / "scene")
    for bad in ("2:5", "5-2"):
        with pytest.raises(RealtimeError) as rendered:
            render_scene(folder, bad, tmp_path / "frames")
        with pytest.raises(RealtimeError) as exported:
            bake_scene(load_scene(folder), bad)
        assert str(rendered.value) == str(exported.value)
