"""Overlay lines that scale: simplified paths stay on the original and keep every limit
change, polylines are blended once along their length, chunks in view are drawn, gizmos
off screen are culled and small ones get fewer segments."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from realtime.model.motion import LIMIT_STEER
from realtime.model.scene import load_scene
from realtime.model.take import DriverKey
from realtime.render import overlays
from realtime.render.camera import View
from realtime.render.culling import frustum_planes
from realtime.render.offscreen import OffscreenTarget
from realtime.render.sceneview import SceneView
from realtime.solver.scene import solve_scene
from tests.render_scenes import straight_scene

W, H = 320, 180


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return load_scene(straight_scene(tmp_path_factory.mktemp("overlays")))


def _distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """(N,) distance of each point to the polyline ``line`` (M, 3)."""
    a, b = line[:-1], line[1:]
    ab = b - a
    rel = points[:, None, :] - a[None]
    t = np.clip(np.sum(rel * ab, axis=2) / np.maximum(np.sum(ab * ab, axis=1), 1e-300), 0, 1)
    return np.linalg.norm(rel - t[..., None] * ab, axis=2).min(axis=1)


def _wiggly_path(n: int = 600) -> np.ndarray:
    """A path sampled once per frame: straights, gentle curves, a hairpin, a reversal."""
    s = np.linspace(0.0, 1.0, n)
    x = 40 * s + 6 * np.sin(9 * s) + 3 * np.where(s > 0.7, np.sin(40 * (s - 0.7)), 0.0)
    y = 25 * np.sin(3 * s) - 20 * np.maximum(s - 0.85, 0) * 10
    z = 0.3 * np.sin(5 * s)
    xyz = np.c_[x, y, z]
    xyz[200:230] = xyz[200]  # standing still
    return xyz


def test_simplified_polyline_stays_within_tolerance_of_the_original():
    xyz = _wiggly_path()
    for tolerance in (0.005, 0.02, 0.3):
        kept = overlays.simplify(xyz, tolerance)
        assert kept[0] == 0 and kept[-1] == len(xyz) - 1 and np.all(np.diff(kept) > 0)
        assert len(kept) < len(xyz) / 2, f"hardly simplified at {tolerance}: {len(kept)}"
        dist = _distance_to_polyline(xyz, xyz[kept])
        assert dist.max() <= tolerance + 1e-9, (tolerance, dist.max())
    # Finer tolerances keep more.
    counts = [len(overlays.simplify(xyz, t)) for t in (0.3, 0.02, 0.005)]
    assert counts[0] < counts[1] < counts[2]


def test_every_level_stays_within_its_error_and_keeps_limit_changes(scene):
    motion = solve_scene(scene)[0]
    flags = np.zeros_like(motion.limit_flags)
    flags[10:20] = LIMIT_STEER
    flags[57] = LIMIT_STEER  # a one-frame bite
    bitten = replace(motion, limit_flags=flags)
    _, (points, colors) = overlays.path_segments(bitten)
    original = np.r_[points[:, 0], points[-1:, 1]]
    bite = np.r_[colors[:, 0], colors[-1:, 1]][:, 1] == overlays.LIMIT_COLOR[1]
    changes = np.flatnonzero(np.diff(bite.astype(int)) != 0)
    change_points = original[np.unique(np.r_[changes, changes + 1])]
    levels = overlays.line_levels(points, colors)
    verts = levels.vertices[:, :3].astype(float)
    for level, err in enumerate(levels.errors):
        pairs = levels.pairs[levels.entry_level == level]
        # The straight path simplifies to a handful of segments at every level.
        assert len(pairs) < len(points) / 4
        used = verts[np.unique(pairs)]
        line = np.r_[verts[pairs[:, 0]], verts[pairs[-1:, 1]]]
        assert np.all(pairs[1:, 0] == pairs[:-1, 1]), "one unbroken polyline"
        assert _distance_to_polyline(original, line).max() <= err + 1e-5
        # Every point where the limit state changes is a vertex at every level, so the
        # red stretches start and end exactly where they did.
        gap = np.linalg.norm(change_points[:, None] - used[None], axis=2).min(axis=1)
        assert gap.max() < 1e-5, f"level {level} dropped a limit change"
        # The only segments that blend amber into red are the original one-frame ones at
        # a limit change; every other segment has one colour, as every frame it spans had.
        red = np.isclose(levels.vertices[pairs, 4], overlays.LIMIT_COLOR[1], atol=1e-6)
        assert red.any() and not red.all()
        mixed = pairs[red[:, 0] != red[:, 1]]
        assert len(mixed) == len(changes)
        for a, b in mixed:
            for v in (verts[a], verts[b]):
                assert np.linalg.norm(change_points - v, axis=1).min() < 1e-5
            step = np.linalg.norm(np.diff(original, axis=0), axis=1).max()
            assert np.linalg.norm(verts[b] - verts[a]) <= step + 1e-5


def test_segments_weld_into_polylines_with_joint_tangents():
    pts = np.array([[[0, 0, 0], [1, 0, 0]], [[1, 0, 0], [2, 0.1, 0]],  # a gentle bend
                    [[2, 0.1, 0], [2, 2, 0]],  # a sharp turn: a new polyline
                    [[5, 5, 0], [5, 5, 0]]], float)  # zero length: dropped
    lines = overlays.weld(pts, np.ones((4, 4)))
    assert lines.strip.tolist() == [0, 0, 0, 1, 1]
    assert np.linalg.norm(lines.tangent[1]) == pytest.approx(1.0)
    assert np.all(lines.tangent[[0, 2, 3, 4]] == 0), "ends are capped"
    # A closed ring shares the tangent at its seam.
    ring = np.linspace(0, 2 * np.pi, 13)
    ring[-1] = 0.0
    xy = np.c_[np.cos(ring), np.sin(ring), np.zeros(13)]
    closed = overlays.weld(np.stack([xy[:-1], xy[1:]], axis=1), np.ones((12, 4)))
    assert np.all(np.linalg.norm(closed.tangent, axis=1) > 0.99)
    np.testing.assert_allclose(closed.tangent[0], closed.tangent[-1])


def _draw(gl, sv: SceneView, view: View, frame: int = 30) -> np.ndarray:
    target = OffscreenTarget(gl, W, H, samples=0)
    try:
        sv.draw(frame, view, target.fbo, (W, H))
        return target.read()[..., :3].astype(float)
    finally:
        target.release()


def test_a_path_in_view_is_drawn_where_it_is(gl, scene):
    sv = SceneView(gl, scene, solve_scene(scene), shadow_size=256)
    try:
        sv.renderer.draw_vehicles = False
        view = sv.camera("above", 30, W / H)
        lit = _draw(gl, sv, view)
        stats = sv.renderer.stats
        assert stats["line_segments"] > 0 and stats["line_chunks_drawn"] == stats["line_chunks"]
        for name in sv.renderer.line_layers:
            sv.renderer.set_lines(name, np.zeros((0, 2, 3)), np.zeros((0, 2, 4)))
        bare = _draw(gl, sv, view)
        # Every frame's path point that projects inside the image has a line over it.
        motion = sv.motions[0]
        z = overlays.ground_z(motion) + overlays.LIFT
        pts = np.c_[motion.zero_xy, z]
        px, py = view.project(pts, W, H)[0].T
        inside = (px > 2) & (px < W - 3) & (py > 2) & (py < H - 3)
        assert inside.sum() > 20
        ix, iy = np.floor(px[inside]).astype(int), np.floor(py[inside]).astype(int)
        changed = np.abs(lit - bare).max(axis=2)
        near = np.max([changed[iy + dy, ix + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1)],
                      axis=0)
        assert np.all(near > 20), "a stretch of the path in view was not drawn"
    finally:
        sv.release()


def test_a_translucent_polyline_is_blended_once_along_its_length(gl, scene):
    """Many short segments, one polyline: the same opacity at joints and between them."""
    sv = SceneView(gl, scene, solve_scene(scene), shadow_size=256)
    try:
        renderer = sv.renderer
        renderer.draw_vehicles = False
        for name in renderer.line_layers:
            renderer.set_lines(name, np.zeros((0, 2, 3)), np.zeros((0, 2, 4)))
        view = View((0.0, 12.0, 30.0), (0.0, 12.001, 0.0), fov_deg=50.0)
        bare = _draw(gl, sv, view)
        y = np.linspace(2.0, 22.0, 161)  # 12.5 cm segments, a few pixels each
        xyz = np.c_[0.3 * np.sin(y / 3), y, np.full(len(y), 0.1)]
        rgba = (1.0, 0.0, 1.0, 0.5)
        renderer.set_lines("intent", np.stack([xyz[:-1], xyz[1:]], axis=1),
                           np.tile(rgba, (160, 1)))
        lit = _draw(gl, sv, view)
        px, py = view.project(xyz[20:-20], W, H)[0].T
        ix, iy = np.floor(px).astype(int), np.floor(py).astype(int)  # pixel centres at i + 0.5
        # Opacity of the line over the ground, from the green channel (the line has none).
        alpha = 1.0 - lit[iy, ix, 1] / np.maximum(bare[iy, ix, 1], 1.0)
        assert np.all(np.abs(alpha - 0.5) < 0.04), (alpha.min(), alpha.max())
    finally:
        sv.release()


def _layer_with(gl, scene, points, colors):
    sv = SceneView(gl, scene, solve_scene(scene), shadow_size=256)
    layer = sv.renderer.line_layers["overlay"][0]
    layer.set(points, colors)
    return sv, layer


def _select(layer, view: View, stats: dict) -> np.ndarray:
    for key in ("line_segments", "line_chunks", "line_chunks_drawn"):
        stats[key] = 0
    planes = frustum_planes(view.view_proj(W / H))
    layer.select(planes, np.asarray(view.eye, float), view.fov_deg, H, 2.4, stats)
    return layer.drawn.reshape(-1, 2)


def test_a_gizmo_off_screen_is_culled_and_a_small_one_is_coarser(gl, scene):
    motion = solve_scene(scene)[0]
    keys = (DriverKey(0.0, 0.0, 0.0, 0.0), DriverKey(1.0, 0.0, 24.0, 0.0))
    pts, cols = overlays.key_gizmos(keys, motion)
    sv, layer = _layer_with(gl, scene, pts, cols)
    try:
        verts = layer.levels.vertices[:, :3]
        stats: dict[str, int] = {}
        # Close over key 0, looking away from key 1 (24 m behind the camera).
        near = View((0.0, -4.0, 6.0), (0.0, 0.0, 0.0), fov_deg=50.0)
        drawn = _select(layer, near, stats)
        ends = verts[drawn.reshape(-1)]
        assert len(drawn) and np.all(ends[:, 1] < 12.0), "key 1's gizmo was drawn"
        assert stats["line_chunks_drawn"] < stats["line_chunks"]
        ring_near = np.sum(np.linalg.norm(ends[:, :2], axis=1) < 0.75) // 2
        assert ring_near >= 24, "key 0's ring lost segments up close"
        # Far away the same ring takes fewer segments, and nothing off screen is drawn.
        far = View((0.0, -400.0, 600.0), (0.0, 0.0, 0.0), fov_deg=50.0, far=2000.0)
        ends_far = verts[_select(layer, far, stats).reshape(-1)]
        ring_far = np.sum(np.linalg.norm(ends_far[:, :2], axis=1) < 0.75) // 2
        assert 0 < ring_far < ring_near
        away = View((0.0, -10.0, 2.0), (0.0, -30.0, 2.0))
        assert len(_select(layer, away, stats)) == 0 and stats["line_segments"] == 0
    finally:
        sv.release()


def test_overlay_selection_depends_only_on_the_camera(gl, scene):
    """Chunks of a take render as in the full run: what was drawn before does not matter."""
    motion = solve_scene(scene)[0]
    (ip, ic), _ = overlays.path_segments(motion)
    sv, layer = _layer_with(gl, scene, ip, ic)
    try:
        stats: dict[str, int] = {}
        views = [View((0.0, -4.0, 6.0), (0.0, 0.0, 0.0)),
                 View((0.0, -300.0, 400.0), (0.0, 0.0, 0.0), far=2000.0)]
        first = _select(layer, views[0], stats).copy()
        _select(layer, views[1], stats)
        assert np.array_equal(_select(layer, views[0], stats), first)
    finally:
        sv.release()


def test_all_layers_culled_at_once_draw_what_each_culled_alone_draws(gl):
    """The renderer culls every layer's chunks in one table: each layer draws the segments
    that culling it alone gives, from near, far and above, as the live layers change."""
    from pathlib import Path

    scene = load_scene(Path(__file__).resolve().parents[1] / "scenes" / "default")
    sv = SceneView(gl, scene, solve_scene(scene), shadow_size=256)
    renderer = sv.renderer
    try:
        names = ("intent", "overlay")
        assert all(renderer.line_layers[n][0].levels.chunks > 1 for n in names)
        for step, frame in enumerate(range(0, 600, 75)):
            xyz = np.c_[np.linspace(0.0, 4.0 + step, 12), np.zeros(12), np.full(12, 0.1)]
            renderer.set_polyline("live_tip", xyz, (0.2, 1.0, 0.4, 1.0))
            for cam in (f"follow:{scene.tracks[0].name}", "overview", "top"):
                view = sv.camera(cam, frame, W / H)
                planes = frustum_planes(view.view_proj(W / H))
                eye = np.asarray(view.eye, float)
                together = dict.fromkeys(("line_segments", "line_chunks",
                                          "line_chunks_drawn"), 0)
                renderer._select_lines(planes, eye, view.fov_deg, H, 2.4, together)
                drawn = {k: (b.count, None if b.drawn is None else b.drawn[:b.count].copy())
                         for k, (b, _) in renderer.line_layers.items()}
                alone = dict.fromkeys(together, 0)
                for name, (batch, scale) in renderer.line_layers.items():
                    batch._chosen = None
                    batch.select(planes, eye, view.fov_deg, H, 2.4 * scale, alone)
                    assert batch.count == drawn[name][0], (name, frame, cam)
                    if batch.count:
                        assert np.array_equal(batch.drawn[:batch.count], drawn[name][1])
                assert together == alone
                assert together["line_chunks_drawn"] > 0
    finally:
        sv.release()


def test_a_path_on_hills_seen_at_a_grazing_angle_is_not_hidden_by_the_ground(gl):
    """A low camera over the default scene's hills, looking along the first vehicle's path:
    every path point in view that no nearer hill hides is drawn. (The lines are pulled
    towards the camera only a little where it looks down, so that a car hides the path
    under it, test_render.py; here the ground nearly lies along the view ray.)"""
    scene = load_scene(Path(__file__).resolve().parents[1] / "scenes" / "default")
    sv = SceneView(gl, scene, solve_scene(scene), shadow_size=256)
    try:
        sv.renderer.draw_vehicles = False
        motion = sv.motions[0]
        z = overlays.ground_z(motion) + overlays.LIFT
        pts = np.c_[motion.zero_xy, z]
        eye = pts[0] + np.array([0.0, 0.0, 1.8])
        view = View(tuple(eye), tuple(pts[min(60, len(pts) - 1)]), fov_deg=50.0)
        target = OffscreenTarget(gl, W, H, samples=0)
        try:
            sv.draw(30, view, target.fbo, (W, H))
            lit = target.read()[..., :3].astype(float)
            for name in sv.renderer.line_layers:
                sv.renderer.set_lines(name, np.zeros((0, 2, 3)), np.zeros((0, 2, 4)))
            sv.draw(30, view, target.fbo, (W, H))
            bare, depth = target.read()[..., :3].astype(float), target.read_depth()
        finally:
            target.release()
        (px, py), ndc = view.project(pts, W, H)[0].T, view.project(pts, W, H)[1]
        ahead = ((pts - eye) @ (np.asarray(view.target) - eye)) > 0
        inside = ahead & (px > 2) & (px < W - 3) & (py > 2) & (py < H - 3)
        ix, iy = np.floor(px).astype(int), np.floor(py).astype(int)
        ix, iy = np.clip(ix, 0, W - 1), np.clip(iy, 0, H - 1)
        # Distance along the view axis of each point and of the ground drawn at its pixel.
        proj = view.projection(W / H)
        p22, p23 = proj[2, 2], proj[2, 3]
        axis_depth = p23 / (ndc + p22)
        ground_depth = p23 / ((2.0 * depth[iy, ix] - 1.0) + p22)
        unhidden = inside & (ground_depth > axis_depth - 1.0)  # no hill a metre nearer
        assert unhidden.sum() > 20
        assert np.ptp(axis_depth[unhidden]) > 30.0, "the path in view is not long"
        changed = np.abs(lit - bare).max(axis=2)
        near = np.max([changed[np.clip(iy + dy, 0, H - 1), np.clip(ix + dx, 0, W - 1)]
                       for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=0)
        hidden = unhidden & (near <= 20)
        assert hidden.sum() <= 0.02 * unhidden.sum(), \
            f"{hidden.sum()} of {unhidden.sum()} path points in view are under the ground"
    finally:
        sv.release()
