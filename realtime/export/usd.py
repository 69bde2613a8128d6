"""USD export (.usda, .usdc or .usd) of baked vehicle motion, written with Pixar's usd-core.

Layout (``upAxis = "Z"``, ``metersPerUnit = 1``, ``timeCodesPerSecond = framesPerSecond =
fps``, start/end time codes = the exported frame range, time code = frame number)::

    /World                          defaultPrim; customData holds fps, frame range, source
      /World/<vehicle>              Xform: translate + rotateXYZ time samples (chassis)
        body                        Xform (secondary motion), with child Mesh "mesh"
        wheel_FL                    Xform: steer pivot (wheel centre, steer about Z)
          spin                      Xform: rotateXYZ (spin about the axle, X), Mesh "mesh"
      /World/terrain                static Mesh (with --terrain)
    /Prototypes                     class prim: each car model's meshes, once

Vehicle meshes reference their model's prototype, so vehicles sharing a model share its
points; each vehicle overrides ``primvars:displayColor``. Rotations are ``rotateXYZ`` in
degrees (X first, then Y, then Z) with continuous angles, so a spinning wheel's curve
keeps growing and interpolates the right way between frames.
"""

from __future__ import annotations

import errno
from pathlib import Path
from typing import Any

import numpy as np
from pxr import Gf, Sdf, Tf, Usd, UsdGeom, Vt

from realtime.errors import RealtimeError
from realtime.export.bake import ExportScene, vertex_colors
from realtime.export.nodes import NodeTrack, is_constant, vehicle_nodes
from realtime.model.atomic import atomic_files, check_target, write_atomic

SUFFIXES = (".usda", ".usdc", ".usd")
TYRE_COLOR = (0.06, 0.06, 0.06)
TERRAIN_COLOR = (0.42, 0.48, 0.36)


def write_usd(scene: ExportScene, path: str | Path) -> list[Path]:
    """Write ``scene`` as a USD layer at ``path``; return the files written."""
    path = Path(path)
    if path.suffix.lower() not in SUFFIXES:
        raise RealtimeError(f"{path}: --out for USD must end in .usda, .usdc or .usd")
    check_target(path)  # before the stage is built
    stage = build_stage(scene)
    layer = stage.GetRootLayer()  # the stage owns the layer: keep both
    if path.suffix.lower() == ".usda":  # text: the one atomic writer writes the bytes
        write_atomic(path, layer.ExportToString())
        return [path]
    with atomic_files(path) as (tmp,):
        _export(layer, tmp)
    return [path]


def _export(layer: Sdf.Layer, tmp: Path) -> None:
    """USD writes a binary (crate) layer itself; a failed write (a full disk) becomes one
    OSError naming the first cause, not USD's error per buffer it could not flush."""
    try:
        written = layer.Export(str(tmp))
    except Tf.ErrorException as exc:
        raise OSError(errno.EIO, _first_cause(exc)) from None
    if not written:
        raise OSError(errno.EIO, "USD could not write the layer")


def _first_cause(exc: Tf.ErrorException) -> str:
    """The message of USD's first error (``Error in '...' at line N ... : 'message'``)."""
    first = str(exc.args[0]) if exc.args else str(exc)
    first = first.strip().splitlines()[0] if first.strip() else "USD error"
    _, _, message = first.rpartition(" : ")
    message = message.strip().strip("'") or first
    for prefix in ("Error occurred writing file: ",):
        message = message.removeprefix(prefix)
    return message[:200]


def prim_name(name: str) -> str:
    """A valid USD prim name for a vehicle name (``city car`` becomes ``city_car``)."""
    return Tf.MakeValidIdentifier(name)


