"""The world has no cliff: beyond the terrain the ground goes on as a plane at the edge height."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from realtime.app.input import Controls
from realtime.capture.drive import LiveVehicle
from realtime.model.rig import Rig
from realtime.render.camera import follow_view
from realtime.render.offscreen import OffscreenTarget
from realtime.render.renderer import SceneRenderer
from realtime.render.sceneview import vehicle_parts
from realtime.solver.ground import ground_stage
from realtime.solver.rigarrays import RigArrays
from realtime.terrain import HeightField, Terrain
from tests.render_scenes import straight_scene


def tilted(size: float = 24.0) -> Terrain:
    """A 24 m square heightfield rising 0.1 per metre along +y, 3 m up at its centre."""
    g = np.linspace(-size / 2, size / 2, 25)
    gx, gy = np.meshgrid(g, g)
    return Terrain.from_heightfield(HeightField(0.1 * gy + 3.0 + 0.0 * gx, (g[0], g[0]),
                                                (g[1] - g[0],) * 2))


def test_edge_height_is_the_terrain_inside_and_its_edge_outside():
    terrain = tilted()
    x = np.array([0.0, 30.0, -50.0, 5.0, 400.0])
    y = np.array([2.0, 2.0, 50.0, -90.0, 400.0])
    h = terrain.edge_height(x, y)
    expected = 3.0 + 0.1 * np.clip(y, -12.0, 12.0)
    assert np.allclose(h, expected, atol=1e-9)


def test_car_driven_off_the_edge_rolls_on_at_the_edge_height_flagged_and_finite():
    terrain = tilted()
    rig = Rig()
    car = LiveVehicle(rig, (0.0, 0.0, 0.0), terrain)  # facing +y, towards the far edge
    for _ in range(int(6.0 * 120)):  # 6 s flat out: far beyond the edge at y = 12
        car.step(Controls(throttle=1.0), 1 / 120)
        if car.y > 40.0:
            break
    assert car.y > 25.0, "the car did not get off the terrain"
    motion = car.motion()
    for name in ("body", "chassis", "wheels", "contact", "suspension"):
        assert np.all(np.isfinite(getattr(motion, name))), name
    assert motion.off_terrain[0].all(), "wheels beyond the edge must stay flagged"
    # On the plane at the edge height (4.2 m at y = 12), not dropped to the zero plane.
    arrays = RigArrays.from_rigs([rig])
    rear = float(arrays.wheel_radius[0, 2])
    assert np.allclose(motion.contact[0, :, 2], 3.0 + 0.1 * 12.0, atol=1e-6)
    assert motion.chassis[0, 2, 3] == pytest.approx(4.2 + rear, abs=1e-6)
    # The solver's ground stage agrees, frame by frame, across the edge.
    y = np.linspace(0.0, 30.0, 60)[None]
    pose = ground_stage(arrays, np.zeros_like(y), y, np.zeros_like(y), terrain)
    z = pose.position[0, :, 2]
    assert np.all(np.isfinite(z)) and pose.off_terrain[0, -1].all()
    assert np.abs(np.diff(z)).max() < 0.5 * rear
    assert z[-1] == pytest.approx(4.2 + rear, abs=1e-6)


def test_beyond_the_edge_the_camera_still_sees_ground(gl, tmp_path):
    from realtime.model.scene import load_scene

    scene = load_scene(straight_scene(tmp_path / "scene"))
    terrain = tilted()
    renderer = SceneRenderer(gl, shadow_size=512)
    target = OffscreenTarget(gl, 320, 180, samples=0)
    try:
        renderer.set_terrain(terrain)
        renderer.set_vehicles(vehicle_parts(scene.tracks), np.array([[0.9, 0.2, 0.1]]))
        chassis = np.eye(4)
        chassis[:3, 3] = (0.0, 40.0, 4.5)  # 28 m beyond the edge
        view = follow_view(chassis)
        renderer.render(view, target.fbo, (320, 180))
        image, depth = target.read(), target.read_depth()
    finally:
        target.release()
        renderer.release()
    Image.fromarray(image).save(tmp_path / "beyond_edge.png")
    # The lower half is ground (drawn, not the cleared far plane / sky), with its grid.
    lower = depth[90:]
    assert (lower < 1.0).mean() > 0.99, "empty sky under the camera beyond the edge"
    assert image[90:].std() > 3.0, "the ground beyond the edge shows no grid"
