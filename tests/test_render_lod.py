"""Culling and levels of detail: nothing visible is dropped, levels follow distance, terrain
chunks cover the terrain, and frames stay deterministic whatever was drawn before."""

from __future__ import annotations

import numpy as np
import pytest

from realtime.model.scene import load_scene
from realtime.render.camera import View
from realtime.render.culling import (
    boxes_visible,
    frustum_planes,
    select_levels,
    spheres_visible,
)
from realtime.render.lod import build_levels
from realtime.render.offscreen import OffscreenTarget
from realtime.render.quality import tier_named
from realtime.render.sceneview import SceneView, vehicle_parts
from realtime.render.terrain_chunks import chunk_heightfield, chunk_mesh
from realtime.solver.scene import solve_scene
from realtime.terrain.heightfield import HeightField
from tests.render_scenes import straight_scene

W, H = 160, 90


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return load_scene(straight_scene(tmp_path_factory.mktemp("lod")))


def test_frustum_tests_keep_what_projects_inside():
    view = View((3.0, -25.0, 9.0), (0.0, 5.0, 0.0), near=0.5, far=300.0)
    vp = view.view_proj(16 / 9)
    planes = frustum_planes(vp)
    rng = np.random.default_rng(7)
    pts = rng.uniform([-80, -40, -10], [80, 200, 40], (4000, 3))
    clip = np.c_[pts, np.ones(len(pts))] @ vp.T
    inside = np.all(np.abs(clip[:, :3]) <= clip[:, 3:4], axis=1) & (clip[:, 3] > 0)
    assert inside.sum() > 100 and (~inside).sum() > 100
    # A point inside is never culled, as a tiny sphere or a tiny box.
    assert spheres_visible(planes, pts, np.full(len(pts), 1e-6))[inside].all()
    assert boxes_visible(planes, pts - 1e-6, pts + 1e-6)[inside].all()
    # Far outside is culled; a big sphere straddling a plane is kept.
    behind = np.array([[3.0, -60.0, 9.0]])
    assert not spheres_visible(planes, behind, np.array([1.0]))[0]
    assert spheres_visible(planes, behind, np.array([40.0]))[0]
    assert boxes_visible(planes, np.array([[-1e3, -1e3, -1.0]]), np.array([[1e3, 1e3, 1.0]]))[0]


def test_levels_get_coarser_with_distance_and_never_skip_a_bad_level():
    errors = np.array([0.0, 0.02, 0.1, 0.5])
    ppm = np.array([1000.0, 40.0, 8.0, 1.0, 0.01])
    levels = select_levels(errors, ppm, 1.0)
    assert levels.tolist() == [0, 1, 2, 3, 3]
    assert np.all(np.diff(levels) >= 0)
    # Per object errors: a level too coarse stops the search even if a later one passes.
    assert select_levels(np.array([[0.0, 5.0, 0.1]]), np.array([1.0]), 1.0).tolist() == [0]


def test_vehicle_levels_simplify_and_keep_the_paint(scene):
    body, wheels = vehicle_parts(scene.tracks)[0]
    for mesh in (body, wheels[0]):
        colors = np.asarray(mesh.visual.face_colors)[:, :3] / 255.0
        levels = build_levels(mesh, colors)
        assert len(levels) >= 3, "expected at least two simplified levels"
        faces = [len(level.mesh.faces) for level in levels]
        assert all(a > b for a, b in zip(faces, faces[1:], strict=False)), faces
        assert levels[0].error == 0.0
        errors = [level.error for level in levels]
        extent = float(np.max(mesh.extents))
        assert all(0 < e < extent / 2 for e in errors[1:]), errors
        # Colours survive: every simplified face colour is one of the original colours.
        original = {tuple(c) for c in np.asarray(mesh.visual.face_colors)[:, :3]}
        for level in levels[1:]:
            assert {tuple(c) for c in np.asarray(level.mesh.visual.face_colors)[:, :3]} \
                <= original


def _render(gl, sv: SceneView, frame: int, view: View, samples: int = 0):
    target = OffscreenTarget(gl, W, H, samples=samples)
    try:
        sv.draw(frame, view, target.fbo, (W, H))
        return target.read(), target.read_depth()
    finally:
        target.release()


