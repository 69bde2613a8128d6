"""The default scene through ``run.py export``: real solver, real car models, real readers."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from pxr import Usd, UsdGeom
from test_export_common import (
    accessor_array,
    assert_transforms_close,
    from_y_up,
    gltf_world_transforms,
    motion_world,
    read_gltf,
)
from test_export_gltf import ROOT, errors_of, validate

import realtime
from realtime.cli import main
from realtime.export.usd import prim_name
from realtime.model.scene import load_scene

SCENE = ROOT / "scenes" / "default"


@pytest.fixture(scope="module")
def solved():
    scene = load_scene(SCENE)
    motions = realtime.solve_many(scene.rigs, scene.keys, terrain=scene.terrain, fps=scene.fps,
                                  names=[t.name for t in scene.tracks])
    return scene, motions


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    folder = tmp_path_factory.mktemp("default")
    outs = {name: folder / name for name in ("cars.glb", "cars.gltf", "cars.usdc", "chan")}
    for name, out in outs.items():
        fmt = ["--format", "chan"] if name == "chan" else []
        assert main(["export", str(SCENE), "--out", str(out), *fmt]) == 0
    return outs


def sample_frames(count: int) -> list[int]:
    return [0, count // 2, count - 1]


@pytest.mark.parametrize("name", ["cars.glb", "cars.gltf"])
def test_default_scene_gltf_is_valid(exports, name):
    report = validate(exports[name])
    assert report["issues"]["numErrors"] == 0, errors_of(report)
    assert report["info"]["totalTriangleCount"] > 10_000  # the car models, not stand-ins


@pytest.mark.parametrize("name", ["cars.glb", "cars.gltf"])
def test_default_scene_gltf_round_trip(exports, solved, name):
    scene, motions = solved
    doc, blob = read_gltf(exports[name])
    times, world = gltf_world_transforms(doc, blob)
    assert len(times) == motions[0].frame_count  # the solved range: on until all rest
    frames = sample_frames(len(times))
    for motion in motions:
        for node, want in motion_world(motion).items():
            assert_transforms_close(from_y_up(world[node][frames]), want[frames], node)


def test_default_scene_usd_round_trip(exports, solved):
    scene, motions = solved
    stage = Usd.Stage.Open(str(exports["cars.usdc"]))
    assert stage.GetEndTimeCode() == motions[0].frame_count - 1
    frames = sample_frames(motions[0].frame_count)
    for motion in motions:
        for node, want in motion_world(motion).items():
            vehicle, _, rest = node.partition("/")
            path = f"/World/{prim_name(vehicle)}" + (f"/{rest}" if rest else "")
            xf = UsdGeom.Xformable(stage.GetPrimAtPath(path))
            got = np.stack([np.array(xf.ComputeLocalToWorldTransform(Usd.TimeCode(f))).T
                            for f in frames])
            assert_transforms_close(got, want[frames], f"usd {node}")


def test_default_scene_chan_has_every_node(exports, solved):
    _, motions = solved
    manifest = json.loads((exports["chan"] / "export.json").read_text())
    assert len(manifest["nodes"]) == 10 * len(motions)
    assert all((exports["chan"] / n["file"]).is_file() for n in manifest["nodes"])


def test_frame_range_exports_those_frames(tmp_path, solved):
    scene, motions = solved
    out = tmp_path / "part.glb"
    assert main(["export", str(SCENE), "--out", str(out), "--frames", "40-90",
                 "--vehicle", "bus", "--vehicle", "sedan"]) == 0
    doc, blob = read_gltf(out)
    times, world = gltf_world_transforms(doc, blob)
    assert np.allclose(times * scene.fps, np.arange(40, 91), atol=1e-3)
    assert doc["asset"]["extras"]["frame_start"] == 40
    assert {n["name"] for n in doc["nodes"] if "/" not in n["name"]} == {"bus", "sedan"}
    bus = next(m for m in motions if m.name == "bus")
    assert_transforms_close(from_y_up(world["bus/body"][[0, -1]]), bus.body[[40, 90]], "bus")


def test_csv_is_the_solve_table_for_the_range(tmp_path):
    full, part = tmp_path / "solve.csv", tmp_path / "part.csv"
    assert main(["solve", str(SCENE), "--out", str(full)]) == 0
    assert main(["export", str(SCENE), "--out", str(part), "--frames", "5-10"]) == 0
    with full.open(newline="") as a, part.open(newline="") as b:
        whole, rows = list(csv.reader(a)), list(csv.reader(b))
    assert rows[0] == whole[0]  # the same columns as run.py solve
    frame = whole[0].index("frame")
    want = [r for r in whole[1:] if 5 <= int(r[frame]) <= 10]
    assert rows[1:] == want and len(want) == 6 * 5


def test_chan_agrees_with_the_channel_table(exports, solved):
    """The .chan spin and steer values are the solve table's spin and steer channels."""
    from realtime.export.chan import read_chan
    from realtime.export.csv import motion_channels

    _, motions = solved
    sedan = next(m for m in motions if m.name == "sedan")
    table = motion_channels(sedan)
    folder = exports["chan"] / "sedan"
    spin = read_chan(folder / "wheel_FR_spin.chan")[:, 4]
    assert np.allclose(spin, -table["spin_fr_deg"], atol=1e-5)
    # the steer pivot turns about up (Y in the default Y-up chan files)
    steer = read_chan(folder / "wheel_FL.chan")[:, 5]
    assert np.allclose(steer, table["steer_fl_deg"], atol=1e-5)


