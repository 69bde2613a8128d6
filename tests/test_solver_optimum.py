"""The reference optimum: a feasible motion under the same limits, closer to the intent."""

from __future__ import annotations

import numpy as np
import pytest

from realtime.bench.limits_cases import deviation, scenario
from realtime.model.rig import Limits
from realtime.model.take import DriverKey as K
from realtime.solver import solve
from realtime.solver.optimum import optimum


@pytest.mark.parametrize("name", ["hairpin", "chicane", "short_stop", "u_turn_one_key",
                                  "slalom", "parking"])
def test_the_optimum_obeys_the_limits_and_improves_on_its_start(name):
    s = scenario(name)
    m = solve(s.rig, s.keys)
    o = optimum(s.rig, s.keys, m, max_iterations=300)
    dt = 1.0 / m.fps
    rig = s.rig
    tol = 1e-7  # (SLSQP stopped at its iteration cap: feasible within its tolerance)
    assert np.abs(o.steer).max() <= rig.max_steer + tol
    assert np.abs(np.diff(o.steer)).max() <= rig.max_steer_rate * dt + tol
    assert np.abs(o.speed).max() <= rig.max_speed + tol
    change = np.diff(np.abs(o.speed))
    assert change.max() <= rig.max_accel * dt + tol
    assert change.min() >= -rig.max_brake * dt - tol
    # It rolls without slip: every step goes along the mean heading.
    step = np.diff(o.xy, axis=0)
    mid = 0.5 * (o.heading[1:] + o.heading[:-1])
    cross = -np.sin(mid) * step[:, 1] - np.cos(mid) * step[:, 0]
    assert np.abs(cross).max() < 1e-9
    # It starts from the real-time motion (at its control knots), never ends worse, and
    # lands on the last key as the real-time motion must.
    start = optimum(s.rig, s.keys, m, max_iterations=0)
    assert o.cost <= start.cost
    last = s.keys[-1]
    assert np.hypot(o.xy[-1, 0] - last.x, o.xy[-1, 1] - last.y) <= 0.05 + 1e-6
    assert abs(np.angle(np.exp(1j * (o.heading[-1] - last.heading)))) <= np.radians(1.0) + 1e-6
    best = deviation(o.time, o.xy, o.heading, m.intent_xy, m.intent_heading, m.limit_flags,
                     s.keys[-1])
    # and the real-time motion is within the 1.5x of it
    rt = deviation(m.time, m.zero_xy, m.heading, m.intent_xy, m.intent_heading, m.limit_flags,
                   s.keys[-1])
    assert rt.integral <= 1.5 * best.integral


def test_on_feasible_keys_the_optimum_is_the_intent():
    rig = scenario("chicane").rig
    roomy = type(rig)(name="roomy", dimensions=rig.dimensions,
                      limits=Limits(max_steer_deg=40.0, max_steer_rate_deg=400.0))
    keys = (K(0.0, 0.0, 0.0, 0.0, speed_kmh=30), K(3.0, 0.0, 25.0, 0.0),
            K(6.0, -8.0, 45.0, 40.0))
    m = solve(roomy, keys)
    assert m.limit_flags.max() == 0
    o = optimum(roomy, keys, m, max_iterations=40)
    assert np.linalg.norm(o.xy - m.intent_xy, axis=1).max() < 0.05
