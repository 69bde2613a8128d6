"""Export test support (synthetic motion, independent readers) and the node hierarchy's tests.

The synthetic motion follows the Motion contract by construction: a car on a circle over
a bumpy ground, body with secondary motion, steered and spinning wheels, fast enough
that a wheel turns more than half a turn between frames and the heading wraps past 180.
"""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path

import numpy as np
import pytest
import trimesh

from realtime.errors import RealtimeError
from realtime.export.bake import ExportScene, VehicleExport, slice_motion
from realtime.export.nodes import (
    Z_TO_Y_UP,
    continuous_quaternions,
    euler_xyz,
    euler_xyz_matrix,
    matrix_to_quaternion,
    quaternion_to_matrix,
    to_y_up,
    vehicle_nodes,
    world_transforms,
)
from realtime.model.conventions import WHEEL_NAMES
from realtime.model.frame_range import parse_frame_range
from realtime.model.motion import Motion
from realtime.model.transforms import compose, rot_x, rot_y, rot_z

POS_TOL = 1e-4  # m
ANG_TOL = math.radians(1e-3)  # rad
WHEEL_REST = np.array([[-0.8, 2.7, 0.0], [0.8, 2.7, 0.0], [-0.8, 0.0, 0.0], [0.8, 0.0, 0.0]])


def synthetic_motion(name: str = "car", frames: int = 48, fps: float = 24.0,
                     radius: float = 30.0, speed: float = 40.0, phase: float = 0.0) -> Motion:
    """A vehicle circling left at ``speed`` m/s on bumpy ground, per the Motion contract."""
    t = np.arange(frames) / fps
    angle = phase + speed * t / radius
    psi = angle  # heading 0 faces +Y; circling counter-clockwise about the origin
    xy = np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=-1)
    ground_pitch = 0.05 * np.sin(3.0 * t)
    ground_roll = 0.04 * np.cos(2.0 * t)
    z = 0.33 + 0.5 * np.sin(0.7 * t)
    chassis_r = rot_z(psi) @ rot_x(ground_pitch) @ rot_y(ground_roll)
    chassis = compose(chassis_r, np.column_stack([xy, z]))
    secondary = np.stack([0.02 * np.sin(5 * t), 0.03 * np.cos(4 * t), 0.01 * np.sin(t)], -1)
    centre = np.array([0.0, 1.35, 0.25])
    sec_r = rot_z(secondary[:, 2]) @ rot_x(secondary[:, 0]) @ rot_y(secondary[:, 1])
    to_centre = compose(np.broadcast_to(np.eye(3), (frames, 3, 3)), np.tile(centre, (frames, 1)))
    from_centre = compose(np.broadcast_to(np.eye(3), (frames, 3, 3)), np.tile(-centre, (frames, 1)))
    body = chassis @ to_centre @ compose(sec_r, np.zeros((frames, 3))) @ from_centre
    steer = np.full(frames, math.atan(2.7 / radius))
    wheel_steer = np.stack([steer * 1.05, steer * 0.95, 0 * steer, 0 * steer], -1)
    spin = (speed / 0.33) * t[:, None] * np.array([0.97, 1.03, 0.98, 1.02])
    suspension = 0.04 * np.sin(4 * t[:, None] + np.arange(4))
    centres = WHEEL_REST[None] + suspension[..., None] * np.array([0.0, 0.0, 1.0])
    local = compose(rot_z(wheel_steer) @ rot_x(-spin), centres)
    wheels = chassis[:, None] @ local
    zeros = np.zeros(frames)
    return Motion(
        name=name, fps=fps, time=t, chassis=chassis, body=body, wheels=wheels,
        heading=psi, speed=np.full(frames, speed), accel=zeros, curvature=zeros + 1 / radius,
        steer=steer, wheel_steer=wheel_steer, wheel_spin=spin, suspension=suspension,
        secondary=secondary, intent_xy=xy, intent_heading=psi, zero_xy=xy,
        limit_flags=np.zeros(frames, dtype=int), contact=centres * 0,
        off_terrain=np.zeros((frames, 4), dtype=bool), wheel_rest=WHEEL_REST.copy(),
    )


def box_and_wheels() -> tuple[trimesh.Trimesh, tuple[trimesh.Trimesh, ...]]:
    """Test-only stand-in geometry: a body box and four tyres in hub frames (axle +X)."""
    body = trimesh.creation.box(extents=(1.8, 4.4, 1.2))
    body.apply_translation((0.0, 1.35, 0.5))
    tyre = trimesh.creation.cylinder(radius=0.33, height=0.22, sections=24)
    tyre.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, (0, 1, 0)))
    return body, tuple(tyre.copy() for _ in range(4))


