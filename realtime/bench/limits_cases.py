"""The battery of keys the limits cannot follow, and how far a motion strays from them.

Each :class:`Scenario` is a rig and keys that ask for more than the rig can do (the
issue's list: a hairpin tighter than the turning circle, a chicane and a slalom faster
than the steering rate allows, a stop closer than the braking distance, a three-point
turn keyed as a single key, parking into a bay). :func:`deviation` measures a zero-plane
trajectory against the intent at matched time. Used by ``run.py bench limits``, by the
tests and by the reference optimum (:mod:`realtime.solver.optimum`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from realtime.model.rig import Dimensions, Limits, Rig
from realtime.model.take import DriverKey as K

REJOIN_DISTANCE = 0.01  # m
REJOIN_HEADING = math.radians(0.5)

VAN = Rig(
    name="van",
    dimensions=Dimensions(wheelbase=3.4, track_front=1.7, track_rear=1.7,
                          wheel_radius_front=0.36, wheel_radius_rear=0.36),
    limits=Limits(max_speed_kmh=140, turning_circle=12.5, max_steer_rate_deg=40,
                  max_accel=2.5, max_brake=7.0),
)
SEDAN = Rig(
    name="sedan",
    dimensions=Dimensions(wheelbase=2.8, track_front=1.58, track_rear=1.58),
    limits=Limits(max_speed_kmh=200, turning_circle=11.2, max_steer_rate_deg=45,
                  max_accel=4.5, max_brake=9.0),
)
CITY = Rig(
    name="city",
    dimensions=Dimensions(wheelbase=2.4, track_front=1.45, track_rear=1.45,
                          wheel_radius_front=0.29, wheel_radius_rear=0.29),
    limits=Limits(max_speed_kmh=150, turning_circle=10.0, max_steer_rate_deg=40,
                  max_accel=3.0, max_brake=8.0),
)


@dataclass(frozen=True)
class Scenario:
    name: str
    rig: Rig
    keys: tuple[K, ...]
    has_room: bool = True  # the keys leave room to land on the last key


SCENARIOS = (
    Scenario("hairpin", VAN, (  # the van: a hairpin, then 30 m of straight to a stop
        K(0.0, 0.0, -30.0, 0.0, speed_kmh=40),
        K(2.7, 0.0, 0.0, 0.0),
        K(4.7, -7.0, 0.0, 180.0),
        K(9.0, -7.0, -30.0, 180.0),
    )),
    Scenario("chicane", SEDAN, (  # 3.5 m left and back within 24 m at 60 km/h
        K(0.0, 0.0, -40.0, 0.0, speed_kmh=60),
        K(2.4, 0.0, 0.0, 0.0, speed_kmh=60),
        K(3.1, -3.5, 12.0, 0.0, speed_kmh=60),
        K(3.8, 0.0, 24.0, 0.0, speed_kmh=60),
        K(8.0, 0.0, 60.0, 0.0),
    )),
    Scenario("short_stop", SEDAN, (  # 60 km/h, then a stop 12 m on (braking needs 15.4 m)
        K(0.0, 0.0, -40.0, 0.0, speed_kmh=60),
        K(2.4, 0.0, 0.0, 0.0, speed_kmh=60),
        K(3.4, 0.0, 12.0, 0.0),
    )),
    Scenario("u_turn_one_key", CITY, (  # a three-point turn keyed as one key: turn on the spot
        K(0.0, 0.0, -20.0, 0.0, speed_kmh=20),
        K(3.6, 0.0, 0.0, 0.0, speed_kmh=10),
        K(7.0, -2.0, 0.0, 180.0),
        K(12.0, -2.0, -25.0, 180.0),
    )),
    Scenario("slalom", SEDAN, (  # cones 12 m apart, 1.5 m each side, at 50 km/h
        K(0.0, 0.0, -30.0, 0.0, speed_kmh=50),
        *(K(2.16 + 0.864 * i, 1.5 * (-1) ** i, 12.0 * i, 0.0, speed_kmh=50) for i in range(6)),
        K(10.0, 0.0, 110.0, 0.0),
    )),
    Scenario("parking", CITY, (  # past the bay, stop, reverse into it tighter than the lock
        K(0.0, -20.0, 0.0, -90.0, speed_kmh=15),
        K(3.5, -3.0, 0.0, -90.0),
        K(7.0, -7.5, -4.0, 0.0, reverse=True),
        K(8.5, -7.5, -6.0, 0.0, reverse=True),
    )),  # 2 m of bay after a turn tighter than the lock: room only if it turns in early
)


def scenario(name: str) -> Scenario:
    for s in SCENARIOS:
        if s.name == name:
            return s
    raise KeyError(f"no limits scenario {name!r}; expected one of "
                   f"{', '.join(s.name for s in SCENARIOS)}")


@dataclass(frozen=True)
class Deviation:
    """How a trajectory strays from the intent (matched time) and lands on the last key."""

    integral: float  # m^2 s: integral of squared position error
    maximum: float  # m
    rejoin: float  # m driven from the last limit bite until it stays within 1 cm, 0.5 deg
    stop_miss: float  # m from the last key once at rest
    stop_heading: float  # deg from the last key's heading once at rest


def deviation(time: np.ndarray, xy: np.ndarray, heading: np.ndarray, intent_xy: np.ndarray,
              intent_heading: np.ndarray, flags: np.ndarray, last_key: K) -> Deviation:
    """Measures of a trajectory (F, 2) against its intent; ``flags`` per frame (F,)."""
    err = np.linalg.norm(xy - intent_xy, axis=1)
    dpsi = np.abs(np.angle(np.exp(1j * (heading - intent_heading))))
    dt = float(time[1] - time[0])
    integral = float(np.sum(err**2) * dt)
    step = np.r_[0.0, np.linalg.norm(np.diff(xy, axis=0), axis=1)]
    driven = np.cumsum(step)
    off = (err > REJOIN_DISTANCE) | (dpsi > REJOIN_HEADING)
    bites = np.flatnonzero(flags)
    last_bite = int(bites[-1]) if len(bites) else 0
    offs = np.flatnonzero(off)
    if not len(offs):
        rejoin = 0.0
    elif offs[-1] == len(err) - 1:
        rejoin = math.inf
    else:
        rejoin = float(max(driven[offs[-1] + 1] - driven[last_bite], 0.0))
    end = xy[-1]
    stop_miss = float(math.hypot(end[0] - last_key.x, end[1] - last_key.y))
    stop_heading = float(np.degrees(abs(np.angle(np.exp(1j * (heading[-1] - last_key.heading))))))
    return Deviation(integral, float(err.max()), rejoin, stop_miss, stop_heading)
