"""Render building blocks: shader registry and hot reload, instancing, overlays, cameras."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from realtime.model.motion import LIMIT_STEER
from realtime.model.scene import load_scene
from realtime.model.take import DriverKey
from realtime.render import overlays
from realtime.render.camera import View, overview_view, top_view
from realtime.render.offscreen import OffscreenTarget
from realtime.render.renderer import SceneRenderer
from realtime.render.sceneview import SceneView, vehicle_parts
from realtime.render.shaders import SHADER_DIR, ShaderError, ShaderRegistry
from realtime.solver.scene import solve_scene
from tests.render_scenes import STRAIGHT, straight_scene, write_scene


def test_hot_reload_keeps_the_old_program_when_the_new_one_fails(gl, tmp_path):
    folder = tmp_path / "shaders"
    shutil.copytree(SHADER_DIR, folder)
    registry = ShaderRegistry(gl, folder)
    old = registry.get("line")
    frag = folder / "line.frag"
    good = frag.read_text()
    frag.write_text(good.replace("void main()", "void main() { syntax error"))
    import os

    os.utime(frag, (1e9, 1e9))
    assert registry.changed() == ["line"]
    assert registry.reload_changed() == []
    assert registry.get("line") is old, "a failed compile must keep the running program"
    assert "line" in registry.errors
    frag.write_text(good.replace("f_line_color.a * edge", "f_line_color.a"))
    os.utime(frag, (2e9, 2e9))
    assert registry.reload_changed() == ["line"]
    assert registry.get("line") is not old and "line" not in registry.errors
    registry.release()


def test_missing_shader_names_the_file(gl, tmp_path):
    registry = ShaderRegistry(gl, tmp_path)
    with pytest.raises(ShaderError, match="nothing.vert: shader file not found"):
        registry.get("nothing")


def test_instancing_draw_groups_do_not_grow_with_vehicles(gl, tmp_path):
    many = [{"name": f"car{i}", "keys": [dict(k, x=k["x"] + 4 * i) for k in STRAIGHT]}
            for i in range(30)]
    scene_many = load_scene(write_scene(tmp_path / "many", many))
    scene_one = load_scene(straight_scene(tmp_path / "one"))
    renderer = SceneRenderer(gl, shadow_size=256)
    renderer.set_vehicles(vehicle_parts(scene_one.tracks), np.ones((1, 3)))
    groups_one = len(renderer.groups)
    renderer.set_vehicles(vehicle_parts(scene_many.tracks), np.ones((30, 3)))
    assert len(renderer.groups) == groups_one, "same rig, same meshes: same draw calls"
    instances = sum(len(g.vehicle) for g in renderer.groups)
    assert instances == 30 * 5  # a body and four wheels each
    renderer.release()


def test_upload_writes_the_solver_transforms(gl, tmp_path):
    scene = load_scene(straight_scene(tmp_path / "s"))
    sv = SceneView(gl, scene, solve_scene(scene), shadow_size=256)
    pose = sv.frames.pose(40)
    sv.renderer.upload(pose)
    for group in sv.renderer.groups:
        mats = group.data[:, :16].reshape(-1, 4, 4).transpose(0, 2, 1)
        for k, (v, w) in enumerate(zip(group.vehicle, group.wheel, strict=True)):
            want = pose.body[v] if w < 0 else pose.wheels[v, w]
            np.testing.assert_allclose(mats[k], want, atol=1e-5)
    sv.release()


def test_paths_colour_limit_bites_and_gizmos_follow_keys(tmp_path):
    scene = load_scene(straight_scene(tmp_path / "s"))

    motion = solve_scene(scene)[0]
    flags = np.zeros_like(motion.limit_flags)
    flags[10:20] = LIMIT_STEER
    from dataclasses import replace

    bitten = replace(motion, limit_flags=flags)
    (ip, ic), (fp, fc) = overlays.path_segments(bitten)
    assert len(ip) == len(fp) == motion.frame_count - 1
    np.testing.assert_allclose(fc[12, 0], overlays.LIMIT_COLOR)
    np.testing.assert_allclose(fc[40, 0], overlays.FEASIBLE_COLOR)
    np.testing.assert_allclose(ip[:, 0, :2], motion.intent_xy[:-1], atol=1e-6)
    keys = scene.tracks[0].keys
    h_in, h_out = overlays.handle_points(keys)
    # Automatic handles: a third of the chord along the key's forward axis (+Y here).
    np.testing.assert_allclose(h_out[0], [0.0, 8.0], atol=1e-9)
    np.testing.assert_allclose(h_in[1], [0.0, 16.0], atol=1e-9)
    pts, cols = overlays.key_gizmos(keys, motion)
    assert pts.shape[1:] == (2, 3) and cols.shape[1:] == (2, 4)
    # The heading arrow of key 0 points along +Y from its ring.
    assert np.any(np.all(np.isclose(pts[:, 1, :2], [0.0, 2.2]), axis=1))


def test_reverse_key_handles_point_backwards():
    keys = (DriverKey(0, 0, 0, 0.0), DriverKey(3, 0, -9, 0.0, reverse=True))
    h_in, h_out = overlays.handle_points(keys)
    assert h_out[0][1] < 0 and h_in[1][1] > -9


def test_camera_projects_target_to_the_centre_and_frames_points():
    view = View((10.0, -20.0, 8.0), (1.0, 2.0, 0.5))
    (px, py), = view.project(np.array([[1.0, 2.0, 0.5]]), 320, 180)[0]
    assert abs(px - 160) < 1e-6 and abs(py - 90) < 1e-6
    pts = np.random.default_rng(3).uniform([-50, -20, 0], [60, 80, 3], (200, 3))
    for v in (overview_view(pts), top_view(pts)):
        xy, depth = v.project(pts, 1280, 720)
        assert np.all((xy >= 0) & (xy <= [1280, 720])) and np.all(np.abs(depth) < 1)
    # Top view: world +Y is screen up, +X screen right.
    top = top_view(pts)
    a, b, c = top.project(np.array([[0, 0, 0], [0, 10, 0], [10, 0, 0.0]]), 1280, 720)[0]
    assert b[1] < a[1] and c[0] > a[0]


def test_heightfield_road_cover_is_painted_as_asphalt(gl):
    """A heightfield's road cover shows as a grey road with light edge lines, exactly where
    the cover is, and a terrain without one draws no road."""
    from realtime.terrain import HeightField, Terrain

    g = np.linspace(-20.0, 20.0, 81)
    gx, _ = np.meshgrid(g, g)
    cover = np.clip(0.5 + (4.5 - np.abs(gx)) / 3.0, 0.0, 1.0)  # a 9 m road along Y at x = 0
    heights = np.zeros_like(gx)
    view = top_view(np.array([[-20.0, -11.0, 0.0], [20.0, 11.0, 0.0]]), aspect=2.0)

    def draw(road):
        renderer = SceneRenderer(gl, shadow_size=256)
        renderer.set_terrain(Terrain.from_heightfield(
            HeightField(heights, (g[0], g[0]), (0.5, 0.5), road)))
        renderer.set_vehicles([], np.zeros((0, 3)))
        target = OffscreenTarget(gl, 200, 100, samples=0)
        try:
            renderer.render(view, target.fbo, (200, 100))
            return target.read().astype(float)
        finally:
            target.release()
            renderer.release()

    image = draw(cover)
    column = image[40:60].mean(axis=0)  # (200, 3) across the road, x from -20 to 20
    x = np.linspace(-20.0, 20.0, 200)
    road, grass = column[np.abs(x) < 3.0], column[np.abs(x) > 7.0]
    assert road.mean() < 0.6 * grass.mean(), "the road is not darker than the grass"
    assert np.ptp(road.mean(axis=0)) < 8.0, "asphalt is grey"
    assert grass[:, 1].mean() > grass[:, 2].mean() + 5.0, "grass stays green"
    edge = column[(np.abs(x) > 3.9) & (np.abs(x) < 4.5)].mean(axis=1)
    assert edge.max() > 1.5 * road.mean(), "no edge line inside the road's border"
    bare = draw(None)[40:60].mean(axis=0)
    assert bare[np.abs(x) < 3.0].mean() > 1.5 * road.mean(), "a road drawn without cover"


def test_release_frees_only_what_each_part_created(gl, tmp_path):
    """A renderer keeps a shader registry it was handed, a view keeps a renderer it was
    handed: both still draw after the borrower is released."""
    registry = ShaderRegistry(gl)
    scene = load_scene(straight_scene(tmp_path / "s"))
    motions = solve_scene(scene)
    SceneRenderer(gl, shadow_size=64, registry=registry).release()
    renderer = SceneRenderer(gl, shadow_size=64, registry=registry)  # the registry still works
    SceneView(gl, scene, motions, renderer=renderer).release()
    view = SceneView(gl, scene, motions, renderer=renderer)  # and so does the renderer
    target = OffscreenTarget(gl, 64, 48, samples=0)
    try:
        view.draw(10, view.camera("overview", 10, 64 / 48), target.fbo, (64, 48))
        assert target.read().std() > 1.0  # something was drawn
    finally:
        target.release()
        view.release()
        renderer.release()
        registry.release()
    assert not registry.programs  # its owner released it