def synthetic_scene(count: int = 2, frames: int = 48, meshes: bool = True) -> ExportScene:
    body, wheels = box_and_wheels()
    vehicles = tuple(
        VehicleExport(
            motion=synthetic_motion(f"car_{i}", frames=frames, phase=i * 1.1, radius=20 + 7 * i),
            body=body if meshes else None,
            wheels=wheels if meshes else (),
            color=(0.2 + 0.3 * i % 1, 0.4, 0.7),
        )
        for i in range(count)
    )
    return ExportScene(name="synthetic", fps=24.0, vehicles=vehicles, source="tests")


def motion_world(motion: Motion) -> dict[str, np.ndarray]:
    """What the export must reproduce: (F, 4, 4) world transform per node name."""
    out = {motion.name: motion.chassis, f"{motion.name}/body": motion.body}
    for w, label in enumerate(WHEEL_NAMES):
        out[f"{motion.name}/wheel_{label}/spin"] = motion.wheels[:, w]
    return out


def assert_transforms_close(got: np.ndarray, want: np.ndarray, what: str) -> None:
    """Positions within POS_TOL metres and rotations within ANG_TOL radians."""
    dpos = np.linalg.norm(got[..., :3, 3] - want[..., :3, 3], axis=-1).max()
    rel = np.swapaxes(want[..., :3, :3], -1, -2) @ got[..., :3, :3]
    cos = np.clip((np.trace(rel, axis1=-2, axis2=-1) - 1) / 2, -1, 1)
    dang = np.arccos(cos).max()
    assert dpos < POS_TOL, f"{what}: position off by {dpos:.3g} m"
    assert dang < ANG_TOL, f"{what}: rotation off by {math.degrees(dang):.3g} deg"


# -- An independent glTF reader: parses JSON and binary chunks with NumPy only. ----------

COMPONENTS = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def read_gltf(path: Path) -> tuple[dict, bytes]:
    """The JSON document and the binary buffer of a .glb, or a .gltf and its .bin."""
    raw = Path(path).read_bytes()
    if raw[:4] == b"glTF":
        version, _length = struct.unpack_from("<II", raw, 4)
        assert version == 2
        json_len, json_type = struct.unpack_from("<II", raw, 12)
        assert json_type == 0x4E4F534A
        doc = json.loads(raw[20:20 + json_len])
        bin_len, bin_type = struct.unpack_from("<II", raw, 20 + json_len)
        assert bin_type == 0x004E4942
        start = 28 + json_len
        return doc, raw[start:start + bin_len]
    doc = json.loads(raw)
    return doc, (Path(path).parent / doc["buffers"][0]["uri"]).read_bytes()


def accessor_array(doc: dict, blob: bytes, index: int) -> np.ndarray:
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = COMPONENTS[acc["componentType"]]
    width = WIDTH[acc["type"]]
    offset = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    data = np.frombuffer(blob, dtype=dtype, count=acc["count"] * width, offset=offset)
    return data.reshape(acc["count"], width).astype(float)


def gltf_channels(doc: dict, blob: bytes) -> dict[tuple[int, str], tuple[np.ndarray, np.ndarray]]:
    """(node, path) -> (key times, key values) of the first animation."""
    out = {}
    animation = doc["animations"][0]
    for channel in animation["channels"]:
        sampler = animation["samplers"][channel["sampler"]]
        assert sampler["interpolation"] == "LINEAR"
        out[channel["target"]["node"], channel["target"]["path"]] = (
            accessor_array(doc, blob, sampler["input"])[:, 0],
            accessor_array(doc, blob, sampler["output"]),
        )
    return out


