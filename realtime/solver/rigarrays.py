"""Rigs as struct-of-arrays, so solver stages work on all vehicles at once."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from realtime.model.rig import Rig

FRONT = np.array([True, True, False, False])
# +1 for a wheel on the vehicle's right (+X), -1 on the left.
SIDE = np.array([-1.0, 1.0, -1.0, 1.0])


@dataclass(frozen=True)
class RigArrays:
    """Per-vehicle rig quantities, leading axis V (vehicles), SI units and radians."""

    wheelbase: np.ndarray  # (V,)
    track: np.ndarray  # (V, 4) axle width at each wheel's axle
    wheel_radius: np.ndarray  # (V, 4)
    wheel_width: np.ndarray  # (V, 4)
    wheel_rest: np.ndarray  # (V, 4, 3) wheel centres in the vehicle frame at rest
    ride_height: np.ndarray  # (V,)
    suspension_travel: np.ndarray  # (V,)
    max_speed: np.ndarray  # (V,) inf = none
    max_steer: np.ndarray  # (V,)
    max_steer_rate: np.ndarray  # (V,)
    max_accel: np.ndarray  # (V,)
    max_brake: np.ndarray  # (V,)
    ackermann: np.ndarray  # (V,)

    @property
    def count(self) -> int:
        return len(self.wheelbase)

    @staticmethod
    def from_rigs(rigs: list[Rig]) -> RigArrays:
        dims = [r.dimensions for r in rigs]
        wb = np.array([d.wheelbase for d in dims])
        track = np.array([[d.track_front] * 2 + [d.track_rear] * 2 for d in dims])
        radius = np.array([[d.wheel_radius_front] * 2 + [d.wheel_radius_rear] * 2 for d in dims])
        width = np.array([[d.wheel_width_front] * 2 + [d.wheel_width_rear] * 2 for d in dims])
        rest = np.zeros((len(rigs), 4, 3))
        rest[:, :, 0] = SIDE * track / 2
        rest[:, :, 1] = np.where(FRONT, wb[:, None], 0.0)
        # Vehicle origin is at rear wheel-centre height; front centres sit higher or lower
        # by the radius difference, so the body is level on flat ground.
        rest[:, :, 2] = radius - radius[:, 2:3]
        return RigArrays(
            wheelbase=wb,
            track=track,
            wheel_radius=radius,
            wheel_width=width,
            wheel_rest=rest,
            ride_height=np.array([d.ride_height for d in dims]),
            suspension_travel=np.array([d.suspension_travel for d in dims]),
            max_speed=np.array([r.max_speed for r in rigs]),
            max_steer=np.array([r.max_steer for r in rigs]),
            max_steer_rate=np.array([r.max_steer_rate for r in rigs]),
            max_accel=np.array([r.max_accel for r in rigs]),
            max_brake=np.array([r.max_brake for r in rigs]),
            ackermann=np.array([r.limits.ackermann for r in rigs]),
        )
