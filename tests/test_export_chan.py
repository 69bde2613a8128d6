""".chan export: files per node, header, rebuilt transforms equal Motion in both up axes."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_export_common import (
    assert_transforms_close,
    from_y_up,
    motion_world,
    synthetic_scene,
)

from realtime.errors import RealtimeError
from realtime.export.chan import read_chan, write_chan
from realtime.export.nodes import euler_xyz_matrix
from realtime.model.transforms import compose


@pytest.fixture(scope="module")
def scene():
    return synthetic_scene(count=2, frames=30)


def rebuild(folder, up: str) -> dict[str, np.ndarray]:
    """World transforms from the .chan files and the manifest's parents, back in Z up."""
    manifest = json.loads((folder / "export.json").read_text())
    local, parent = {}, {}
    for entry in manifest["nodes"]:
        rows = read_chan(folder / entry["file"])
        m = compose(euler_xyz_matrix(np.radians(rows[:, 4:7])), rows[:, 1:4])
        local[entry["node"]] = from_y_up(m) if up == "y" else m
        parent[entry["node"]] = entry["parent"]
    world = {}
    for name in local:  # the manifest lists parents first
        world[name] = local[name] if parent[name] is None else world[parent[name]] @ local[name]
    return world


@pytest.mark.parametrize("up", ["y", "z"])
@pytest.mark.parametrize("space", ["local", "world"])
def test_rebuilt_transforms_match_motion(tmp_path, scene, up, space):
    out = tmp_path / "chan"
    files = write_chan(scene, out, up=up, space=space)
    assert all(f.exists() for f in files)
    assert (out / "car_0" / "wheel_FL_spin.chan").exists()
    manifest = json.loads((out / "export.json").read_text())
    assert manifest["rotation_order"] == "XYZ" and manifest["fps"] == scene.fps
    world = rebuild(out, up)
    for vehicle in scene.vehicles:
        for name, want in motion_world(vehicle.motion).items():
            assert_transforms_close(world[name], want, f"chan {up} {space} {name}")


def test_header_states_rotation_order_and_frames(tmp_path, scene):
    write_chan(scene, tmp_path / "c")
    text = (tmp_path / "c" / "car_1" / "body.chan").read_text().splitlines()
    assert text[0].startswith("# car_1/body: relative to car_1")
    assert any("rotation order XYZ" in line for line in text if line.startswith("#"))
    rows = read_chan(tmp_path / "c" / "car_1" / "body.chan")
    assert np.array_equal(rows[:, 0], scene.frames)


def test_header_can_be_left_out(tmp_path, scene):
    write_chan(scene, tmp_path / "c", header=False)
    text = (tmp_path / "c" / "car_0" / "body.chan").read_text()
    assert "#" not in text
    first = text.splitlines()[0].split()
    assert len(first) == 7 and int(first[0]) == scene.first_frame


def test_spin_channel_is_continuous(tmp_path, scene):
    write_chan(scene, tmp_path / "c")
    rx = read_chan(tmp_path / "c" / "car_0" / "wheel_RL_spin.chan")[:, 4]
    spin = scene.vehicles[0].motion.wheel_spin[:, 2]
    assert np.allclose(rx, -np.degrees(spin), atol=1e-5)
    assert np.allclose(read_chan(tmp_path / "c" / "car_0" / "wheel_RL_spin.chan")[:, 1:4], 0)


def test_re_export_replaces_files_in_place(tmp_path, scene):
    out = tmp_path / "c"
    write_chan(scene, out)
    keep = out / "notes.txt"
    keep.write_text("mine")
    before = (out / "car_0" / "car_0.chan").read_text()
    write_chan(scene, out, up="z")
    assert (out / "car_0" / "car_0.chan").read_text() != before
    assert keep.read_text() == "mine"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_bad_options_and_targets(tmp_path, scene):
    with pytest.raises(RealtimeError, match="--up"):
        write_chan(scene, tmp_path / "c", up="x")
    with pytest.raises(RealtimeError, match="folder"):
        write_chan(scene, tmp_path / "c.chan")
    (tmp_path / "file").write_text("x")
    with pytest.raises(RealtimeError, match="is a file"):
        write_chan(scene, tmp_path / "file")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]
