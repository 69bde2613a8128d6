"""Ground stage invariants on real terrains: contact, orientation, suspension, edges."""

from __future__ import annotations

import numpy as np
import pytest

from realtime.model.rig import Rig
from realtime.model.transforms import body_angles
from realtime.solver.ground import flat_ground, ground_detect, ground_stage
from realtime.solver.reference_ground import REFERENCE_METHODS, reference_ground_detect
from realtime.solver.rigarrays import RigArrays
from realtime.terrain import HeightField, Terrain
from realtime.terrain.clearance import wheel_clearance
from realtime.terrain.procedural import rough_course

SINK = 0.005
FLOAT = 0.01


def stage(arrays, x, y, psi, terrain, method, **options):
    """The ground stage by ``method``: production (grid, mesh) or a reference finder."""
    if method in REFERENCE_METHODS:
        return reference_ground_detect(arrays, x, y, psi, terrain, method=method, **options)[0]
    return ground_stage(arrays, x, y, psi, terrain, method=method, **options)


def rigs() -> RigArrays:
    sedan = Rig()
    van = Rig(name="van").with_dimensions(wheelbase=3.4, track_front=1.7, track_rear=1.66,
                                          wheel_radius_front=0.36, wheel_radius_rear=0.4,
                                          wheel_width_front=0.24, wheel_width_rear=0.28,
                                          suspension_travel=0.15)
    kart = Rig(name="kart").with_dimensions(wheelbase=1.1, track_front=0.9, track_rear=0.95,
                                            wheel_radius_front=0.13, wheel_radius_rear=0.14,
                                            wheel_width_front=0.12, wheel_width_rear=0.18,
                                            suspension_travel=0.0)
    return RigArrays.from_rigs([sedan, van, kart])


def plane(slope_x: float, slope_y: float, size: float = 40.0) -> Terrain:
    n = 21
    g = np.linspace(-size / 2, size / 2, n)
    gx, gy = np.meshgrid(g, g)
    heights = gx * slope_x + gy * slope_y + 3.0
    return Terrain.from_heightfield(HeightField(heights, (g[0], g[0]), (g[1] - g[0],) * 2))