def build_stage(scene: ExportScene) -> Usd.Stage:
    """An in-memory stage holding ``scene``."""
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(scene.fps)
    stage.SetFramesPerSecond(scene.fps)
    stage.SetStartTimeCode(scene.first_frame)
    stage.SetEndTimeCode(scene.last_frame)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    Usd.ModelAPI(world.GetPrim()).SetKind("assembly")  # vehicles below are components
    world.GetPrim().SetCustomData({k: v for k, v in scene.metadata().items() if v is not None})
    stage.GetRootLayer().documentation = (
        f"Baked vehicle motion of scene {scene.name!r}, frames "
        f"{scene.first_frame}-{scene.last_frame} at {scene.fps:g} fps"
    )
    used = set()
    for vehicle in scene.vehicles:
        usd_name = prim_name(vehicle.name)
        if usd_name in used:
            raise RealtimeError(f"vehicle {vehicle.name!r}: USD prim name {usd_name} is taken")
        used.add(usd_name)
    prototypes = _Prototypes(stage)
    samples: list[tuple[Sdf.Path, np.ndarray]] = []
    for vehicle in scene.vehicles:
        base = Sdf.Path("/World").AppendChild(prim_name(vehicle.name))
        for node in vehicle_nodes(vehicle.motion):
            parts = [p for p in node.name[len(vehicle.name):].split("/") if p]
            path = base
            for part in parts:
                path = path.AppendChild(part)
            samples += _define_xform(stage, path, node)
            if node.part == "body" and vehicle.body is not None:
                proto = prototypes.get(vehicle.body, f"{vehicle.name}_body")
                _reference_mesh(stage, path.AppendChild("mesh"), proto,
                                None if proto in prototypes.colored else vehicle.color)
            elif node.part == "spin" and vehicle.wheels:
                proto = prototypes.get(vehicle.wheels[node.wheel],
                                       f"{vehicle.name}_{parts[0]}")
                _reference_mesh(stage, path.AppendChild("mesh"), proto,
                                None if proto in prototypes.colored else TYRE_COLOR)
    if scene.has_terrain:
        terrain = _define_mesh(stage, Sdf.Path("/World/terrain"), scene.terrain_vertices,
                               scene.terrain_faces)
        terrain.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(*TERRAIN_COLOR)]))
    frames = [float(f) for f in scene.frames]
    layer = stage.GetRootLayer()
    with Sdf.ChangeBlock():
        for attr_path, values in samples:
            rows = values.tolist()
            for frame, row in zip(frames, rows, strict=True):
                layer.SetTimeSample(attr_path, frame, Gf.Vec3d(*row))
    return stage


def _define_xform(stage: Usd.Stage, path: Sdf.Path, node: NodeTrack
                  ) -> list[tuple[Sdf.Path, np.ndarray]]:
    """Define an Xform prim with its ops; return (attribute path, per-frame values).

    Below the vehicle root, an op whose value never changes gets a default value instead
    of time samples (a rear wheel's steer, for one), so animators see only live curves.
    """
    xform = UsdGeom.Xform.Define(stage, path)
    ops = []
    if node.part != "spin":
        translate = xform.AddTranslateOp(precision=UsdGeom.XformOp.PrecisionDouble)
        ops.append((translate, node.translation("z")))
    rotate = xform.AddRotateXYZOp(precision=UsdGeom.XformOp.PrecisionDouble)
    ops.append((rotate, node.euler_deg("z")))
    if node.part == "root":
        Usd.ModelAPI(xform.GetPrim()).SetKind("component")
    out = []
    for op, values in ops:
        if node.part != "root" and is_constant(values):
            op.Set(Gf.Vec3d(*values[0].tolist()))
        else:
            out.append((op.GetAttr().GetPath(), values))
    return out


class _Prototypes:
    """Each distinct mesh once, under a class prim that is never drawn itself."""

    def __init__(self, stage: Usd.Stage) -> None:
        self.stage = stage
        self.root = Sdf.Path("/Prototypes")
        self.paths: dict[int, Sdf.Path] = {}
        self.keep: list[Any] = []
        self.colored: set[Sdf.Path] = set()
        stage.CreateClassPrim(self.root)

    def get(self, mesh: Any, label: str) -> Sdf.Path:
        key = id(mesh)
        if key not in self.paths:
            self.keep.append(mesh)
            path = self.root.AppendChild(f"mesh_{len(self.paths)}_{prim_name(label)}")
            usd_mesh = _define_mesh(self.stage, path, np.asarray(mesh.vertices),
                                    np.asarray(mesh.faces))
            colors = vertex_colors(mesh)
            if colors is not None:
                usd_mesh.CreateDisplayColorPrimvar(UsdGeom.Tokens.vertex).Set(
                    Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(colors[:, :3], np.float32)))
                self.colored.add(path)
            self.paths[key] = path
        return self.paths[key]


def _define_mesh(stage: Usd.Stage, path: Sdf.Path, vertices: np.ndarray,
                 faces: np.ndarray) -> UsdGeom.Mesh:
    if len(vertices) == 0 or len(faces) == 0:
        raise RealtimeError(f"{path}: mesh has no triangles")
    mesh = UsdGeom.Mesh.Define(stage, path)
    points = np.ascontiguousarray(vertices, dtype=np.float32)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(faces), 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(
        Vt.IntArray.FromNumpy(np.ascontiguousarray(faces, dtype=np.int32).reshape(-1))
    )
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([points.min(0), points.max(0)])))
    return mesh


def _reference_mesh(stage: Usd.Stage, path: Sdf.Path, proto: Sdf.Path,
                    color: tuple[float, ...] | None) -> None:
    """A vehicle's mesh prim: the prototype by reference, with its colour if it has none."""
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.GetPrim().GetReferences().AddInternalReference(proto)
    if color is not None:
        mesh.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(*color[:3])]))
