"""EGL renders of known scenes: not blank, deterministic, vehicles where the solver puts them."""

from __future__ import annotations

import numpy as np
import pytest

from realtime.model.scene import load_scene
from realtime.render import renderer as renderer_module
from realtime.render.offscreen import OffscreenTarget
from realtime.render.renderer import PROGRAMS, active_uniforms
from realtime.render.sceneview import SceneView
from realtime.render.shaders import set_uniforms
from realtime.solver.scene import solve_scene
from tests.render_scenes import straight_scene

W, H = 160, 90


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return load_scene(straight_scene(tmp_path_factory.mktemp("straight")))


@pytest.fixture
def view(gl, scene):
    sv = SceneView(gl, scene, solve_scene(scene), shadow_size=512)
    yield sv
    sv.release()


def render(gl, sv: SceneView, frame: int, camera: str = "above", samples: int = 0):
    target = OffscreenTarget(gl, W, H, samples=samples)
    try:
        sv.draw(frame, sv.camera(camera, frame, W / H), target.fbo, (W, H))
        return target.read(), target.read_depth()
    finally:
        target.release()


def vehicle_mask(depth: np.ndarray, ground_depth: np.ndarray) -> np.ndarray:
    """Pixels where something is nearer than the bare ground."""
    return depth < ground_depth - 1e-5


def ground_only(gl, sv: SceneView, frame: int) -> np.ndarray:
    sv.renderer.draw_vehicles = False
    target = OffscreenTarget(gl, W, H, samples=0)
    try:
        sv.renderer.render(sv.camera("above", frame, W / H), target.fbo, (W, H))
        return target.read_depth()
    finally:
        sv.renderer.draw_vehicles = True
        target.release()


def test_render_is_not_blank_and_identical_twice(gl, view):
    a, _ = render(gl, view, 30, samples=4)
    b, _ = render(gl, view, 30, samples=4)
    assert a.shape == (H, W, 3)
    assert a.std() > 8.0, "the image is flat"
    assert len(np.unique(a.reshape(-1, 3), axis=0)) > 50
    assert np.array_equal(a, b), "the same frame rendered twice differs"


def test_vehicle_is_where_the_solver_puts_it(gl, view):
    """With the paths drawn: the one under the car (pulled towards the camera so that the
    ground does not hide it) stays under it."""
    frame = 48
    image, depth = render(gl, view, frame)
    mask = vehicle_mask(depth, ground_only(gl, view, frame))
    assert mask.sum() > 20, "no vehicle in the image"
    motion = view.motions[0]
    body = motion.body[frame]
    centre = body[:3, :3] @ np.array([0.0, motion.wheel_rest[0, 1] / 2, 0.3]) + body[:3, 3]
    (px, py), = view.camera("above", frame, W / H).project(centre[None], W, H)[0]
    x, y = int(px), int(py)
    assert mask[y, x], "the projected body centre is not on the vehicle"
    r, g, b = image[y, x].astype(int)
    assert r > g + 30 and r > b + 30, f"pixel {image[y, x]} is not the vehicle's red"


def test_moving_the_vehicle_moves_it_in_the_image(gl, view):
    cam = view.camera("above", 0, W / H)
    centroids, expected = [], []
    for frame in (24, 72):
        _, depth = render(gl, view, frame)
        mask = vehicle_mask(depth, ground_only(gl, view, frame))
        ys, xs = np.nonzero(mask)
        centroids.append(np.array([xs.mean(), ys.mean()]))
        expected.append(cam.project(view.motions[0].chassis[frame, :3, 3][None], W, H)[0][0])
    moved = centroids[1] - centroids[0]
    predicted = expected[1] - expected[0]
    assert np.linalg.norm(predicted) > 10
    # Same direction and about the same distance as the solver's motion projected.
    cos = moved @ predicted / np.linalg.norm(moved) / np.linalg.norm(predicted)
    assert cos > 0.98
    assert abs(np.linalg.norm(moved) - np.linalg.norm(predicted)) < 0.15 * np.linalg.norm(predicted)


def test_every_program_compiles_and_every_uniform_is_set(gl, view, monkeypatch):
    from realtime.render.quality import FULL, TIERS

    # Watch every uniform the renderer writes (the real writes still happen).
    written: dict[int, set[str]] = {}

    def watched(program, **values):
        written.setdefault(program.glo, set()).update(k for k in values if k in program)
        set_uniforms(program, **values)

    monkeypatch.setattr(renderer_module, "set_uniforms", watched)
    renderer = view.renderer
    for tier in TIERS:  # the tiers between them use every program
        renderer.apply_tier(tier)
        render(gl, view, 10)
    renderer.apply_tier(FULL)
    for name in PROGRAMS:
        program = view.renderer.shaders.get(name)
        used = active_uniforms(program)
        assert used, f"program {name} has no uniforms?"
        missing = used - written.get(program.glo, set())
        assert not missing, f"program {name}: uniforms never set: {sorted(missing)}"


def test_named_cameras_and_unknown_camera(gl, view):
    from realtime.errors import RealtimeError

    for name in ("above", "overview", "top", "follow:car"):
        image, _ = render(gl, view, 20, camera=name)
        assert image.std() > 5.0, name
    with pytest.raises(RealtimeError, match="no camera 'nope'.*overview"):
        view.camera("nope", 0, 1.0)
    with pytest.raises(RealtimeError, match="no vehicle 'bus'"):
        view.camera("follow:bus", 0, 1.0)