def test_vehicle_at_the_image_centre_is_drawn_from_near_and_far(gl, scene):
    sv = SceneView(gl, scene, solve_scene(scene), shadow_size=256)
    frame = 40
    renderer = sv.renderer
    body = sv.frames.pose(frame).body[0]
    motion = sv.motions[0]
    centre = body[:3, :3] @ np.array([0.0, motion.wheel_rest[0, 1] / 2, 0.5]) + body[:3, 3]
    used_levels = set()
    try:
        for distance, azimuth in ((6.0, 0.3), (25.0, 2.0), (80.0, 4.0), (200.0, 5.5)):
            offset = np.array([np.cos(azimuth), np.sin(azimuth), 0.45]) * distance
            view = View(tuple(centre + offset), tuple(centre), fov_deg=40.0,
                        near=max(0.1, distance / 50), far=distance * 4 + 100)
            renderer.draw_vehicles = False
            _, ground = _render(gl, sv, frame, view)
            renderer.draw_vehicles = True
            _, depth = _render(gl, sv, frame, view)
            assert renderer.stats["instances_drawn"] == 5, f"culled a visible part at {distance}"
            # The target projects onto the corner of the four centre pixels.
            near = depth[H // 2 - 1:H // 2 + 1, W // 2 - 1:W // 2 + 1]
            bare = ground[H // 2 - 1:H // 2 + 1, W // 2 - 1:W // 2 + 1]
            assert np.any(near < bare - 1e-7), f"no vehicle at the centre from {distance} m"
            for group in renderer.groups:
                used_levels |= {i for i, level in enumerate(group.levels) if level.count}
        assert len(used_levels) >= 3, "levels of detail did not change with distance"
        # Looking away: the vehicle is culled from the colour pass.
        away = View(tuple(centre + [0.0, -10.0, 2.0]), tuple(centre + [0.0, -30.0, 2.0]))
        _render(gl, sv, frame, away)
        assert renderer.stats["instances_drawn"] == 0
    finally:
        sv.release()


def test_a_frame_renders_the_same_whatever_was_drawn_before(gl, scene):
    first = SceneView(gl, scene, solve_scene(scene), shadow_size=256)
    view = first.camera("overview", 30, W / H)
    try:
        for frame in (0, 5, 70, 12):
            _render(gl, first, frame, first.camera("follow:car", frame, W / H), samples=4)
        after_others, _ = _render(gl, first, 30, view, samples=4)
    finally:
        first.release()
    fresh = SceneView(gl, scene, solve_scene(scene), shadow_size=256)
    try:
        alone, _ = _render(gl, fresh, 30, view, samples=4)
    finally:
        fresh.release()
    assert np.array_equal(after_others, alone)


def _field(ny: int = 71, nx: int = 90) -> HeightField:
    y, x = np.mgrid[0:ny, 0:nx]
    heights = 2.0 * np.sin(x / 9.0) * np.cos(y / 13.0) + 0.3 * np.sin(x * 1.7 + y)
    return HeightField(heights, (-30.0, 12.0), (0.5, 0.75))


def _xy_area(rows: np.ndarray, indices: np.ndarray) -> float:
    tri = rows[indices.reshape(-1, 3), :2].astype(float)
    ab, ac = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    return float(np.abs(ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0]).sum() / 2)


def test_terrain_chunks_cover_the_whole_terrain_at_every_level():
    field = _field()
    verts, faces = field.mesh_arrays()
    chunks = chunk_heightfield(verts, field.shape, chunk_cells=16, levels=4)
    x0, y0, x1, y1 = field.extent
    area = (x1 - x0) * (y1 - y0)
    assert chunks.chunk_count == 5 * 6
    for level in range(chunks.level_count):
        parts = [chunks.indices[f:f + n] for f, n in
                 zip(chunks.first[:, level], chunks.count[:, level], strict=True)]
        # Skirts are vertical: the XY area of a level is exactly the terrain's.
        assert _xy_area(chunks.rows, np.concatenate(parts)) == pytest.approx(area, rel=1e-9)
    # Each chunk's box holds its own triangles (skirts included), the basis of culling.
    for c in range(chunks.chunk_count):
        for level in range(chunks.level_count):
            idx = np.concatenate([chunks.indices[chunks.first[c, level]:][:chunks.count[c, level]]]
                                 + [chunks.indices[f:f + n] for f, n in zip(
                                     chunks.skirt_first[c, level], chunks.skirt_count[c, level],
                                     strict=True)])
            pts = chunks.rows[idx, :3]
            assert np.all(pts >= chunks.lo[c] - 1e-4) and np.all(pts <= chunks.hi[c] + 1e-4)
    # Every inner edge has a skirt on each side, the outline none.
    inner = chunks.neighbours >= 0
    assert np.all((chunks.skirt_count > 0) == inner[:, None, :])
    # Level 0 draws the original triangles; errors grow with the level.
    level0 = np.concatenate([chunks.indices[f:f + n] for f, n in
                             zip(chunks.first[:, 0], chunks.count[:, 0], strict=True)])
    tri = chunks.rows[level0.reshape(-1, 3), :3]
    flat = np.abs(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])[:, 2]) > 1e-9
    assert flat.sum() == len(faces)
    assert np.all(np.diff(chunks.errors, axis=1) >= 0) and chunks.errors[:, 0].max() == 0.0
    assert chunks.errors[:, -1].max() > 0.01


