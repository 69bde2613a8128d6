"""Shared takes and rigs for the solver tests."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import replace

import numpy as np

from realtime.model.rig import Dimensions, Limits, Rig, Secondary
from realtime.model.take import DriverKey as K

FREE = Rig(name="free", limits=Limits(max_steer_deg=89.0))  # no limit binds
ROOMY = Rig(  # real limits, generous enough for GENTLE
    name="roomy",
    limits=Limits(max_speed_kmh=150, turning_circle=10.0, max_steer_rate_deg=200,
                  max_accel=6.0, max_brake=9.0),
)
SEDAN = Rig(
    name="sedan",
    dimensions=Dimensions(wheelbase=2.9, track_front=1.6, track_rear=1.6),
    limits=Limits(max_speed_kmh=200, turning_circle=11.5, max_steer_rate_deg=60,
                  max_accel=5.0, max_brake=9.0, ackermann=1.0),
)

CITY = Rig(
    name="city",
    dimensions=Dimensions(wheelbase=2.3, track_front=1.41, track_rear=1.41,
                          wheel_radius_front=0.29, wheel_radius_rear=0.29),
    limits=Limits(max_speed_kmh=160, turning_circle=9.3, max_steer_rate_deg=60,
                  max_accel=3.0, max_brake=8.0),
)

GENTLE = (  # a drive no sensible limit stops
    K(0.0, 0.0, 0.0, 0.0, speed_kmh=25),
    K(4.0, 0.0, 30.0, 0.0),
    K(8.0, -20.0, 60.0, 60.0),
    K(12.0, -50.0, 70.0, 90.0, speed_kmh=25),
    K(18.0, -80.0, 70.0, 90.0),
)

HAIRPIN = (  # a left hairpin far tighter than SEDAN can steer, then a long straight
    K(0.0, 0.0, -50.0, 0.0, speed_kmh=40),
    K(4.0, 0.0, 0.0, 0.0),
    K(6.5, -7.0, 0.0, 180.0),
    K(10.0, -7.0, -40.0, 180.0),
    K(16.0, -7.0, -120.0, 180.0, speed_kmh=45),
)

THREE_POINT = (
    K(0.0, 0.0, -10.0, 0.0, speed_kmh=15),
    K(3.0, 0.0, 4.0, 0.0),
    K(6.0, -4.2, 8.6, 85.0),
    K(9.5, 0.5, 11.6, 160.0, reverse=True),
    K(13.5, 0.2, 4.0, 180.0),
)

LEFT_CIRCLE = tuple(  # constant-speed left circle of radius 20 m about (-20, 0)
    K(i * 2.0, -20.0 + 20.0 * math.cos(i * 0.5), 20.0 * math.sin(i * 0.5),
      math.degrees(i * 0.5), speed_kmh=18.0)
    for i in range(9)
)


def with_secondary(rig: Rig, **changes) -> Rig:
    return replace(rig, secondary=replace(rig.secondary or Secondary(), **changes))


def assert_same_motions(got, want) -> None:
    """Every field of every motion equal, arrays bit for bit."""
    assert len(got) == len(want)
    for a, b in zip(got, want, strict=True):
        for f in dataclasses.fields(a):
            x, y = getattr(a, f.name), getattr(b, f.name)
            if isinstance(x, np.ndarray):
                assert x.shape == y.shape and np.array_equal(x, y), (a.name, f.name)
            else:
                assert x == y, (a.name, f.name)
