"""The exported node hierarchy of a vehicle, baked from a :class:`Motion`, for every exporter.

Per vehicle (names are paths, ``/`` separating parent and child)::

    <vehicle>                  Motion.chassis (world): the vehicle on the ground
    <vehicle>/body             Motion.body relative to chassis: secondary pitch/roll/yaw
    <vehicle>/wheel_FL         steer pivot: wheel centre (with suspension) and steer about up
    <vehicle>/wheel_FL/spin    spin about the axle (local +X), no translation
    ... wheel_FR, wheel_RL, wheel_RR

The steer pivot's angle comes from the axle direction of ``Motion.wheels`` in the chassis
frame; the spin node takes the rest of the rotation, so ``pivot @ spin`` reproduces the
wheel's transform exactly. Euler angles are XYZ order, ``R = Rz(rz) @ Ry(ry) @ Rx(rx)``
(rotate about X first, then Y, then Z, about fixed parent axes), unwrapped over frames so
animation curves never jump by 360 degrees; the spin angle follows ``Motion.wheel_spin``
so a wheel that turns more than half a turn between frames keeps its true angle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from realtime.model.conventions import WHEEL_NAMES, wrap_angle
from realtime.model.motion import Motion
from realtime.model.transforms import compose, rot_x, rot_y, rot_z

# Z-up world (ours) to Y-up (glTF, Nuke, Houdini, Maya): (x, y, z) -> (x, z, -y).
Z_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class NodeTrack:
    """One exported node: its place in the hierarchy and its per-frame local transform.

    ``local`` is ``(F, 4, 4)`` relative to the parent (the world for a vehicle root).
    ``spin`` is the wheel's accumulated spin (F,) for spin nodes, used to unwrap angles.
    ``part`` is ``"root"``, ``"body"``, ``"pivot"`` or ``"spin"``; ``wheel`` the wheel index.
    """

    name: str
    parent: str | None
    part: str
    local: np.ndarray
    wheel: int | None = None
    spin: np.ndarray | None = None

    @property
    def leaf(self) -> str:
        """The node's own name without its parents (``body``, ``wheel_FL``, ``spin``)."""
        return self.name.rsplit("/", 1)[-1]

    def converted(self, up: str) -> np.ndarray:
        """``local`` in a ``"z"`` (as solved) or ``"y"`` up world; (F, 4, 4)."""
        return self.local if up == "z" else to_y_up(self.local)

    def translation(self, up: str = "z") -> np.ndarray:
        """(F, 3) local translation."""
        return _snap(self.converted(up)[:, :3, 3].copy())

    def euler_deg(self, up: str = "z") -> np.ndarray:
        """(F, 3) continuous XYZ Euler angles in degrees (see the module docstring)."""
        hint = None if self.spin is None else -self.spin
        return _snap(np.degrees(euler_xyz(self.converted(up)[:, :3, :3], x_hint=hint)))

    def quaternion(self, up: str = "z") -> np.ndarray:
        """(F, 4) unit quaternions ``(x, y, z, w)``, sign-continuous over frames."""
        return continuous_quaternions(matrix_to_quaternion(self.converted(up)[:, :3, :3]))


def vehicle_nodes(motion: Motion) -> list[NodeTrack]:
    """The node hierarchy of one vehicle, parents before children."""
    root = motion.name
    chassis_inv = invert_rigid(motion.chassis)
    body = chassis_inv @ motion.body
    wheels = chassis_inv[:, None] @ motion.wheels  # (F, 4, 4, 4) in the chassis frame
    nodes = [
        NodeTrack(root, None, "root", motion.chassis.copy()),
        NodeTrack(f"{root}/body", root, "body", body),
    ]
    for w, label in enumerate(WHEEL_NAMES[: wheels.shape[1]]):
        local = wheels[:, w]
        axle = local[:, :3, 0]
        steer = np.arctan2(axle[:, 1], axle[:, 0])
        pivot = compose(rot_z(steer), local[:, :3, 3])
        spin = invert_rigid(pivot) @ local
        spin[:, :3, 3] = 0.0  # exactly zero: the spin node turns about its own centre
        name = f"{root}/wheel_{label}"
        nodes.append(NodeTrack(name, root, "pivot", pivot, wheel=w))
        nodes.append(
            NodeTrack(f"{name}/spin", name, "spin", spin, wheel=w,
                      spin=np.asarray(motion.wheel_spin[:, w], dtype=float))
        )
    return nodes


def is_constant(values: np.ndarray, eps: float = 1e-9) -> bool:
    """Whether per-frame values (F, ...) never change (so need no animation curve)."""
    return bool(len(values) > 1 and np.ptp(values, axis=0).max() <= eps)


