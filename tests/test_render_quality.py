"""The frame-time governor, quality tiers and the scaled 3D view, on real EGL renders."""

from __future__ import annotations

import statistics
import time

import numpy as np
import pytest
from PIL import Image

from realtime.model.scene import load_scene
from realtime.render.governor import FrameGovernor
from realtime.render.offscreen import OffscreenTarget
from realtime.render.quality import FULL, TIERS, ScaledView, is_software, start_tier, tier_named
from realtime.render.sceneview import SceneView
from realtime.solver.scene import solve_scene
from tests.render_scenes import straight_scene

W, H = 320, 180


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return load_scene(straight_scene(tmp_path_factory.mktemp("straight")))


@pytest.fixture
def view(gl, scene):
    sv = SceneView(gl, scene, solve_scene(scene), shadow_size=1024)
    yield sv
    sv.release()


def test_software_rasterisers_are_recognised_and_llvmpipe_starts_in_the_software_tier(gl):
    assert is_software("llvmpipe (LLVM 15.0.6, 256 bits)")
    assert is_software("Google SwiftShader")
    assert not is_software("NVIDIA GeForce RTX 4070/PCIe/SSE2")
    assert not is_software("AMD Radeon RX 7600 (radeonsi, navi33, LLVM 17.0.6)")
    renderer = gl.info["GL_RENDERER"]
    assert "llvmpipe" in renderer, f"the tests run on Mesa llvmpipe, not {renderer!r}"
    assert start_tier(gl).name == "software"


def test_headless_renders_keep_full_quality_and_are_identical_run_to_run(gl, scene):
    images = []
    for _ in range(2):  # two renderers built from scratch
        sv = SceneView(gl, scene, solve_scene(scene))
        assert sv.renderer.terrain_shading == "full" and sv.renderer.detail == 1.0
        assert sv.renderer.shadow_size == FULL.shadow_size
        target = OffscreenTarget(gl, W, H, samples=4)
        sv.draw(40, sv.camera("follow:car", 40, W / H), target.fbo, (W, H))
        images.append(target.read())
        target.release()
        sv.release()
    assert images[0].std() > 8
    assert np.array_equal(images[0], images[1])


def _scaled_frame(gl, sv: SceneView, scaled: ScaledView, out: OffscreenTarget, frame: int,
                  vehicles: bool = True) -> np.ndarray:
    sv.renderer.draw_vehicles = vehicles
    try:
        sv.renderer.upload(sv.frames.pose(frame))
        scaled.draw(sv.camera("follow:car", frame, W / H), out.fbo, (W, H))
        return out.read()
    finally:
        sv.renderer.draw_vehicles = True


@pytest.mark.parametrize("tier", [t.name for t in TIERS])
@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_each_tier_draws_the_scene_and_its_vehicles(gl, view, tier, scale, tmp_path):
    out = OffscreenTarget(gl, W, H, samples=0)
    scaled = ScaledView(gl, view.renderer, tier=tier_named(tier))
    scaled.governor.scale = scale
    try:
        image = _scaled_frame(gl, view, scaled, out, 40)
        ground = _scaled_frame(gl, view, scaled, out, 40, vehicles=False)
        assert scaled.describe().endswith(tier)
    finally:
        scaled.release()
        out.release()
        view.renderer.apply_tier(FULL)
    Image.fromarray(image).save(tmp_path / f"tier_{tier}_{scale}.png")
    assert image.shape == (H, W, 3) and image.std() > 8, "blank frame"
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 40
    # The car (chased from behind, in the middle of the view) changes the picture there.
    changed = np.abs(image.astype(int) - ground.astype(int)).sum(axis=2) > 30
    assert changed.mean() > 0.01, "no vehicle in the frame"
    ys, xs = np.nonzero(changed)
    assert abs(xs.mean() - W / 2) < W * 0.15 and abs(ys.mean() - H / 2) < H * 0.3


def test_injected_slow_frames_lower_the_resolution_until_the_target_holds(gl, view):
    """A frame whose cost grows with its pixels (a slow GPU: an injected delay per pixel)
    drives the internal resolution down until frames are under the target again; once the
    delay goes, the resolution climbs back to the window's."""
    out = OffscreenTarget(gl, W, H, samples=0)
    scaled = ScaledView(gl, view.renderer, target_fps=10.0, tier=tier_named("software"))
    scaled.governor.scale = 1.0
    governor = scaled.governor
    delay_full = 0.16  # s at full resolution: over half as much again as the 100 ms target
    cam = view.camera("follow:car", 30, W / H)
    view.renderer.upload(view.frames.pose(30))

    def frame(delay_per_pixel: float) -> float:
        start = time.perf_counter()
        scaled.draw(cam, out.fbo, (W, H))
        gl.finish()
        w, h = governor.size((W, H))
        time.sleep(delay_per_pixel * w * h)
        ms = (time.perf_counter() - start) * 1000.0
        scaled.frame(ms)
        return ms

    try:
        slow = [frame(delay_full / (W * H)) for _ in range(60)]
        assert governor.scale < 0.8, governor.describe((W, H))
        assert governor.scale >= 0.5
        assert statistics.median(slow[-12:]) < governor.target_ms, slow[-12:]
        low = governor.scale
        for _ in range(40):
            frame(0.0)
        assert governor.scale > low and governor.scale == 1.0, governor.describe((W, H))
    finally:
        scaled.release()
        out.release()
        view.renderer.apply_tier(FULL)


def test_governor_drops_a_tier_at_the_lowest_scale_and_climbs_back_when_fast():
    governor = FrameGovernor(tier_named("full"), target_fps=30.0, scale=0.5)
    for _ in range(12):
        governor.frame(80.0)
    assert governor.tier.name != "full" and governor.scale == 0.5
    dropped = governor.tier_index
    for _ in range(400):
        governor.frame(5.0)
    assert governor.scale == 1.0 and governor.tier_index < dropped
