"""Failure modes: missing folder, read-only targets, empty takes, errors mid-write.

Each must give one clear message naming the path, and leave no file half-written: the
target keeps its old content and no temporary file is left beside it.
"""

from __future__ import annotations

import json

import pygltflib
import pytest
from test_export_common import synthetic_scene
from test_export_gltf import ROOT

from realtime.cli import main
from realtime.errors import RealtimeError
from realtime.export.chan import write_chan
from realtime.export.gltf import write_gltf
from realtime.export.usd import write_usd

WRITERS = {
    "cars.glb": write_gltf, "cars.gltf": write_gltf, "cars.usda": write_usd,
    "cars.usdc": write_usd, "chan": write_chan,
}


@pytest.fixture(scope="module")
def scene():
    return synthetic_scene(count=1, frames=6)


def listing(folder) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.mark.parametrize("name", sorted(WRITERS))
def test_missing_folder(tmp_path, scene, name):
    target = tmp_path / "missing" / name
    with pytest.raises(RealtimeError, match="does not exist") as err:
        WRITERS[name](scene, target)
    assert str(target.parent) in str(err.value)
    assert listing(tmp_path) == []


@pytest.mark.parametrize("name", ["cars.glb", "cars.gltf", "cars.usda", "cars.usdc"])
def test_read_only_file_is_kept(tmp_path, scene, name):
    target = tmp_path / name
    target.write_text("old")
    target.chmod(0o444)
    with pytest.raises(RealtimeError, match="read-only") as err:
        WRITERS[name](scene, target)
    assert str(target) in str(err.value)
    assert target.read_text() == "old"
    assert listing(tmp_path) == [name]


def test_read_only_gltf_keeps_its_pair(tmp_path, scene):
    """The .bin is written under a name of its own first; a .gltf that cannot be replaced
    leaves the old pair as it was and no new .bin beside it."""
    target = tmp_path / "cars.gltf"
    write_gltf(scene, target)
    before = listing(tmp_path)
    target.chmod(0o444)
    with pytest.raises(RealtimeError, match="cars.gltf: file is read-only"):
        write_gltf(synthetic_scene(count=2, frames=4), target)
    assert listing(tmp_path) == before


def test_read_only_chan_file_stops_the_whole_export(tmp_path, scene):
    out = tmp_path / "chan"
    write_chan(scene, out)
    before = {p: p.read_text() for p in out.rglob("*.chan")}
    locked = out / "car_0" / "wheel_FR.chan"
    locked.chmod(0o444)
    with pytest.raises(RealtimeError, match="read-only"):
        write_chan(scene, out, up="z")  # different values: any file moved would show
    assert {p: p.read_text() for p in out.rglob("*.chan")} == before
    assert [p.name for p in tmp_path.iterdir()] == ["chan"]


def test_error_while_writing_leaves_nothing(tmp_path, scene, monkeypatch):
    def broken(self, *args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(pygltflib.GLTF2, "gltf_to_json", broken)
    with pytest.raises(RealtimeError, match="cannot write: disk full; nothing was written"):
        write_gltf(scene, tmp_path / "cars.gltf")
    assert listing(tmp_path) == []


def test_empty_take_is_refused_by_the_command(tmp_path, capsys):
    scene_dir = tmp_path / "empty"
    scene_dir.mkdir()
    (scene_dir / "scene.toml").write_text('format = 1\nterrain = "flat"\ntake = "demo.take.json"\n')
    (scene_dir / "demo.take.json").write_text(json.dumps({"format": 1, "fps": 24, "tracks": []}))
    out = tmp_path / "out" / "cars.glb"
    out.parent.mkdir()
    assert main(["export", str(scene_dir), "--out", str(out)]) == 2
    message = capsys.readouterr().err.strip()
    assert "demo.take.json" in message and "tracks" in message and "\n" not in message
    assert listing(out.parent) == []


def test_command_reports_bad_arguments(tmp_path, capsys):
    scene_dir = ROOT / "scenes" / "default"
    assert main(["export", str(scene_dir), "--out", str(tmp_path / "cars.fbx")]) == 2
    assert "--format" in capsys.readouterr().err
    assert main(["export", str(scene_dir), "--out", str(tmp_path / "a.glb"),
                 "--frames", "50-10"]) == 2
    assert "--frames" in capsys.readouterr().err
    assert main(["export", str(scene_dir), "--out", str(tmp_path / "a.glb"),
                 "--vehicle", "tractor"]) == 2
    assert "tractor" in capsys.readouterr().err
    missing = tmp_path / "nowhere" / "a.usda"
    assert main(["export", str(scene_dir), "--out", str(missing)]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert listing(tmp_path) == []