def test_terrain_is_exported_when_asked(tmp_path, solved):
    """The scene's terrain mesh lands in glTF and USD with --terrain, and only then."""
    scene, _ = solved
    terrain = scene.terrain
    assert terrain is not None, "the default scene is expected to have a terrain"
    glb, usd = tmp_path / "hills.glb", tmp_path / "hills.usdc"
    for out in (glb, usd):
        assert main(["export", str(SCENE), "--out", str(out), "--terrain",
                     "--frames", "0-2", "--vehicle", "bus"]) == 0
    report = validate(glb)
    assert report["issues"]["numErrors"] == 0, errors_of(report)
    doc, blob = read_gltf(glb)
    node = next(n for n in doc["nodes"] if n["name"] == "terrain")
    prim = doc["meshes"][node["mesh"]]["primitives"][0]
    assert doc["accessors"][prim["indices"]]["count"] == 3 * terrain.triangle_count
    heights = accessor_array(doc, blob, prim["attributes"]["POSITION"])[:, 1]  # Y up
    assert np.isclose(heights.max(), terrain.vertices[:, 2].max(), atol=1e-4)
    stage = Usd.Stage.Open(str(usd))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/terrain"))
    assert len(mesh.GetPointsAttr().Get()) == len(terrain.vertices)
    plain = tmp_path / "plain.glb"
    assert main(["export", str(SCENE), "--out", str(plain), "--frames", "0-1",
                 "--vehicle", "bus"]) == 0
    assert all(n["name"] != "terrain" for n in read_gltf(plain)[0]["nodes"])


def test_placeholder_geometry_on_request(tmp_path):
    """--placeholder swaps the rig's car model for geometry sized from the rig alone."""
    bounds = {}
    for flag in ([], ["--placeholder"]):
        out = tmp_path / f"cars{len(flag)}.glb"
        assert main(["export", str(SCENE), "--out", str(out), "--frames", "0-1",
                     "--vehicle", "sedan", *flag]) == 0
        assert validate(out)["issues"]["numErrors"] == 0
        doc, _ = read_gltf(out)
        body = next(n for n in doc["nodes"] if n["name"] == "sedan/body")
        accessor = doc["accessors"][doc["meshes"][body["mesh"]]["primitives"][0]
                                    ["attributes"]["POSITION"]]
        bounds[bool(flag)] = np.array([accessor["min"], accessor["max"]])
    assert not np.allclose(bounds[True], bounds[False], atol=1e-3)
