"""Terrain loading, validation and queries: real files through trimesh, real Embree rays."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from realtime.errors import FileFormatError
from realtime.terrain import HeightField, Terrain, load_terrain, save_npz
from realtime.terrain.procedural import rolling_hills, rough_course

ROOT = Path(__file__).resolve().parent.parent


def hills(spacing: float = 1.0) -> HeightField:
    return rolling_hills((-20.0, -15.0, 20.0, 15.0), spacing, amplitude=3.0, wavelength=25.0)


def test_heightfield_and_its_mesh_answer_the_same_heights():
    field = hills(1.3)
    terrain = Terrain.from_heightfield(field)
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-19.9, 19.9, 5000), rng.uniform(-14.9, 14.9, 5000)
    grid_h, grid_hit = terrain.sample(x, y, method="grid")
    mesh_h, mesh_hit = terrain.sample(x, y, method="mesh")
    assert grid_hit.all() and mesh_hit.all()
    assert np.abs(grid_h - mesh_h).max() < 1e-3
    # The grid path is the triangle surface, not bilinear: it reproduces the vertices and
    # is linear along each cell's diagonal.
    ny, nx = field.shape
    gx = field.origin[0] + np.arange(nx) * field.spacing[0]
    gy = field.origin[1] + np.arange(ny) * field.spacing[1]
    mx, my = np.meshgrid(gx, gy)
    assert np.allclose(field.height(mx, my)[0], field.heights)
    mid = field.height(gx[3] + 0.5 * field.spacing[0], gy[4] + 0.5 * field.spacing[1])[0]
    assert mid == pytest.approx(0.5 * (field.heights[4, 3] + field.heights[5, 4]))


def test_points_off_the_terrain_are_masked_not_nan():
    terrain = Terrain.from_heightfield(hills())
    for method in ("grid", "mesh"):
        h, hit = terrain.sample(np.array([0.0, 25.0, -30.0]), np.array([0.0, 0.0, 5.0]), method)
        assert hit.tolist() == [True, False, False]
        assert np.all(np.isfinite(h))
    assert np.isnan(terrain.height(100.0, 0.0))
    assert terrain.height(100.0, 0.0, default=-1.0) == -1.0


def test_cast_returns_distance_triangle_and_normal_in_one_call():
    terrain = Terrain.from_heightfield(HeightField(np.zeros((3, 3)), (0.0, 0.0), (1.0, 1.0)))
    origins = np.array([[0.5, 0.5, 2.0], [1.5, 0.2, 3.0], [5.0, 5.0, 1.0], [0.3, 0.6, -1.0]])
    directions = np.array([[0, 0, -1.0], [0, 0, -1.0], [0, 0, -1.0], [0, 0, 1.0]])
    hits = terrain.cast(origins, directions)
    assert hits.hit.tolist() == [True, True, False, True]
    assert hits.t[:2] == pytest.approx([2.0, 3.0])
    assert np.isinf(hits.t[2]) and hits.prim[2] == -1
    assert hits.normal[0] == pytest.approx([0, 0, 1])
    assert hits.normal[3] == pytest.approx([0, 0, -1])  # faces the ray from below
    assert terrain.cast(origins[:1], directions[:1], tfar=1.0).prim[0] == -1
    # The id-only query (what the mesh contact walk's seeds use) agrees, misses included.
    x, y = np.array([0.5, 1.5, 5.0, 1.9]), np.array([0.5, 0.2, 5.0, 1.2])
    down = terrain.cast_down(x, y)
    assert terrain.cast_down_ids(x, y).tolist() == down.prim.tolist()
    assert down.prim[2] == -1 and (down.prim[[0, 1, 3]] >= 0).all()


def test_mesh_formats_load_with_scale_and_up_axis(tmp_path):
    field = hills(2.0)
    vertices, faces = field.mesh_arrays()
    reference = Terrain.from_heightfield(field)
    probe_x, probe_y = np.array([1.0, -7.5, 12.2]), np.array([2.0, 3.3, -9.1])
    expected = reference.height(probe_x, probe_y)
    for ext in ("obj", "ply", "stl", "glb", "off"):
        path = tmp_path / f"ground.{ext}"
        trimesh.Trimesh(vertices, faces, process=False).export(path)
        terrain = load_terrain(path)
        assert not terrain.is_heightfield
        assert terrain.triangle_count == len(faces)
        assert np.abs(terrain.height(probe_x, probe_y) - expected).max() < 1e-3, ext
    # Y-up centimetres (as many DCC exports are): x, z, -y scaled by 100.
    yup = np.stack([vertices[:, 0], vertices[:, 2], -vertices[:, 1]], axis=1) * 100.0
    path = tmp_path / "yup_cm.obj"
    trimesh.Trimesh(yup, faces, process=False).export(path)
    terrain = load_terrain(path, up="+Y", scale=0.01)
    assert np.abs(terrain.height(probe_x, probe_y) - expected).max() < 1e-3


def test_heightfield_files_npz_npy_png(tmp_path):
    field = hills(1.0)
    save_npz(tmp_path / "h.npz", field)
    loaded = load_terrain(tmp_path / "h.npz")
    assert loaded.is_heightfield and loaded.heightfield.shape == field.shape
    assert np.abs(loaded.heightfield.heights - field.heights).max() < 1e-5
    assert loaded.heightfield.origin == field.origin
    doubled = load_terrain(tmp_path / "h.npz", scale=2.0)
    assert doubled.height(2 * 3.0, 2 * 4.0) == pytest.approx(2 * loaded.height(3.0, 4.0), abs=1e-5)
    assert loaded.heightfield.road is None
    cover = np.linspace(0.0, 1.0, field.heights.size).reshape(field.shape)
    save_npz(tmp_path / "r.npz", HeightField(field.heights, field.origin, field.spacing, cover))
    road = load_terrain(tmp_path / "r.npz", scale=2.0).heightfield.road
    assert np.abs(road - cover).max() <= 0.5 / 255 + 1e-12  # 8 bits
    np.savez(tmp_path / "bad.npz", heights=field.heights, origin=field.origin,
             spacing=field.spacing, road=np.full(field.shape, 2.0))
    with pytest.raises(FileFormatError, match=r"bad\.npz.*road.*between 0 and 1"):
        load_terrain(tmp_path / "bad.npz")
    np.savez(tmp_path / "bad2.npz", heights=field.heights, origin=field.origin,
             spacing=field.spacing, road=np.zeros(3))
    with pytest.raises(FileFormatError, match=r"road.*heights' shape"):
        load_terrain(tmp_path / "bad2.npz")

    np.save(tmp_path / "h.npy", field.heights)
    npy = load_terrain(tmp_path / "h.npy", spacing=0.5)
    assert npy.heightfield.extent[2] == pytest.approx(0.5 * (field.shape[1] - 1))

    ramp = np.tile(np.linspace(0, 65535, 11).astype(np.uint16), (5, 1))
    Image.fromarray(ramp).save(tmp_path / "h.png")
    png = load_terrain(tmp_path / "h.png", spacing=2.0, height_scale=5.0)
    assert png.height(0.0, 0.0) == pytest.approx(0.0)
    assert png.height(20.0, 4.0) == pytest.approx(5.0)
    assert png.height(10.0, 4.0) == pytest.approx(2.5, abs=1e-3)


def _message(path, **options) -> str:
    with pytest.raises(FileFormatError) as info:
        load_terrain(path, **options)
    return str(info.value)


def test_bad_terrain_files_give_clear_messages(tmp_path):
    missing = tmp_path / "nowhere.obj"
    assert _message(missing) == f"{missing}: terrain file not found"
    assert "unsupported terrain format '.dxf'" in _message(tmp_path / "ground.dxf")
    assert ".obj" in _message(tmp_path / "ground.dxf")

    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing here\n")
    assert "holds no triangles" in _message(empty)

    nan = tmp_path / "nan.obj"
    nan.write_text("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n")
    text = _message(nan)
    assert str(nan) in text and "vertices[1]" in text and "non-finite" in text

    flat = tmp_path / "degenerate.obj"
    flat.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    assert "zero area" in _message(flat)

    broken = tmp_path / "broken.glb"
    broken.write_bytes(b"glTF not really")
    assert _message(broken).startswith(f"{broken}: cannot read as a mesh")

    bad_npz = tmp_path / "bad.npz"
    np.savez(bad_npz, heights=np.zeros((4, 4)))
    assert f"{bad_npz}: origin: missing array" in _message(bad_npz)
    np.savez(bad_npz, heights=np.full((4, 4), np.inf), origin=[0, 0], spacing=[1, 1])
    assert "heights: non-finite height at row 0, column 0" in _message(bad_npz)
    np.savez(bad_npz, heights=np.zeros((4, 4)), origin=[0, 0], spacing=[0, 1])
    assert "spacing: grid spacing must be greater than zero" in _message(bad_npz)

    good = tmp_path / "good.npz"
    save_npz(good, hills())
    assert "terrain_options.scale: expected a number greater than zero" in _message(good, scale=-1)
    assert "terrain_options.sclae: unknown option" in _message(good, sclae=2)
    assert "terrain_options.up: a heightfield is always Z up" in _message(good, up="+Y")
    obj = tmp_path / "ok.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    assert "terrain_options.up: expected one of +Z, +Y, -Y" in _message(obj, up="Z")


def test_neighbours_cross_every_shared_edge():
    terrain = Terrain.from_heightfield(HeightField(np.zeros((4, 5)), (0.0, 0.0), (1.0, 1.0)))
    ptr, idx = terrain.neighbours
    counts = np.diff(ptr)
    # Interior triangles have 3 neighbours; edges and corners fewer; every pair symmetric.
    assert counts.max() == 3 and counts.min() >= 1
    pairs = {(a, b) for a in range(terrain.triangle_count) for b in idx[ptr[a]:ptr[a + 1]]}
    assert all((b, a) in pairs for a, b in pairs)
    assert len(pairs) == 2 * (3 * terrain.triangle_count - (2 * (3 + 4))) // 2
    # Per edge: the triangle across shares exactly that edge's two vertices.
    across = terrain.edge_neighbours
    faces = terrain.faces
    for t in range(terrain.triangle_count):
        for e in range(3):
            if across[t, e] >= 0:
                shared = {faces[t, e], faces[t, (e + 1) % 3]}
                assert shared <= set(faces[across[t, e]])
    assert (across >= 0).sum() == len(pairs)


def test_an_edge_shared_by_three_triangles_is_marked_for_the_lists():
    # A fin standing on the shared diagonal of two ground triangles.
    vertices = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 1.0]], float)
    faces = np.array([[0, 1, 2], [0, 2, 3], [0, 2, 4]])
    terrain = Terrain(vertices, faces)
    across = terrain.edge_neighbours
    assert across[0, 2] == -2 and across[1, 0] == -2 and across[2, 0] == -2
    ptr, idx, edge = terrain.adjacency
    assert sorted(idx[ptr[0]:ptr[1]][edge[ptr[0]:ptr[1]] == 2]) == [1, 2]
    # The contact walk crosses it: a wheel rolling along the fin, seeded on the ground
    # beside it, climbs onto the fin's peak (1 m up) exactly.
    from realtime.terrain.footprint import MISS, settle, walk_wheel, workspace

    terrain = Terrain(vertices * [10.0, 10.0, 1.0], faces)
    ptr, idx, edge = terrain.adjacency
    seeds = terrain.cast_down_ids(np.array([5.5]), np.array([5.0]))
    assert seeds[0] in (0, 1)
    stamp, stack, reached, mark = terrain.walk_scratch(1)
    best = np.array([MISS, 0.0, 0.0, 0.0])
    f = np.sqrt(0.5)
    verts, cand = workspace()
    count, ready = walk_wheel(terrain.triangles, terrain.edge_neighbours, ptr, idx, edge,
                              seeds.reshape(1, -1), 0, 5.0, 5.0, f, f, 0.3, 0.1, 1e-3, stamp,
                              stack, reached, mark + 1, verts, cand)
    assert count == 3 and ready == 3
    settle(verts, cand, ready, 0.3, 0.1, best)
    assert best[0] == pytest.approx(1.3, abs=1e-9)


def test_shipped_terrains_load_and_are_big_enough():
    from realtime import load_scene

    default = load_scene(ROOT / "scenes" / "default").terrain
    rough = load_scene(ROOT / "scenes" / "rough").terrain
    assert max(default.triangle_count, rough.triangle_count) >= 200_000
    for path in (ROOT / "scenes/default/terrain/hills.npz",
                 ROOT / "scenes/rough/terrain/course.npz"):
        assert path.stat().st_size < 3_000_000
    # The rough course has what its scene promises: 30 degree slopes and a 12 cm kerb.
    field = rough.heightfield
    gy, gx = np.gradient(field.heights, *field.spacing[::-1])
    slope = np.degrees(np.arctan(np.hypot(gx, gy)))
    assert 28.0 < slope[field.heights > 0.5].max() < 31.0
    step = rough.height(0.0, 28.05) - rough.height(0.0, 27.85)
    assert step == pytest.approx(0.12, abs=0.01)
    assert np.allclose(rough_course().heights, field.heights, atol=1e-5)


def test_contact_walk_gives_the_same_answer_when_its_scratch_overflows():
    """More triangles under a wheel than the scratch holds are settled in parts: a 4-slot
    scratch gives the answer of the normal one on a fine, bumpy mesh (walk and grid)."""
    from realtime.terrain.footprint import (
        MISS,
        grid_wheel,
        listed_wheel,
        settle,
        walk_wheel,
        workspace,
    )

    field = rough_course()
    terrain = Terrain.from_heightfield(field)
    ptr, idx, edge = terrain.adjacency
    rng = np.random.default_rng(7)
    small = workspace(4)
    for _ in range(40):
        x, y = rng.uniform(-5.0, 5.0), rng.uniform(8.0, 50.0)
        a = rng.uniform(-np.pi, np.pi)
        fx, fy = -np.sin(a), np.cos(a)
        seeds = terrain.cast_down_ids(np.array([x]), np.array([y]))
        answers = []
        for work in (workspace(), small):
            stamp, stack, reached, mark = terrain.walk_scratch(1)
            best = np.array([MISS, 0.0, 0.0, 0.0])
            count, ready = walk_wheel(terrain.triangles, terrain.edge_neighbours, ptr, idx,
                                      edge, seeds.reshape(1, -1), 0, x, y, fx, fy, 0.5, 0.15,
                                      1e-3, stamp, stack, reached, mark + 1, *work)
            overflowed = ready < 0
            if overflowed:
                listed_wheel(terrain.triangles, reached, count, x, y, fx, fy, 0.5, 0.15, *work,
                             best)
            else:
                settle(*work, ready, 0.5, 0.15, best)
            answers.append(best.copy())
            grid = np.array([MISS, 0.0, 0.0, 0.0])
            grid_wheel(field.heights, *field.origin, *field.spacing, x, y, fx, fy, 0.5, 0.15,
                       *work, grid)
            answers.append(grid)
        assert overflowed  # the small scratch did
        assert np.ptp([a[0] for a in answers]) < 1e-12


def test_a_few_points_get_the_heights_the_array_path_gives_bit_for_bit(monkeypatch):
    """``HeightField.height`` answers a few points (the live car's probes) in plain floats:
    the same bits and mask as the array path, on grid lines, edges, corners and off it."""
    import realtime.terrain.heightfield as heightfield

    field = rough_course()
    x0, y0, x1, y1 = field.extent
    rng = np.random.default_rng(7)
    cases = [(np.array([x0, x1, x1 + 1e-10, x0 - 1e-8]), np.array([y0, y1, y1, y0])),
             (np.array(0.5 * (x0 + x1)), np.array(0.5 * (y0 + y1)))]
    for n in (1, 2, 3, 30, heightfield.SMALL):
        for _ in range(40):
            x, y = rng.uniform(x0 - 3, x1 + 3, n), rng.uniform(y0 - 3, y1 + 3, n)
            x[: n // 2] = np.round(x[: n // 2])  # on grid lines
            cases.append((x, y))
    few = [field.height(x, y) for x, y in cases]
    monkeypatch.setattr(heightfield, "SMALL", -1)  # the array path for every size
    for (x, y), (z, inside) in zip(cases, few, strict=True):
        z_all, inside_all = field.height(x, y)
        assert z.shape == z_all.shape == np.shape(x)
        assert np.array_equal(z, z_all) and np.array_equal(inside, inside_all)
    assert any(not inside.all() for _, inside in few) and any(inside.all() for _, inside in few)
