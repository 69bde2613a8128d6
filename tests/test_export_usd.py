"""USD export: stage metadata, read-back through pxr, shared meshes, wheel spin axis."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Usd, UsdGeom
from test_export_common import (
    POS_TOL,
    assert_transforms_close,
    motion_world,
    synthetic_scene,
)

from realtime.errors import RealtimeError
from realtime.export.usd import prim_name, write_usd


@pytest.fixture(scope="module")
def scene():
    return synthetic_scene(count=2, frames=48)


@pytest.fixture(scope="module", params=[".usda", ".usdc"])
def stage(request, scene, tmp_path_factory):
    path = tmp_path_factory.mktemp("usd") / f"cars{request.param}"
    assert write_usd(scene, path) == [path]
    return Usd.Stage.Open(str(path))


def usd_world(stage: Usd.Stage, path: str, frames) -> np.ndarray:
    """(len(frames), 4, 4) world transforms, column-vector convention like Motion."""
    xf = UsdGeom.Xformable(stage.GetPrimAtPath(path))
    assert xf, f"no prim {path}"
    return np.stack([np.array(xf.ComputeLocalToWorldTransform(Usd.TimeCode(float(f)))).T
                     for f in frames])


def prim_path(name: str) -> str:
    vehicle, _, rest = name.partition("/")
    return "/World/" + prim_name(vehicle) + ("/" + rest if rest else "")


def test_stage_metadata(stage, scene):
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == scene.fps
    assert stage.GetFramesPerSecond() == scene.fps
    assert stage.GetStartTimeCode() == scene.first_frame
    assert stage.GetEndTimeCode() == scene.last_frame
    assert stage.GetDefaultPrim().GetPath() == "/World"
    assert stage.GetDefaultPrim().GetCustomData()["fps"] == scene.fps
    vehicle = stage.GetPrimAtPath(prim_path(scene.vehicles[0].name))
    assert Usd.ModelAPI(vehicle).IsModel()  # a valid model hierarchy: assembly > component


def test_round_trip_matches_motion(stage, scene):
    frames = scene.frames[[0, len(scene.frames) // 2, -1]]
    index = [0, len(scene.frames) // 2, len(scene.frames) - 1]
    for vehicle in scene.vehicles:
        for name, want in motion_world(vehicle.motion).items():
            got = usd_world(stage, prim_path(name), frames)
            assert_transforms_close(got, want[index], f"usd {name}")


def test_samples_every_frame_and_no_matrix_ops(stage, scene):
    prim = stage.GetPrimAtPath(prim_path(f"{scene.vehicles[0].name}/wheel_FL/spin"))
    ops = UsdGeom.Xformable(prim).GetOrderedXformOps()
    assert [op.GetOpType() for op in ops] == [UsdGeom.XformOp.TypeRotateXYZ]
    times = ops[0].GetTimeSamples()
    assert np.array_equal(times, scene.frames)
    # the spin angle keeps growing (no 360 jumps): the wheel rolls forward, rx decreases
    rx = np.array([ops[0].Get(t)[0] for t in times])
    assert (np.diff(rx) < 0).all() and rx[0] - rx[-1] > 360


def test_constant_ops_have_no_curves(stage, scene):
    """A rear wheel never steers: its pivot rotation is a default value, not samples."""
    prim = stage.GetPrimAtPath(prim_path(f"{scene.vehicles[0].name}/wheel_RL"))
    translate, rotate = UsdGeom.Xformable(prim).GetOrderedXformOps()
    assert rotate.GetNumTimeSamples() == 0 and tuple(rotate.Get()) == (0.0, 0.0, 0.0)
    assert translate.GetNumTimeSamples() == len(scene.frames)  # suspension moves it


def test_wheel_spins_about_its_own_axle(stage, scene):
    vehicle = scene.vehicles[0]
    frames = scene.frames
    pivot = usd_world(stage, prim_path(f"{vehicle.name}/wheel_FL"), frames)
    spin = usd_world(stage, prim_path(f"{vehicle.name}/wheel_FL/spin"), frames)
    rel = np.linalg.inv(pivot) @ spin
    assert np.allclose(rel[:, :3, 3], 0.0, atol=POS_TOL)  # centre fixed
    assert np.allclose(rel[:, :3, 0], [1, 0, 0], atol=1e-6)  # axle kept
    root = usd_world(stage, prim_path(vehicle.name), frames)
    centre = (np.linalg.inv(root) @ spin)[:, :3, 3]
    want = (np.linalg.inv(vehicle.motion.chassis) @ vehicle.motion.wheels[:, 0])[:, :3, 3]
    assert np.allclose(centre, want, atol=POS_TOL)


def test_meshes_are_shared_and_composed(stage, scene):
    a, b = (prim_path(f"{v.name}/body/mesh") for v in scene.vehicles)
    mesh_a = UsdGeom.Mesh(stage.GetPrimAtPath(a))
    mesh_b = UsdGeom.Mesh(stage.GetPrimAtPath(b))
    points = np.array(mesh_a.GetPointsAttr().Get())
    assert np.allclose(points, np.asarray(scene.vehicles[0].body.vertices), atol=1e-6)
    assert np.array_equal(points, np.array(mesh_b.GetPointsAttr().Get()))
    assert len(mesh_a.GetFaceVertexIndicesAttr().Get()) == 3 * len(scene.vehicles[0].body.faces)
    color = mesh_a.GetDisplayColorAttr().Get()[0]
    assert np.allclose(color, scene.vehicles[0].color, atol=1e-6)
    # the prototypes are a class: not drawn themselves
    drawn = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    assert all(str(p.GetPath()).startswith("/World/") for p in drawn)
    assert len(drawn) == 5 * len(scene.vehicles)


def test_usd_needs_a_usd_suffix(tmp_path, scene):
    with pytest.raises(RealtimeError, match=r"\.usda, \.usdc or \.usd"):
        write_usd(scene, tmp_path / "cars.abc")
    assert list(tmp_path.iterdir()) == []