def test_skirts_are_drawn_only_between_neighbours_at_other_levels_and_no_crack_shows(gl):
    """A skirt is drawn on a chunk's side only where the chunk across it is drawn at
    another level; the low view across a hilly terrain whose chunks sit at every level
    looks as it does with every inner edge skirted, and without skirts it would show the
    sky through cracks."""
    from realtime.render.meshes import CELL_MAX_PX, HEIGHT_TOLERANCE_PX, TerrainMesh
    from realtime.render.renderer import SceneRenderer
    from realtime.render.terrain_chunks import skirt_ranges
    from realtime.terrain import Terrain

    ys, xs = np.mgrid[0:201, 0:201]
    heights = 3.0 * np.sin(xs / 9.0) * np.cos(ys / 13.0) + 0.3 * np.sin(xs * 0.9 + ys * 0.4)
    terrain = Terrain.from_heightfield(HeightField(heights, (-100.0, -100.0), (1.0, 1.0)))
    renderer = SceneRenderer(gl, shadow_size=256)
    renderer.set_terrain(terrain)
    target = OffscreenTarget(gl, 480, 270, samples=0)
    mesh: TerrainMesh = renderer.terrain
    chunks = mesh.chunks
    view = View((-95.0, -95.0, 9.0), (40.0, 40.0, -2.0), fov_deg=60.0)
    select, skirts = mesh.select, mesh.skirt_indices
    try:
        # Which sides get a skirt, on a made-up choice of levels with one chunk undrawn.
        ids = np.arange(chunks.chunk_count)[1:]
        levels = (ids // 3) % chunks.level_count
        first, count = skirt_ranges(chunks, ids, levels)
        want = set()
        for c, level in zip(ids.tolist(), levels.tolist(), strict=True):
            for side, other in enumerate(chunks.neighbours[c].tolist()):
                if other > 0 and levels[other - 1] != level:
                    want.add((int(chunks.skirt_first[c, level, side]),
                              int(chunks.skirt_count[c, level, side])))
        assert set(zip(first.tolist(), count.tolist(), strict=True)) == want and want
        # Gathered for one draw call: the same indices, the same array while the choice holds.
        gathered = skirts(ids, levels)
        assert np.array_equal(gathered, np.concatenate([chunks.indices[f:f + n] for f, n in
                                                        zip(first, count, strict=True)]))
        assert skirts(ids, levels) is gathered
        # The software tier's levels in this view: every level shows.
        renderer.draw_vehicles = False
        renderer.apply_tier(tier_named("software"))
        tolerance = renderer.terrain_tolerance
        drawn_levels = select(frustum_planes(view.view_proj(480 / 270)), np.array(view.eye),
                              view.fov_deg, round(270 * renderer.detail),
                              cell_px=CELL_MAX_PX * tolerance,
                              error_px=HEIGHT_TOLERANCE_PX * tolerance)[1]
        assert len(set(drawn_levels.tolist())) == chunks.level_count

        def every_skirt(ids, levels):
            sides = chunks.neighbours[ids] >= 0
            return np.concatenate([chunks.indices[f:f + n] for f, n in zip(
                chunks.skirt_first[ids, levels][sides], chunks.skirt_count[ids, levels][sides],
                strict=True)])

        def no_skirt(ids, levels):
            return np.zeros(0, np.uint32)

        images = {}
        for name, pick in (("needed", skirts), ("every", every_skirt), ("none", no_skirt)):
            mesh.skirt_indices = pick
            renderer.render(view, target.fbo, (480, 270))
            images[name] = target.read().astype(int)
        mesh.skirt_indices = skirts
        sky = {name: image[..., 2] > image[..., 1] + 4 for name, image in images.items()}

        def cracks(name):  # sky under ground: a crack (a silhouette has sky above it)
            return int((sky[name][2:] & ~sky[name][:-2]).sum())

        assert cracks("none") > cracks("every") + 20, "the view shows no crack to close"
        assert cracks("needed") <= cracks("every")
        assert np.abs(images["needed"] - images["every"]).max(axis=2).mean() < 0.05
    finally:
        mesh.skirt_indices = skirts
        target.release()
        renderer.release()


def test_mesh_terrain_chunks_hold_every_face_once():
    field = _field(40, 50)
    verts, faces = field.mesh_arrays()
    rows = np.c_[verts, np.zeros_like(verts)].astype("f4")
    chunks = chunk_mesh(rows, faces, chunk_m=6.0)
    assert chunks.chunk_count > 4 and chunks.level_count == 1
    got = np.sort(chunks.indices.reshape(-1, 3), axis=1)
    want = np.sort(np.asarray(faces), axis=1)
    assert len(got) == len(want)
    assert {tuple(f) for f in got} == {tuple(f) for f in want}
    assert chunks.count.sum() == chunks.indices.size


def test_cells_under_a_rectangle_are_their_chunks_triangles_that_meet_it(gl):
    """The cells the software tier draws again with the shadow tap: every triangle of the
    drawn chunks, at their levels, whose cell meets the rectangle, each once, no skirt."""
    from realtime.render.meshes import TerrainMesh
    from realtime.render.shaders import ShaderRegistry

    field = _field(80, 100)
    verts, faces = field.mesh_arrays()
    shaders = ShaderRegistry(gl)
    mesh = TerrainMesh(gl, verts, faces, shaders.get("terrain"), grid_shape=field.shape)
    try:
        chunks = mesh.chunks
        ids = np.arange(chunks.chunk_count)[::-1][: chunks.chunk_count - 1]  # one not drawn
        levels = ids % chunks.level_count
        x0, y0 = field.extent[:2]
        rects = np.array([[x0 + 3.3, y0 + 5.1, x0 + 21.2, y0 + 34.7],
                          [x0 + 15.0, y0 + 30.0, x0 + 40.0, y0 + 52.0]])  # overlapping
        got = mesh.cell_indices(ids, levels, rects).reshape(-1, 3)
        want = set()
        for c, level in zip(ids, levels, strict=True):
            tri = chunks.indices[chunks.first[c, level]:][:chunks.count[c, level]].reshape(-1, 3)
            pts = chunks.rows[tri, :3].astype(float)
            lo, hi = pts.min(axis=1), pts.max(axis=1)
            flat = (hi[:, 0] - lo[:, 0] > 1e-6) & (hi[:, 1] - lo[:, 1] > 1e-6)  # no skirt
            meets = np.zeros(len(tri), bool)
            for rx0, ry0, rx1, ry1 in rects:
                meets |= (lo[:, 0] <= rx1) & (hi[:, 0] >= rx0) & (lo[:, 1] <= ry1) \
                    & (hi[:, 1] >= ry0)
            want |= {tuple(t) for t in tri[flat & meets]}
        assert len(got) == len({tuple(t) for t in got}), "a cell drawn twice"
        assert {tuple(t) for t in got} == want and len(want) > 100
        # A terrain that is not a grid has no cells to pick.
        rows = np.c_[verts, np.zeros_like(verts)]
        other = TerrainMesh(gl, rows[:, :3], faces, shaders.get("terrain"))
        assert other.cell_indices(np.arange(other.chunks.chunk_count),
                                  np.zeros(other.chunks.chunk_count, int), rects) is None
        other.release()
    finally:
        mesh.release()
        shaders.release()
