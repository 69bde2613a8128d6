"""Batched rotation and transform matrices (NumPy, any leading shape)."""

from __future__ import annotations

import numpy as np


def rot_x(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros(a.shape + (3, 3))
    m[..., 0, 0] = 1.0
    m[..., 1, 1], m[..., 1, 2] = c, -s
    m[..., 2, 1], m[..., 2, 2] = s, c
    return m


def rot_y(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros(a.shape + (3, 3))
    m[..., 1, 1] = 1.0
    m[..., 0, 0], m[..., 0, 2] = c, s
    m[..., 2, 0], m[..., 2, 2] = -s, c
    return m


def rot_z(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros(a.shape + (3, 3))
    m[..., 2, 2] = 1.0
    m[..., 0, 0], m[..., 0, 1] = c, -s
    m[..., 1, 0], m[..., 1, 1] = s, c
    return m


def compose(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """4x4 transforms from (..., 3, 3) rotations and (..., 3) translations."""
    shape = rotation.shape[:-2]
    m = np.zeros(shape + (4, 4))
    m[..., :3, :3] = rotation
    m[..., :3, 3] = translation
    m[..., 3, 3] = 1.0
    return m


def body_angles(rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Heading, pitch, roll (rad) of ``R = Rz(heading) Rx(pitch) Ry(roll)``.

    Pitch > 0 is nose up, roll > 0 is right side down, heading 0 faces +Y.
    """
    fwd = rotation[..., :, 1]
    heading = np.arctan2(-fwd[..., 0], fwd[..., 1])
    pitch = np.arcsin(np.clip(fwd[..., 2], -1.0, 1.0))
    roll = np.arctan2(-rotation[..., 2, 0], rotation[..., 2, 2])
    return heading, pitch, roll
