"""What makes the window's frames cheap keeps the picture: the live trail kept in two
layers that meet, a one-polyline layer blended once, and rows under an opaque panel left
undrawn (only cleared) without changing the rows that show."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from realtime.app.input import Controls
from realtime.app.trail import LIFT, REBUILD_SAMPLES, STEP, TRAIL_SAMPLES, LiveTrail
from realtime.capture.drive import LiveVehicle
from realtime.model.rig import load_rig
from realtime.model.scene import load_scene
from realtime.render.camera import View
from realtime.render.offscreen import OffscreenTarget
from realtime.render.quality import tier_named
from realtime.render.renderer import SceneRenderer
from realtime.render.sceneview import SceneView
from realtime.solver.scene import solve_scene
from realtime.terrain import HeightField, Terrain
from tests.render_scenes import RIGS, straight_scene

W, H = 320, 180
DT = 1.0 / 120.0


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return load_scene(straight_scene(tmp_path_factory.mktemp("framecost")))


def _hills() -> Terrain:
    xs = np.arange(-150.0, 151.0, 1.0)
    gx, gy = np.meshgrid(xs, xs)
    heights = 0.8 * np.sin(gx / 9.0) * np.cos(gy / 13.0) + 0.02 * gy
    return Terrain.from_heightfield(HeightField(heights, (xs[0], xs[0]), (1.0, 1.0)))


def _vertices(renderer: SceneRenderer, layer: str) -> np.ndarray:
    return renderer.line_layers[layer][0].levels.vertices[:, :3].astype(float)


def _distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    a, b = line[:-1], line[1:]
    ab = b - a
    rel = points[:, None, :] - a[None]
    t = np.clip(np.sum(rel * ab, axis=2) / np.maximum(np.sum(ab * ab, axis=1), 1e-300), 0, 1)
    return np.linalg.norm(rel - t[..., None] * ab, axis=2).min(axis=1)


def test_the_live_trail_follows_the_car_on_the_ground_in_two_layers_that_meet(gl):
    terrain = _hills()
    renderer = SceneRenderer(gl, shadow_size=256)
    trail = LiveTrail(renderer, terrain)
    car = LiveVehicle(load_rig(RIGS / "sedan.rig.toml"), (0.0, -100.0, 0.0), terrain=terrain)
    try:
        for frame in range(30 * 25):  # 25 s at 30 frames a second, 4 steps a frame
            steer = 0.4 * np.sin(frame / 40.0)
            for _ in range(4):
                car.step(Controls(throttle=0.35, steer=steer), DT)
            trail.update(car)
            older, tip = _vertices(renderer, "live"), _vertices(renderer, "live_tip")
            # The trail ends at the car; the newest stretch is never more than a rebuild
            # long (none just after a rebuild that ended on the newest sample).
            end = tip[-1] if len(tip) else older[-1]
            np.testing.assert_allclose(end[:2], (car.x, car.y), atol=1e-4)
            assert len(tip) <= REBUILD_SAMPLES // STEP + 2
            if len(older) and len(tip):  # the two layers meet end to start
                np.testing.assert_allclose(older[-1], tip[0], atol=1e-4)
        every = car.positions()
        line = np.c_[every, terrain.edge_height(every[:, 0], every[:, 1]) + LIFT]
        points = np.concatenate([older, tip])
        # On the path the car drove, at the ground under it, reaching back about 20 s.
        assert _distance_to_polyline(points, line).max() < 0.02
        np.testing.assert_allclose(points[:, 2] - terrain.edge_height(points[:, 0],
                                                                      points[:, 1]),
                                   LIFT, atol=0.02)
        assert len(every) > TRAIL_SAMPLES + REBUILD_SAMPLES
        oldest = line[-1 - TRAIL_SAMPLES - REBUILD_SAMPLES: -TRAIL_SAMPLES + STEP, :2]
        assert np.linalg.norm(oldest - points[0, :2], axis=1).min() < 0.01
        # Back to the start: the trail starts again from there.
        car.reset()
        car.step(Controls(throttle=1.0), DT)
        trail.update(car)
        older, tip = _vertices(renderer, "live"), _vertices(renderer, "live_tip")
        assert len(older) == 0 and np.linalg.norm(tip[0, :2] - (0.0, -100.0)) < 0.01
        trail.clear()
        assert all(len(_vertices(renderer, n)) == 0 for n in ("live", "live_tip"))
    finally:
        renderer.release()


def _draw(gl, sv: SceneView, view: View, hidden_rows: int = 0) -> np.ndarray:
    target = OffscreenTarget(gl, W, H, samples=0)
    try:
        target.fbo.clear(1.0, 0.0, 1.0, 1.0)
        sv.renderer.upload(sv.frames.pose(30))
        sv.renderer.render(view, target.fbo, (W, H), hidden_rows=hidden_rows)
        return target.read()[..., :3].astype(float)  # row 0 is the top of the view
    finally:
        target.release()


def test_a_one_polyline_layer_is_blended_once_along_its_length(gl, scene):
    sv = SceneView(gl, scene, solve_scene(scene), shadow_size=256)
    try:
        renderer = sv.renderer
        renderer.draw_vehicles = False
        for name in renderer.line_layers:
            renderer.set_lines(name, np.zeros((0, 2, 3)), np.zeros((0, 2, 4)))
        view = View((0.0, 12.0, 30.0), (0.0, 12.001, 0.0), fov_deg=50.0)
        bare = _draw(gl, sv, view)
        y = np.linspace(2.0, 22.0, 161)
        xyz = np.c_[0.3 * np.sin(y / 3), y, np.full(len(y), 0.1)]
        renderer.set_polyline("live_tip", xyz, (1.0, 0.0, 1.0, 0.5))
        lit = _draw(gl, sv, view)
        px, py = view.project(xyz[20:-20], W, H)[0].T
        ix, iy = np.floor(px).astype(int), np.floor(py).astype(int)
        alpha = 1.0 - lit[iy, ix, 1] / np.maximum(bare[iy, ix, 1], 1.0)
        assert np.all(np.abs(alpha - 0.5) < 0.04), (alpha.min(), alpha.max())
    finally:
        sv.release()


@pytest.mark.parametrize("tier", ["full", "software"])
def test_rows_under_an_opaque_panel_are_left_undrawn_and_the_rest_is_unchanged(gl, scene,
                                                                               tier):
    sv = SceneView(gl, scene, solve_scene(scene), shadow_size=256)
    try:
        sv.renderer.apply_tier(tier_named(tier))
        view = sv.camera("follow:car", 30, W / H)
        whole = _draw(gl, sv, view)
        triangles = sv.renderer.stats["terrain_triangles"]
        hidden = H // 2
        part = _draw(gl, sv, view, hidden_rows=hidden)
        shown = H - hidden
        assert whole.std() > 8
        assert np.array_equal(part[:shown], whole[:shown]), "the rows that show changed"
        # The hidden rows are only cleared (to the horizon colour): nothing drawn there.
        horizon = np.round(np.array(sv.renderer.look.horizon) * 255.0)
        assert np.all(np.abs(part[shown:] - horizon) <= 1.0)
        assert sv.renderer.stats["terrain_triangles"] <= triangles
    finally:
        sv.release()


def test_the_fast_tiers_ground_beyond_the_edge_has_no_cracks_and_keeps_the_edge_height(gl):
    """The software tier draws the ground beyond the terrain's edge from a simplified
    outline under an exact band: looking across the edge and along it, the picture is the
    one the exact apron gives (a crack would show the sky through the ground)."""
    scene = load_scene(Path(__file__).resolve().parents[1] / "scenes" / "rough")
    sv = SceneView(gl, scene, solve_scene(scene), shadow_size=256)
    renderer = sv.renderer
    target = OffscreenTarget(gl, 480, 270, samples=0)
    try:
        renderer.apply_tier(tier_named("software"))
        x0, y0, x1, y1 = scene.terrain.heightfield.extent
        fast, full = renderer.apron["fast"], renderer.apron["full"]
        # Each band's pieces (culled one by one) follow each other over all its triangles.
        for _, ibo, pieces, _, _ in (fast, full):
            ends = [(first, first + count) for first, count, *_ in pieces]
            assert ends[0][0] == 0 and ends[-1][1] == ibo.size // 4
            assert all(a[1] == b[0] for a, b in zip(ends, ends[1:], strict=False))
        assert len(full[2]) > 4 and len(fast[2]) > len(full[2])  # a near band and the rest
        for eye, look in (((x1 - 8.0, (y0 + y1) / 2 - 3, 2.5), (x1 + 10.0, (y0 + y1) / 2, 0.0)),
                          ((x1 - 3.0, y1 - 3.0, 1.5), (x1 + 30.0, y1 + 20.0, -1.0))):
            z = float(scene.terrain.edge_height(np.array([eye[0]]), np.array([eye[1]]))[0])
            view = View((eye[0], eye[1], z + eye[2]), (look[0], look[1], z + look[2]),
                        fov_deg=60.0)
            images = []
            for kind in (fast, full):
                renderer.apron["fast"] = kind
                for vao in renderer.apron_vaos.values():
                    vao.release()
                renderer.apron_vaos.clear()
                renderer.upload(sv.frames.pose(0))
                renderer.render(view, target.fbo, (480, 270))
                images.append(target.read().astype(int))
            renderer.apron["fast"] = fast
            # The sky is bluer than green; the ground and its grid are not. A crack is sky
            # under ground (a silhouette that moves by a pixel has sky above it).
            sky = [image[..., 2] > image[..., 1] + 4 for image in images]
            cracks = sky[0][2:] & ~sky[0][:-2] & ~sky[1][2:]
            assert cracks.sum() <= 2, f"{cracks.sum()} pixels show the sky through the ground"
            assert np.abs(images[0] - images[1]).max(axis=2).mean() < 0.5
    finally:
        target.release()
        sv.release()


def test_the_software_tier_taps_the_shadow_map_only_under_shadows_and_looks_the_same(gl):
    """The software tier draws the terrain without the shadow tap but for the cells the
    vehicles' shadows can reach, drawn first with it: the picture is the one the tap
    everywhere gives, and the shadows in it come from those cells."""
    scene = load_scene(Path(__file__).resolve().parents[1] / "scenes" / "default")
    sv = SceneView(gl, scene, solve_scene(scene), shadow_size=1024)
    renderer = sv.renderer
    target = OffscreenTarget(gl, W, H, samples=0)
    try:
        renderer.apply_tier(tier_named("software"))
        for frame in (40, 200):
            view = sv.camera(f"follow:{scene.tracks[0].name}", frame, W / H)
            images = {}
            for name, patches in (("tap everywhere", False), ("patches", True),
                                  ("no patch", True)):
                renderer.shadow_patches = patches
                if name == "no patch":  # the same draw with no cell taken for a shadow
                    renderer.shadow_rects = lambda radius: np.zeros((0, 4))
                renderer.upload(sv.frames.pose(frame))
                renderer.render(view, target.fbo, (W, H))
                images[name] = target.read().astype(int)
                if name == "patches":
                    patched = renderer.stats["terrain_shadow_triangles"]
                    assert 0 < patched < 0.2 * renderer.stats["terrain_triangles"]
                renderer.__dict__.pop("shadow_rects", None)
            same = np.abs(images["patches"] - images["tap everywhere"]).max(axis=2)
            # Ties in depth along chunk seams may resolve the other way: a pixel or two.
            assert (same > 0).sum() <= 3 and same.max() <= 3
            shadow = images["no patch"].sum(axis=2) - images["patches"].sum(axis=2)
            assert (shadow > 30).sum() > 50, "no vehicle shadow on the ground"
            assert (shadow < -3).sum() == 0  # a shadow only darkens
    finally:
        renderer.shadow_patches = True
        target.release()
        sv.release()


def test_the_software_tiers_shadow_map_fits_its_casters_with_the_texels_it_had(gl):
    """The software tier's smaller shadow map covers the square around the casters in the
    sun's frustum instead of the sphere around the camera's target: for one car the
    texels are those of a map twice as wide over the sphere, and the picture is the one it
    gave (shadows included); the square holds every caster."""
    scene = load_scene(Path(__file__).resolve().parents[1] / "scenes" / "default")
    sv = SceneView(gl, scene, solve_scene(scene), shadow_size=2048)
    renderer = sv.renderer
    target = OffscreenTarget(gl, W, H, samples=0)
    soft = tier_named("software")
    wide = replace(soft, shadow_size=2 * soft.shadow_size, shadow_fit=False)
    assert soft.shadow_fit
    try:
        for frame in (40, 320):
            view = sv.camera(f"follow:{scene.tracks[0].name}", frame, W / H)
            images, texels = {}, {}
            for name, tier in (("wide", wide), ("fitted", soft), ("unshadowed", soft)):
                renderer.apply_tier(tier)
                if name == "unshadowed":  # no terrain cell takes the shadow tap
                    renderer.shadow_rects = lambda texel: np.zeros((0, 4))
                renderer.upload(sv.frames.pose(frame))
                renderer.render(view, target.fbo, (W, H))
                images[name], texels[name] = target.read().astype(int), renderer.shadow_texel_m
                if name == "fitted":
                    centre, radius, _ = renderer._casters
                    assert len(radius)
                    x, y, half = renderer.fitted_rect(25.0)
                    local = centre @ renderer.light_view()[:3, :3].T
                    assert np.all(np.abs(local[:, 0] - x) + radius <= half)
                    assert np.all(np.abs(local[:, 1] - y) + radius <= half)
            assert texels["fitted"] == pytest.approx(texels["wide"])
            same = np.abs(images["fitted"] - images["wide"]).max(axis=2)
            assert (same > 2).sum() <= 3
            renderer.__dict__.pop("shadow_rects", None)
            shadow = images["unshadowed"].sum(axis=2) - images["fitted"].sum(axis=2)
            assert (shadow > 30).sum() > 50, "no vehicle shadow on the ground"
    finally:
        renderer.__dict__.pop("shadow_rects", None)
        target.release()
        sv.release()


def test_parts_whose_shadows_cannot_show_cast_none_and_the_picture_stays(gl):
    """A part in the sun's frustum whose shadow cannot reach the camera's view (its
    bounding sphere swept away from the sun down to the lowest ground, outside the view)
    is left out of the shadow pass: fewer triangles there, the same picture."""
    scene = load_scene(Path(__file__).resolve().parents[1] / "scenes" / "default")
    sv = SceneView(gl, scene, solve_scene(scene), shadow_size=1024)
    renderer = sv.renderer
    target = OffscreenTarget(gl, W, H, samples=0)
    renderer.apply_tier(tier_named("full"))
    fewer = 0
    try:
        for frame in range(0, 600, 60):
            view = sv.camera(f"follow:{scene.tracks[0].name}", frame, W / H)
            images, triangles = [], []
            for every in (False, True):
                if every:  # every part in the sun's frustum casts
                    renderer._shadows_seen = lambda centre, radius, planes, margin: \
                        np.ones(len(radius), bool)
                renderer.upload(sv.frames.pose(frame))
                renderer.render(view, target.fbo, (W, H))
                images.append(target.read())
                triangles.append(renderer.stats["shadow_triangles"])
                renderer.__dict__.pop("_shadows_seen", None)
            assert np.array_equal(images[0], images[1]), frame
            assert 0 < triangles[0] <= triangles[1]
            fewer += triangles[0] < triangles[1]
        assert fewer >= 2, "no view left a caster out"
    finally:
        renderer.__dict__.pop("_shadows_seen", None)
        target.release()
        sv.release()
