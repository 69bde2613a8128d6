"""Motion: the solver's per-frame result for one vehicle, plus its diagnostics.

Frames are ``t = frame / fps``. World frame is Z up; the vehicle frame is +Y forward,
+X right, +Z up with its origin at the rear-axle centre at wheel-centre height.
Wheel order is FL, FR, RL, RR.

Transforms are 4x4 world matrices (column vectors, ``p_world = M @ p_local``):

- ``chassis``: the vehicle on the ground (zero rig + ground stage), no secondary motion.
- ``body``: ``chassis`` with secondary pitch/roll/yaw about the body centre; the car
  body's mesh follows this.
- ``wheels``: each wheel's hub frame: origin at the wheel centre, +X along its axle to the
  vehicle's right, steered about the chassis up axis, then spun. The spin is a right-handed
  rotation of ``-wheel_spin`` about +X, so ``wheel_spin`` grows as the wheel rolls forward.
  Wheels hang off ``chassis``, not ``body``: the body rolls over its wheels.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

LIMIT_NAMES = ("speed", "steer", "steer_rate", "accel", "brake")
LIMIT_SPEED, LIMIT_STEER, LIMIT_STEER_RATE, LIMIT_ACCEL, LIMIT_BRAKE = (1, 2, 4, 8, 16)


@dataclass(frozen=True)
class KeyReport:
    """How the feasible (zero rig) motion met one driver key.

    ``lateness``: seconds after the key's time at which the vehicle reached the key's
    place along the path (0 when on time; ``inf`` if it never got there in the take).
    ``miss``: distance (m) from the key's position when it got there.
    """

    index: int
    t: float
    lateness: float
    miss: float


@dataclass(frozen=True)
class Motion:
    """Per-frame arrays for one vehicle; F frames."""

    name: str
    fps: float
    time: np.ndarray  # (F,)
    chassis: np.ndarray  # (F, 4, 4)
    body: np.ndarray  # (F, 4, 4)
    wheels: np.ndarray  # (F, 4, 4, 4)
    heading: np.ndarray  # (F,) zero-rig heading (rad)
    speed: np.ndarray  # (F,) m/s along the heading, negative in reverse
    accel: np.ndarray  # (F,) longitudinal acceleration along the heading (m/s^2)
    curvature: np.ndarray  # (F,) signed path curvature of the zero rig (1/m), > 0 turning left
    steer: np.ndarray  # (F,) bicycle steering angle (rad), > 0 left
    wheel_steer: np.ndarray  # (F, 4) per-wheel steer (rad); rear wheels 0
    wheel_spin: np.ndarray  # (F, 4) accumulated rolling angle (rad)
    suspension: np.ndarray  # (F, 4) wheel offset from rest along the chassis up axis (m)
    secondary: np.ndarray  # (F, 3) pitch, roll, yaw of the body on the chassis (rad)
    intent_xy: np.ndarray  # (F, 2) the Bezier rig: where the keys ask the vehicle to be
    intent_heading: np.ndarray  # (F,)
    zero_xy: np.ndarray  # (F, 2) the zero rig: where a real vehicle can be
    limit_flags: np.ndarray  # (F,) bit set of LIMIT_* active on that frame
    contact: np.ndarray  # (F, 4, 3) ground contact points
    off_terrain: np.ndarray  # (F, 4) bool: wheel found no terrain under it
    wheel_rest: np.ndarray  # (4, 3) wheel centres in the vehicle frame at rest
    key_report: list[KeyReport] = field(default_factory=list)
    # An editor's re-solve in progress: from this frame on the ground stage's answer is
    # provisional (an earlier solve's), to be finished by the next re-solve; None: final.
    ground_pending: int | None = None

    @property
    def frame_count(self) -> int:
        return len(self.time)

    @property
    def position(self) -> np.ndarray:
        """(F, 3) vehicle origin (rear-axle centre) in world space."""
        return self.chassis[:, :3, 3]

    @property
    def distance(self) -> float:
        """Distance driven by the rear-axle centre on the zero plane (m)."""
        return float(np.sum(np.linalg.norm(np.diff(self.zero_xy, axis=0), axis=1)))

    def limit_frames(self) -> dict[str, int]:
        """How many frames each limit was active."""
        return {
            name: int(np.count_nonzero(self.limit_flags & (1 << bit)))
            for bit, name in enumerate(LIMIT_NAMES)
        }

    def limit_labels(self) -> list[str]:
        """Per frame, the active limit names joined with ``;`` (empty when none)."""
        return [
            ";".join(n for bit, n in enumerate(LIMIT_NAMES) if flags & (1 << bit))
            for flags in self.limit_flags.tolist()
        ]
