"""The shipped scenes through the real solver: wheels on the ground, nothing NaN."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import realtime
from realtime.model.transforms import body_angles
from realtime.solver.rigarrays import RigArrays
from realtime.terrain.clearance import wheel_clearance

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("name", ["rough", "default"])
def test_scene_wheels_touch_and_never_sink(name):
    scene = realtime.load_scene(ROOT / "scenes" / name)
    motions = realtime.solve_many(scene.rigs, scene.keys, terrain=scene.terrain, fps=scene.fps)
    arrays = RigArrays.from_rigs(scene.rigs)
    centre = np.stack([m.wheels[:, :, :3, 3] for m in motions])  # (V, F, 4, 3)
    psi = np.stack([m.heading for m in motions])
    # each wheel's own rolling direction seen from above: square to its (steered) axle
    axle = np.stack([m.wheels[:, :, :2, 0] for m in motions])
    rolling = np.stack([-axle[..., 1], axle[..., 0]], axis=-1)
    forward = rolling / np.linalg.norm(rolling, axis=-1, keepdims=True)
    sink, gap = wheel_clearance(scene.terrain, centre, forward, arrays.wheel_radius[:, None],
                                arrays.wheel_width[:, None] / 2, along=101, across=7)
    suspension = np.stack([m.suspension for m in motions])
    free = np.abs(suspension) < arrays.suspension_travel[:, None, None] - 1e-6
    assert not any(m.off_terrain.any() for m in motions)
    assert all(np.all(np.isfinite(m.wheels)) and np.all(np.isfinite(m.body)) for m in motions)
    assert sink.max() <= 0.005
    assert gap[free].max() <= 0.01
    # Headings seen from above are the zero rig's, whatever the terrain does.
    chassis_heading = np.stack([body_angles(m.chassis[:, :3, :3])[0] for m in motions])
    assert np.abs(np.angle(np.exp(1j * (chassis_heading - psi)))).max() < np.radians(0.01)
    if name == "rough":  # the course really tests something: steep, and the springs work
        pitch = np.stack([body_angles(m.chassis[:, :3, :3])[1] for m in motions])
        roll = np.stack([body_angles(m.chassis[:, :3, :3])[2] for m in motions])
        assert np.degrees(np.abs(pitch)).max() > 15 and np.degrees(np.abs(roll)).max() > 15
        assert np.abs(suspension).max() > 0.02