def gltf_world_transforms(doc: dict, blob: bytes) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Frame times and (F, 4, 4) Y-up world transforms per node name at those times, from TRS.

    Frame times are the coarsest key grid; channels with extra keys between frames are
    read at the keys that fall on frame times.
    """
    nodes = doc["nodes"]
    channels = gltf_channels(doc, blob)
    times = min((t for t, _ in channels.values()), key=len)
    count = len(times)

    def at_frames(key: tuple[int, str], default: list[float]) -> np.ndarray:
        if key not in channels:
            return np.tile(default, (count, 1))
        keys, values = channels[key]
        index = np.searchsorted(keys, times - 1e-6)
        assert np.allclose(keys[index], times, atol=1e-6), f"node {key}: no key at a frame"
        return values[index]

    local = {}
    for i, node in enumerate(nodes):
        assert "matrix" not in node, f"node {node['name']} uses matrix"
        assert (i, "scale") not in channels
        t = at_frames((i, "translation"), node.get("translation", [0, 0, 0]))
        r = at_frames((i, "rotation"), node.get("rotation", [0, 0, 0, 1]))
        local[i] = compose(quaternion_to_matrix(r), t)
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    world: dict[int, np.ndarray] = {}

    def resolve(i: int) -> np.ndarray:
        if i not in world:
            world[i] = local[i] if i not in parent else resolve(parent[i]) @ local[i]
        return world[i]

    return times, {nodes[i]["name"]: resolve(i) for i in range(len(nodes))}


def from_y_up(m: np.ndarray) -> np.ndarray:
    c = np.eye(4)
    c[:3, :3] = Z_TO_Y_UP
    return c.T @ m @ c


# -- Tests of the node hierarchy itself. ----------------------------------------------------


def test_hierarchy_composes_back_to_motion():
    motion = synthetic_motion()
    nodes = vehicle_nodes(motion)
    names = [n.name for n in nodes]
    assert names[:2] == ["car", "car/body"]
    assert "car/wheel_RR/spin" in names and len(nodes) == 10
    world = world_transforms(nodes)
    for name, want in motion_world(motion).items():
        assert_transforms_close(world[name], want, name)


def test_pivot_steers_about_up_and_spin_turns_about_axle_only():
    motion = synthetic_motion()
    nodes = {n.name: n for n in vehicle_nodes(motion)}
    pivot = nodes["car/wheel_FL"].local
    spin = nodes["car/wheel_FL/spin"].local
    # the pivot keeps the chassis up axis: a pure rotation about Z
    assert np.allclose(pivot[:, :3, 2], [0, 0, 1], atol=1e-12)
    assert np.allclose(np.arctan2(pivot[:, 1, 0], pivot[:, 0, 0]), motion.wheel_steer[:, 0])
    # the spin node has no translation and keeps its local +X (the axle)
    assert np.allclose(spin[:, :3, 3], 0.0)
    assert np.allclose(spin[:, :3, 0], [1, 0, 0], atol=1e-12)
    # its Euler X angle follows the accumulated spin, even past half a turn per frame
    assert np.abs(np.diff(motion.wheel_spin[:, 0])).max() > math.pi
    rx = np.radians(nodes["car/wheel_FL/spin"].euler_deg()[:, 0])
    assert np.allclose(rx, -motion.wheel_spin[:, 0], atol=1e-9)


def test_euler_and_quaternion_round_trip():
    rng = np.random.default_rng(3)
    angles = rng.uniform(-1.4, 1.4, size=(200, 3))
    r = euler_xyz_matrix(angles)
    assert np.allclose(euler_xyz(r), angles, atol=1e-9)
    q = matrix_to_quaternion(r)
    assert np.allclose(quaternion_to_matrix(q), r, atol=1e-12)
    flipped = q * np.where(rng.random(200) < 0.5, -1.0, 1.0)[:, None]
    smooth = continuous_quaternions(flipped)
    assert np.allclose(quaternion_to_matrix(smooth), r, atol=1e-12)
    steps = np.einsum("ij,ij->i", smooth[1:], smooth[:-1])
    assert (steps >= 0).all()


def test_heading_unwraps_past_half_turn():
    motion = synthetic_motion(frames=200, speed=30.0, radius=20.0)
    root = vehicle_nodes(motion)[0]
    rz = root.euler_deg()[:, 2]
    assert rz.max() - rz.min() > 360.0  # more than a full lap, one continuous curve
    assert np.abs(np.diff(rz)).max() < 10.0


def test_y_up_conversion_maps_up_to_y():
    m = compose(rot_z(np.array([0.5])), np.array([[1.0, 2.0, 3.0]]))
    y = to_y_up(m)[0]
    assert np.allclose(y[:3, 3], [1.0, 3.0, -2.0])
    # a yaw about world Z is a rotation about Y in the Y-up world: Y axis is kept
    assert np.allclose(y[:3, 1], [0, 1, 0])


def test_frame_range_parsing_and_slicing():
    assert parse_frame_range(None, 10) == range(0, 10)
    assert parse_frame_range("2-5", 10) == range(2, 6)
    assert parse_frame_range("7", 10) == range(7, 8)
    for bad in ("5-2", "0-10", "x", "-1-3"):
        with pytest.raises(RealtimeError, match="--frames"):
            parse_frame_range(bad, 10)
    part = slice_motion(synthetic_motion(frames=20), 4, 9)
    assert part.frame_count == 5 and part.wheels.shape == (5, 4, 4, 4)
    assert part.wheel_rest.shape == (4, 3)


def test_empty_export_is_refused():
    with pytest.raises(RealtimeError, match="nothing to export"):
        ExportScene(name="x", fps=24.0, vehicles=())
    empty = slice_motion(synthetic_motion(frames=10), 3, 3)
    with pytest.raises(RealtimeError, match="nothing to export"):
        ExportScene(name="x", fps=24.0, vehicles=(VehicleExport(empty),))