def world_transforms(nodes: list[NodeTrack]) -> dict[str, np.ndarray]:
    """(F, 4, 4) world transform per node name, composed down the hierarchy."""
    world: dict[str, np.ndarray] = {}
    for node in nodes:
        world[node.name] = node.local if node.parent is None else world[node.parent] @ node.local
    return world


def invert_rigid(m: np.ndarray) -> np.ndarray:
    """Inverse of rigid 4x4 transforms (..., 4, 4) without a general matrix inverse."""
    r_t = np.swapaxes(m[..., :3, :3], -1, -2)
    out = np.zeros_like(m)
    out[..., :3, :3] = r_t
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", r_t, m[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def to_y_up(m: np.ndarray) -> np.ndarray:
    """Transforms (..., 4, 4) re-expressed in the Y-up world: ``C @ M @ C.T``."""
    c = np.eye(4)
    c[:3, :3] = Z_TO_Y_UP
    return c @ m @ c.T


def points_to_y_up(points: np.ndarray) -> np.ndarray:
    """Points or directions (N, 3) from Z-up to Y-up."""
    return np.asarray(points, dtype=float) @ Z_TO_Y_UP.T


def euler_xyz(r: np.ndarray, x_hint: np.ndarray | None = None) -> np.ndarray:
    """XYZ Euler angles (F, 3) in radians of rotations (F, 3, 3), ``R = Rz Ry Rx``.

    Each angle is unwrapped over frames. ``x_hint`` (F,), when given, chooses the
    360-degree branch of the X angle nearest to it (for spins faster than half a turn
    per frame).
    """
    ry = np.arcsin(np.clip(-r[:, 2, 0], -1.0, 1.0))
    rx = np.arctan2(r[:, 2, 1], r[:, 2, 2])
    rz = np.arctan2(r[:, 1, 0], r[:, 0, 0])
    if x_hint is not None:
        rx = x_hint + wrap_angle(rx - x_hint)
    else:
        rx = np.unwrap(rx)
    return np.stack([rx, np.unwrap(ry), np.unwrap(rz)], axis=-1)


def euler_xyz_matrix(angles: np.ndarray) -> np.ndarray:
    """Rotations (F, 3, 3) from XYZ Euler angles (F, 3) in radians: ``Rz Ry Rx``."""
    return rot_z(angles[:, 2]) @ rot_y(angles[:, 1]) @ rot_x(angles[:, 0])


def matrix_to_quaternion(r: np.ndarray) -> np.ndarray:
    """Unit quaternions (F, 4) as ``(x, y, z, w)`` of rotations (F, 3, 3).

    Shepperd's method: picks the largest of w, x, y, z per frame so no branch divides by
    a small number.
    """
    m = np.asarray(r, dtype=float)
    trace = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    diag = np.stack([m[:, 0, 0], m[:, 1, 1], m[:, 2, 2], trace], axis=-1)
    pick = np.argmax(diag, axis=-1)
    q = np.empty((len(m), 4))
    for k in range(4):
        sel = pick == k
        if not np.any(sel):
            continue
        s = m[sel]
        if k == 3:
            w = np.sqrt(1.0 + trace[sel]) * 0.5
            f = 0.25 / w
            q[sel] = np.stack(
                [(s[:, 2, 1] - s[:, 1, 2]) * f, (s[:, 0, 2] - s[:, 2, 0]) * f,
                 (s[:, 1, 0] - s[:, 0, 1]) * f, w], axis=-1)
            continue
        i, j, n = k, (k + 1) % 3, (k + 2) % 3
        v = np.sqrt(np.maximum(1.0 + s[:, i, i] - s[:, j, j] - s[:, n, n], 0.0)) * 0.5
        f = 0.25 / v
        out = np.empty((int(sel.sum()), 4))
        out[:, i] = v
        out[:, j] = (s[:, j, i] + s[:, i, j]) * f
        out[:, n] = (s[:, n, i] + s[:, i, n]) * f
        out[:, 3] = (s[:, n, j] - s[:, j, n]) * f
        q[sel] = out
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotations (F, 3, 3) of quaternions (F, 4) ``(x, y, z, w)`` (normalised first)."""
    q = np.asarray(q, dtype=float)
    x, y, z, w = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def continuous_quaternions(q: np.ndarray) -> np.ndarray:
    """Flip signs so consecutive quaternions lie in one hemisphere (short-way slerp)."""
    q = q.copy()
    if len(q) < 2:
        return q
    dots = np.einsum("ij,ij->i", q[1:], q[:-1])
    flips = np.concatenate([[False], dots < 0.0])
    sign = np.where(np.logical_xor.accumulate(flips), -1.0, 1.0)
    return q * sign[:, None]


def _snap(values: np.ndarray, eps: float = 1e-10) -> np.ndarray:
    """Round-off noise (1e-16, -0.0) to exact zeros, so files read cleanly."""
    values[np.abs(values) < eps] = 0.0
    return values