def drives(v: int, f: int, y0: float, y1: float, seed: int = 0):
    """(V, F) weaving drives along +Y at different x."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, f)
    y = y0 + (y1 - y0) * t[None]
    x = np.stack([rng.uniform(-6, 6) + 2.5 * np.sin(2 * np.pi * (t + rng.uniform()))
                  for _ in range(v)])
    psi = -np.arctan2(np.gradient(x, axis=1), np.gradient(y, axis=1))
    return x, np.broadcast_to(y, x.shape).copy(), psi


def check_contact(terrain, arrays: RigArrays, pose, psi, method="auto"):
    forward = np.stack([-np.sin(psi), np.cos(psi)], axis=-1)[:, :, None, :]
    forward = np.broadcast_to(forward, pose.wheel_center.shape[:-1] + (2,))
    sink, gap = wheel_clearance(terrain, pose.wheel_center, forward,
                                arrays.wheel_radius[:, None, :],
                                arrays.wheel_width[:, None, :] / 2, method=method)
    travel = arrays.suspension_travel[:, None, None]
    free = (np.abs(pose.suspension) < travel - 1e-6) & ~pose.off_terrain
    return sink, gap, free


def test_flat_terrain_changes_nothing():
    arrays = rigs()
    x, y, psi = drives(3, 40, -10, 10)
    flat = flat_ground(arrays, x, y, psi)
    terrain = plane(0.0, 0.0)
    for method in ("grid", "mesh", "sampled", "adaptive"):
        pose = stage(arrays, x, y, psi - 0.0, terrain, method)
        lifted = flat.wheel_center + np.array([0.0, 0.0, 3.0])
        assert np.abs(pose.wheel_center - lifted).max() < 1e-3, method
        assert np.abs(pose.position - flat.position - [0, 0, 3.0]).max() < 1e-3
        assert np.abs(pose.rotation - flat.rotation).max() < 1e-6
        assert np.abs(pose.suspension).max() < 1e-3
        assert not pose.off_terrain.any()
    assert np.array_equal(ground_stage(arrays, x, y, psi, None).wheel_center, flat.wheel_center)


@pytest.mark.parametrize("method", ["grid", "mesh"])
def test_tilted_plane_gives_pitch_roll_and_keeps_heading(method):
    # Equal tyre widths front and rear: a wider tyre on a side slope rests on its uphill
    # edge higher up (the upright-disc model), which is a real pitch, not an error.
    base = rigs()
    arrays = RigArrays.from_rigs([
        Rig(), Rig().with_dimensions(wheel_radius_front=0.3, wheel_radius_rear=0.4,
                                     track_front=1.5, track_rear=1.7, wheelbase=3.6),
    ])
    assert base.count == 3
    tilt = np.radians(10.0)
    x, y, psi = drives(2, 30, -5, 5, seed=2)
    # Tilted about X (rises towards +Y): facing +Y the nose is up by the tilt.
    pose = ground_stage(arrays, x, y, np.zeros_like(psi), plane(0.0, np.tan(tilt)), method=method)
    heading, pitch, roll = body_angles(pose.rotation)
    assert np.degrees(np.abs(pitch - tilt)).max() < 0.1
    assert np.degrees(np.abs(roll)).max() < 0.1
    # Tilted about Y (falls towards +X): the right side is down, roll > 0.
    pose = ground_stage(arrays, x, y, np.zeros_like(psi), plane(-np.tan(tilt), 0.0), method=method)
    heading, pitch, roll = body_angles(pose.rotation)
    assert np.degrees(np.abs(roll - tilt)).max() < 0.1
    assert np.degrees(np.abs(pitch)).max() < 0.1
    # Any heading: seen from above it is the zero rig's, and the chassis is on the plane.
    pose = ground_stage(arrays, x, y, psi, plane(0.12, -0.15), method=method)
    heading, pitch, roll = body_angles(pose.rotation)
    wrapped = np.angle(np.exp(1j * (heading - psi)))
    assert np.degrees(np.abs(wrapped)).max() < 0.01
    normal = np.array([-0.12, 0.15, 1.0]) / np.linalg.norm([-0.12, 0.15, 1.0])
    angle = np.degrees(np.arccos(np.clip(pose.rotation[..., :, 2] @ normal, -1, 1)))
    assert angle.max() < 0.1
    assert np.allclose(pose.position[..., :2], np.stack([x, y], axis=-1))


@pytest.fixture(scope="module")
def course() -> Terrain:
    # The kerbs, bumps and ramp of the rough course (y 5..58), all of its detail.
    field = rough_course()
    rows = slice(150, 681)
    sub = HeightField(field.heights[rows], (field.origin[0], field.origin[1] + 150 * 0.1),
                      field.spacing)
    return Terrain.from_heightfield(sub)


@pytest.mark.parametrize("method", ["grid", "mesh"])
def test_no_wheel_sinks_on_bumps_kerbs_and_ramp(course, method):
    arrays = rigs()
    x, y, psi = drives(3, 400, 6.0, 52.0, seed=5)
    yaw = np.zeros(x.shape + (4,))
    pose = ground_stage(arrays, x, y, psi, course, method=method, wheel_yaw=yaw)
    sink, gap, free = check_contact(course, arrays, pose, psi)
    assert np.all(np.isfinite(pose.wheel_center))
    assert not pose.off_terrain.any()
    assert sink.max() <= SINK, f"a wheel sinks {sink.max() * 1000:.1f} mm"
    assert gap[free].max() <= FLOAT, f"a free wheel floats {gap[free].max() * 1000:.1f} mm"
    assert free.mean() > 0.5  # most wheels work their suspension, so the float check bites
    assert np.abs(pose.suspension).max() <= arrays.suspension_travel.max() + 1e-9


def test_brute_force_sampling_does_sink_into_kerbs(course):
    """The clearance check can fail: a sparse brute-force footprint sinks into kerbs."""
    arrays = rigs()
    x, y, psi = drives(3, 400, 6.0, 52.0, seed=5)
    pose = stage(arrays, x, y, psi, course, "sampled", samples=(5, 2))
    sink, _, _ = check_contact(course, arrays, pose, psi)
    assert sink.max() > 2 * SINK


def test_mesh_and_heightfield_ground_agree(course):
    arrays = rigs()
    x, y, psi = drives(3, 120, 6.0, 52.0, seed=9)
    grid = ground_stage(arrays, x, y, psi, course, method="grid")
    mesh, stats = ground_detect(arrays, x, y, psi, course, method="mesh")
    assert stats.embree_calls == 1 and stats.rays == 3 * 120 * 4 * 6
    assert np.abs(grid.wheel_center - mesh.wheel_center).max() < 1e-3
    assert np.abs(grid.suspension - mesh.suspension).max() < 1e-3
    assert np.abs(grid.rotation - mesh.rotation).max() < 1e-3


def test_steered_footprint_follows_the_wheel(course):
    arrays = RigArrays.from_rigs([Rig()])
    f = 200
    y = np.linspace(20.0, 40.0, f)[None]
    x = np.full_like(y, -2.0)
    psi = np.zeros_like(y)
    yaw = np.zeros((1, f, 4))
    yaw[..., :2] = np.radians(30.0)
    pose = ground_stage(arrays, x, y, psi, course, wheel_yaw=yaw)
    wheel_dir = np.stack([-np.sin(psi[..., None] + yaw), np.cos(psi[..., None] + yaw)], -1)
    sink, _ = wheel_clearance(course, pose.wheel_center, wheel_dir, arrays.wheel_radius[:, None],
                              arrays.wheel_width[:, None] / 2)
    assert sink.max() <= SINK


def test_compression_past_travel_lifts_the_body_instead_of_sinking():
    arrays = RigArrays.from_rigs([Rig()])
    travel = float(arrays.suspension_travel[0])
    heights = np.zeros((81, 81))
    heights[41:46, 43:47] = 0.6  # a 60 cm block under the front-left wheel only
    terrain = Terrain.from_heightfield(HeightField(heights, (-20.0, -20.0), (0.5, 0.5)))
    x = np.array([[3.0]])
    y = np.array([[-1.4]])
    psi = np.array([[0.0]])
    pose = ground_stage(arrays, x, y, psi, terrain)
    fl = pose.wheel_center[0, 0, 0]
    assert fl[2] == pytest.approx(0.6 + arrays.wheel_radius[0, 0], abs=1e-3)
    assert pose.suspension[0, 0].max() == pytest.approx(travel)
    assert pose.position[0, 0, 2] > arrays.wheel_radius[0, 2]  # body lifted


def test_driving_off_the_edge_is_flagged_and_finite():
    arrays = rigs()
    terrain = plane(0.05, 0.1, size=20.0)  # x, y in [-10, 10]
    f = 120
    y = np.broadcast_to(np.linspace(0.0, 30.0, f), (3, f)).copy()
    x = np.array([[-2.0], [0.0], [9.7]]) + 0.0 * y
    psi = np.zeros_like(y)
    for method in ("grid", "mesh", "sampled", "adaptive"):
        pose = stage(arrays, x, y, psi, terrain, method)
        for a in (pose.position, pose.rotation, pose.wheel_center, pose.suspension, pose.contact):
            assert np.all(np.isfinite(a)), method
        off = pose.off_terrain
        assert not off[:2, 0].any() and off[:, -1].all()
        # The third vehicle's right wheels hang over the side edge from the start.
        assert off[2, 0].tolist() == [False, True, False, True]
        # Flagged wheels hold the last ground height (the zero plane is 4 m below): the
        # body only drops as its wheels roll over the edge, by less than a wheel radius.
        z = pose.position[..., 2]
        assert np.abs(np.diff(z, axis=1)).max() < arrays.wheel_radius.max()
        assert z[:, -1].min() > 3.0


@pytest.mark.parametrize("method", ["grid", "mesh"])
def test_held_frames_get_the_same_answer_as_solved_alone(course, method):
    """A hold (a frame posed exactly as the one before) reuses that frame's answer, and that
    is what solving it on its own gives: the fixed point lands on the same pose whether it
    starts from the frames before (warm start) or from the zero rig, within its tolerance."""
    arrays = rigs()
    x, y, psi = drives(3, 40, 10.0, 30.0, seed=3)
    for a in (x, y, psi):
        a[:, 10:25] = a[:, 10:11]  # every vehicle stops for 15 frames
    pose = ground_stage(arrays, x, y, psi, course, method=method)
    alone = ground_stage(arrays, x[:, 10:11], y[:, 10:11], psi[:, 10:11], course, method=method)
    for name in ("position", "rotation", "wheel_center", "suspension", "contact"):
        held = getattr(pose, name)[:, 10:25]
        assert np.array_equal(held, np.repeat(held[:, :1], 15, axis=1)), name
        assert np.abs(held - getattr(alone, name)).max() < 1e-4, name
    moving = ground_stage(arrays, x[:, 30:], y[:, 30:], psi[:, 30:], course, method=method)
    assert np.abs(pose.wheel_center[:, 30:] - moving.wheel_center).max() < 1e-4


def test_adaptive_refines_only_where_needed_and_beats_its_coarse_pattern(course):
    arrays = rigs()
    x, y, psi = drives(3, 120, 6.0, 52.0, seed=9)
    coarse, coarse_stats = reference_ground_detect(arrays, x, y, psi, course, method="sampled",
                                                   samples=(9, 3))
    pose, stats = reference_ground_detect(arrays, x, y, psi, course, method="adaptive")
    assert stats.method == "adaptive"
    assert stats.rays < 4 * coarse_stats.rays  # refinement is selective, not dense
    sink, _, _ = check_contact(course, arrays, pose, psi)
    coarse_sink, _, _ = check_contact(course, arrays, coarse, psi)
    assert sink.max() <= coarse_sink.max() + 1e-9
    x, y, psi = drives(3, 40, -10, 10)
    pose, stats = reference_ground_detect(arrays, x, y, psi, plane(0.0, 0.0), method="adaptive")
    assert stats.embree_calls == stats.rounds  # nothing to refine on a plane


def kerb_mesh(heights: tuple[float, ...], steps: tuple[float, ...]) -> Terrain:
    """A true mesh (no heightfield): strips along X at rising Y, each flat at its height, and
    vertical walls between them where the height changes (triangles seen edge-on from
    above, as a modelled kerb has)."""
    xs = np.linspace(-14.0, 14.0, 29)
    rows = [(-10.0, heights[0])]
    for y, (low, high) in zip(steps, zip(heights[:-1], heights[1:], strict=True), strict=True):
        rows += [(y, low), (y, high)]
    rows.append((30.0, heights[-1]))
    vertices = np.array([(x, y, z) for y, z in rows for x in xs])
    k = len(xs)
    faces = []
    for i in range(len(rows) - 1):
        for j in range(k - 1):
            a, b, c, d = i * k + j, i * k + j + 1, (i + 1) * k + j + 1, (i + 1) * k + j
            faces += [(a, b, c), (a, c, d)]
    return Terrain(vertices, np.array(faces))


def test_mesh_walk_climbs_vertical_kerbs():
    """The walk crosses the walls of a modelled kerb (edge-on from above) to reach its top,
    so wheels climbing up and dropping off kerbs never sink into them."""
    terrain = kerb_mesh((0.0, 0.12, 0.2, 0.05), (0.0, 6.0, 12.0))
    assert np.isnan(terrain.triangles[:, 9]).sum() > 0  # walls present
    arrays = rigs()
    x, y, psi = drives(3, 300, -6.0, 20.0, seed=4)
    pose = ground_stage(arrays, x, y, psi, terrain, method="mesh")
    sink, gap, free = check_contact(terrain, arrays, pose, psi, method="mesh")
    assert not pose.off_terrain.any()
    assert sink.max() <= SINK, f"a wheel sinks {sink.max() * 1000:.1f} mm"
    assert gap[free].max() <= FLOAT
    # Standing on the top of each kerb: wheel centre at kerb height plus radius.
    top = pose.wheel_center[..., 2] - arrays.wheel_radius[:, None]
    assert np.isclose(top, 0.12, atol=1e-6).any() and np.isclose(top, 0.2, atol=1e-6).any()


def test_production_ground_has_only_the_exact_methods():
    arrays = rigs()
    x, y, psi = drives(3, 5, -1, 1)
    with pytest.raises(ValueError, match="reference_ground"):
        ground_detect(arrays, x, y, psi, plane(0.0, 0.0), method="sampled")
    with pytest.raises(ValueError, match="expected one of"):
        reference_ground_detect(arrays, x, y, psi, plane(0.0, 0.0), method="mesh")
