"""glTF export: Khronos validator, independent read-back, axis conversion, wheel spin axis."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import trimesh
from test_export_common import (
    POS_TOL,
    assert_transforms_close,
    from_y_up,
    gltf_channels,
    gltf_world_transforms,
    motion_world,
    read_gltf,
    synthetic_scene,
)

from realtime.errors import RealtimeError
from realtime.export.gltf import write_gltf

ROOT = Path(__file__).resolve().parents[1]
VALIDATOR = ROOT / "tools" / "gltf-validator"


def validate(path: Path) -> dict:
    """The Khronos glTF Validator's report for ``path`` (run through Node)."""
    node = shutil.which("node")
    assert node, "Node.js is needed to run the glTF validator (apt-get install nodejs)"
    assert (VALIDATOR / "node_modules" / "gltf-validator").is_dir(), (
        "glTF validator not installed: run `npm ci --prefix tools/gltf-validator`"
    )
    proc = subprocess.run([node, str(VALIDATOR / "validate.js"), str(path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode in (0, 1), proc.stderr
    return json.loads(proc.stdout)


def errors_of(report: dict) -> list[dict]:
    return [m for m in report["issues"]["messages"] if m["severity"] == 0]


@pytest.fixture(scope="module")
def scene():
    return synthetic_scene(count=2, frames=48)


@pytest.fixture(scope="module", params=[".glb", ".gltf"])
def exported(request, scene, tmp_path_factory):
    path = tmp_path_factory.mktemp("gltf") / f"cars{request.param}"
    files = write_gltf(scene, path)
    return path, files


def test_validator_reports_zero_errors(exported):
    path, _ = exported
    report = validate(path)
    assert report["issues"]["numErrors"] == 0, errors_of(report)
    assert report["info"]["animationCount"] == 1
    assert report["info"]["totalTriangleCount"] > 0


def test_validator_catches_a_broken_file(tmp_path, scene):
    """The check can fail: a matrix on an animated node and a bad accessor are errors."""
    path = tmp_path / "broken.gltf"
    write_gltf(scene, path)
    doc = json.loads(path.read_text())
    doc["nodes"][0]["matrix"] = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
    doc["accessors"][0]["count"] += 1000
    path.write_text(json.dumps(doc))
    codes = {m["code"] for m in errors_of(validate(path))}
    assert "ANIMATION_CHANNEL_TARGET_NODE_MATRIX" in codes, codes
    assert any("ACCESSOR" in c or "BUFFER" in c for c in codes), codes


def test_round_trip_matches_motion(exported, scene):
    path, files = exported
    assert files[0] == path and all(f.exists() for f in files)
    doc, blob = read_gltf(path)
    times, world = gltf_world_transforms(doc, blob)
    assert np.allclose(times, scene.times, atol=1e-6)
    assert doc["asset"]["extras"]["fps"] == scene.fps
    assert doc["asset"]["extras"]["frame_end"] == scene.last_frame
    frames = [0, len(times) // 2, len(times) - 1]
    for vehicle in scene.vehicles:
        for name, want in motion_world(vehicle.motion).items():
            got = from_y_up(world[name][frames])
            assert_transforms_close(got, want[frames], f"{path.name} {name}")


def test_y_up_world_has_ground_in_xz(exported, scene):
    """In the file the world is Y-up: the vehicles' height is on Y, their circle on X/Z."""
    doc, blob = read_gltf(exported[0])
    _, world = gltf_world_transforms(doc, blob)
    for vehicle in scene.vehicles:
        pos = world[vehicle.name][:, :3, 3]
        want = vehicle.motion.chassis[:, :3, 3]
        assert np.allclose(pos[:, 1], want[:, 2], atol=POS_TOL)
        assert np.allclose(pos[:, 2], -want[:, 1], atol=POS_TOL)
        up = world[vehicle.name][:, :3, 1]  # the vehicle up axis is its local Y in the file
        assert (up[:, 1] > 0.9).all()


def test_static_pose_is_first_frame_for_trimesh(exported, scene):
    """trimesh (another reader) loads the static scene: it must show frame 0."""
    path, _ = exported
    loaded = trimesh.load(path, force="scene")
    for vehicle in scene.vehicles:
        for name, want in motion_world(vehicle.motion).items():
            matrix, _ = loaded.graph[name]
            assert_transforms_close(from_y_up(matrix)[None], want[:1], f"trimesh {name}")


def test_wheel_spins_about_its_own_axle(exported, scene):
    """Tyre vertices keep their distance to the axle and the tyre centre stays put."""
    doc, blob = read_gltf(exported[0])
    _, world = gltf_world_transforms(doc, blob)
    vehicle = scene.vehicles[0]
    tyre = np.asarray(vehicle.wheels[0].vertices)
    hom = np.c_[tyre, np.ones(len(tyre))]
    root = from_y_up(world[vehicle.name])
    spin = from_y_up(world[f"{vehicle.name}/wheel_FL/spin"])
    pivot = from_y_up(world[f"{vehicle.name}/wheel_FL"])
    # in the steer pivot's frame the tyre only turns about +X
    in_pivot = np.linalg.inv(pivot) @ spin @ hom.T  # (F, 4, V)
    assert np.allclose(in_pivot[:, 0], tyre[:, 0], atol=POS_TOL)
    radial = np.hypot(in_pivot[:, 1], in_pivot[:, 2])
    assert np.allclose(radial, np.hypot(tyre[:, 1], tyre[:, 2]), atol=POS_TOL)
    # and it really spins (vertices move), while its centre in the chassis frame is the hub
    assert np.abs(in_pivot[1, 1:3] - in_pivot[0, 1:3]).max() > 0.05
    centre = (np.linalg.inv(root) @ spin)[:, :3, 3]
    want = (np.linalg.inv(vehicle.motion.chassis) @ vehicle.motion.wheels[:, 0])[:, :3, 3]
    assert np.allclose(centre, want, atol=POS_TOL)


def test_fast_spin_gets_keys_between_frames(exported, scene):
    """Slerp takes the short way: keys a quarter turn apart at most keep the spin forward."""
    doc, blob = read_gltf(exported[0])
    channels = gltf_channels(doc, blob)
    names = [n["name"] for n in doc["nodes"]]
    spin_node = names.index(f"{scene.vehicles[0].name}/wheel_FL/spin")
    keys, quats = channels[spin_node, "rotation"]
    assert np.abs(np.diff(scene.vehicles[0].motion.wheel_spin[:, 0])).max() > np.pi
    assert len(keys) > len(scene.times)  # extra keys were needed and written
    steps = 2 * np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", quats[1:], quats[:-1])), 0, 1))
    assert steps.max() <= np.pi / 2 + 1e-4
    # each key's angle about the axle follows the spin, so the wheel turns one way only
    angle = 2 * np.arctan2(quats[:, 0], quats[:, 3])  # rotation about +X
    turn = np.angle(np.exp(1j * np.diff(angle)))
    assert (turn < 0).all()  # rolling forward is a negative rotation about +X
    # the body's keys stay one per frame; a rear wheel's pivot never steers: no curve
    body = names.index(f"{scene.vehicles[0].name}/body")
    assert len(channels[body, "rotation"][0]) == len(scene.times)
    rear = names.index(f"{scene.vehicles[0].name}/wheel_RL")
    assert (rear, "rotation") not in channels and (rear, "translation") in channels


def test_single_frame_export_is_valid(tmp_path):
    path = tmp_path / "one.glb"
    write_gltf(synthetic_scene(count=1, frames=1), path)
    report = validate(path)
    assert report["issues"]["numErrors"] == 0, errors_of(report)
    _, world = gltf_world_transforms(*read_gltf(path))
    assert world["car_0/body"].shape == (1, 4, 4)


def test_gltf_needs_a_gltf_suffix(tmp_path, scene):
    with pytest.raises(RealtimeError, match=r"\.glb or \.gltf"):
        write_gltf(scene, tmp_path / "cars.obj")
    assert list(tmp_path.iterdir()) == []
