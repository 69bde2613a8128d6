"""glTF 2.0 export (.glb or .gltf + .bin) of baked vehicle motion, written with pygltflib.

glTF is Y-up: every node transform ``M`` becomes ``C @ M @ C.T`` and every vertex
``C @ v`` with ``C`` mapping (x, y, z) to (x, z, -y), so the hierarchy composes exactly as
in our Z-up world. Animated nodes carry TRS (translation + rotation quaternion) channels,
one key per frame at ``t = frame / fps`` with LINEAR interpolation, never ``matrix``; their
static TRS is the first exported frame, so a viewer without animation shows that pose.
Wheels spinning faster than a quarter turn per frame get extra keys between frames so
slerp turns them forwards (see :func:`_spin_samples`).
Frame rate and frame range are recorded in ``asset.extras``.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import pygltflib as gl

from realtime.errors import RealtimeError
from realtime.export.bake import ExportScene, vertex_colors
from realtime.export.nodes import (
    NodeTrack,
    continuous_quaternions,
    euler_xyz_matrix,
    is_constant,
    matrix_to_quaternion,
    points_to_y_up,
    vehicle_nodes,
)
from realtime.model.atomic import atomic_files, check_target, glob_escape

FLOAT, UINT32 = 5126, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
TYRE_COLOR = (0.06, 0.06, 0.06, 1.0)
TERRAIN_COLOR = (0.42, 0.48, 0.36, 1.0)
GENERATOR = "realtime-vehicles export (pygltflib)"


def write_gltf(scene: ExportScene, path: str | Path) -> list[Path]:
    """Write ``scene`` to ``path`` (.glb, or .gltf with a .bin beside it); return the files.

    The ``.bin`` is named ``STEM.HASH.bin`` after its content, so a ``.gltf`` and the buffer
    it names always belong together, even when the export is killed halfway.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".glb", ".gltf"):
        raise RealtimeError(f"{path}: --out for glTF must end in .glb or .gltf")
    if suffix == ".glb":
        doc, blob = build_gltf(scene, bin_uri=None)
        doc.set_binary_blob(blob)
        with atomic_files(path) as (tmp,):
            tmp.write_bytes(b"".join(doc.save_to_bytes()))
        return [path]
    check_target(path)
    old_bins = _referenced_bins(path)
    stem = glob_escape(path.stem)
    for stray in [*path.parent.glob(f".{stem}.{'?' * 12}.{'?' * 8}.tmp.bin"),
                  *path.parent.glob(f"{stem}.{'?' * 12}.bin")]:
        if stray not in old_bins:  # left by a killed export: named by no .gltf
            stray.unlink(missing_ok=True)
    doc, blob = build_gltf(scene, bin_uri="")
    bin_path = path.with_name(f"{path.stem}.{hashlib.sha256(blob).hexdigest()[:12]}.bin")
    doc.buffers[0].uri = bin_path.name
    # The .bin has a name of its own (its content's hash), so the .gltf, renamed last, is
    # the one switch: a kill before it leaves the old pair, after it the new pair.
    with atomic_files(bin_path) as (tmp_bin,):
        tmp_bin.write_bytes(blob)
    try:
        with atomic_files(path) as (tmp_gltf,):
            tmp_gltf.write_text(doc.gltf_to_json(), encoding="utf-8")
    except BaseException:
        if bin_path not in old_bins:
            bin_path.unlink(missing_ok=True)
        raise
    for old in old_bins - {bin_path}:
        old.unlink(missing_ok=True)
    return [path, bin_path]


def _referenced_bins(path: Path) -> set[Path]:
    """The buffer files an earlier ``.gltf`` at ``path`` names, if they lie beside it."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        uris = [b.get("uri", "") for b in doc.get("buffers", [])]
    except (OSError, ValueError, AttributeError, TypeError):
        return set()
    found = set()
    for uri in uris:
        if isinstance(uri, str) and uri.endswith(".bin") and Path(uri).name == uri:
            found.add(path.with_name(uri))
    return found


class _Buffer:
    """One binary buffer growing view by view (4-byte aligned), with its accessors."""

    def __init__(self) -> None:
        self.chunks: list[bytes] = []
        self.size = 0
        self.views: list[gl.BufferView] = []
        self.accessors: list[gl.Accessor] = []

    def accessor(self, data: np.ndarray, kind: str, *, target: int | None = None,
                 bounds: bool = False, name: str | None = None) -> int:
        ctype = UINT32 if data.dtype.kind in "ui" else FLOAT
        array = np.ascontiguousarray(data, dtype=np.uint32 if ctype == UINT32 else np.float32)
        raw = array.tobytes()
        self.views.append(gl.BufferView(buffer=0, byteOffset=self.size, byteLength=len(raw),
                                        target=target))
        self.chunks.append(raw + b"\0" * (-len(raw) % 4))
        self.size += len(self.chunks[-1])
        flat = array.reshape(len(array), -1)
        accessor = gl.Accessor(bufferView=len(self.views) - 1, componentType=ctype,
                               count=len(array), type=kind, name=name)
        if bounds:
            accessor.min = [_number(v, ctype) for v in flat.min(axis=0)]
            accessor.max = [_number(v, ctype) for v in flat.max(axis=0)]
        else:
            accessor.min = None
            accessor.max = None
        self.accessors.append(accessor)
        return len(self.accessors) - 1

    def blob(self) -> bytes:
        return b"".join(self.chunks)


def _number(value: Any, ctype: int) -> float | int:
    return int(value) if ctype == UINT32 else float(value)


def build_gltf(scene: ExportScene, bin_uri: str | None) -> tuple[gl.GLTF2, bytes]:
    """The glTF document and its binary buffer for ``scene``."""
    buf = _Buffer()
    doc = gl.GLTF2(
        asset=gl.Asset(version="2.0", generator=GENERATOR, extras=scene.metadata()),
        scene=0,
    )
    materials = _Materials(doc)
    meshes = _Meshes(doc, buf)
    times = _Times(buf, scene.times)
    animation = gl.Animation(name=scene.name)
    roots: list[int] = []
    for vehicle in scene.vehicles:
        paint = (f"{vehicle.name}/paint", (*vehicle.color, 1.0), 0.3)
        tyre = ("tyre", TYRE_COLOR, 0.0)
        index: dict[str, int] = {}
        for node in vehicle_nodes(vehicle.motion):
            mesh = None
            if node.part == "body" and vehicle.body is not None:
                mesh = meshes.get(vehicle.body, materials, paint, f"{node.name}/mesh")
            elif node.part == "spin" and node.wheel is not None and vehicle.wheels:
                wheel_mesh = vehicle.wheels[node.wheel]
                mesh = meshes.get(wheel_mesh, materials, tyre, f"{node.name}/mesh")
            index[node.name] = _add_node(doc, buf, animation, node, times, mesh)
            if node.parent is None:
                roots.append(index[node.name])
            else:
                doc.nodes[index[node.parent]].children.append(index[node.name])
    if scene.has_terrain:
        material = materials.get("terrain", TERRAIN_COLOR, 0.0)
        mesh = meshes.from_arrays(scene.terrain_vertices, scene.terrain_faces, material,
                                  "terrain/mesh")
        doc.nodes.append(gl.Node(name="terrain", mesh=mesh))
        roots.append(len(doc.nodes) - 1)
    doc.scenes = [gl.Scene(name=scene.name, nodes=roots)]
    doc.animations = [animation]
    blob = buf.blob()
    doc.accessors = buf.accessors
    doc.bufferViews = buf.views
    doc.buffers = [gl.Buffer(byteLength=len(blob), uri=bin_uri)]
    return doc, blob


class _Times:
    """Sampler input accessors: the frame times, and finer grids for fast-spinning wheels."""

    def __init__(self, buf: _Buffer, times: np.ndarray) -> None:
        self.buf = buf
        self.times = np.asarray(times, dtype=float)
        self.index: dict[int, int] = {}

    def grid(self, sub: int) -> np.ndarray:
        """Frame times with ``sub - 1`` evenly spaced times between consecutive frames."""
        if sub == 1 or len(self.times) < 2:
            return self.times
        steps = np.linspace(0.0, 1.0, sub, endpoint=False)
        fine = (self.times[:-1, None] + np.diff(self.times)[:, None] * steps).reshape(-1)
        return np.append(fine, self.times[-1])

    def accessor(self, sub: int) -> int:
        if sub not in self.index:
            name = "time" if sub == 1 else f"time/{sub}"
            grid = self.grid(sub).astype(np.float32)
            self.index[sub] = self.buf.accessor(grid, "SCALAR", bounds=True, name=name)
        return self.index[sub]


def _spin_samples(node: NodeTrack, times: _Times) -> tuple[int, np.ndarray]:
    """Spin keys fine enough that slerp turns the right way between frames.

    Linear quaternion interpolation takes the short way round, so a wheel turning more
    than half a turn between frames would appear to spin backwards in between (and in
    motion blur). Keys are added between frames, angles interpolated linearly, so
    consecutive keys are at most a quarter turn apart; the frame keys stay exact.
    """
    angles = np.radians(node.euler_deg("y"))
    step = np.abs(np.diff(angles, axis=0)).max() if len(angles) > 1 else 0.0
    sub = max(1, int(np.ceil(step / (np.pi / 2) - 1e-9)))
    if sub == 1:
        return 1, node.quaternion("y")
    fine = np.empty(((len(angles) - 1) * sub + 1, 3))
    for axis in range(3):
        fine[:, axis] = np.interp(times.grid(sub), times.times, angles[:, axis])
    fine[::sub] = angles  # exact at frames
    return sub, continuous_quaternions(matrix_to_quaternion(euler_xyz_matrix(fine)))


def _add_node(doc: gl.GLTF2, buf: _Buffer, animation: gl.Animation, node: NodeTrack,
              times: _Times, mesh: int | None) -> int:
    """Append one node with its static first-frame TRS and its animation channels."""
    sub, quats = (1, node.quaternion("y")) if node.part != "spin" else _spin_samples(node, times)
    node_index = len(doc.nodes)
    gl_node = gl.Node(name=node.name, mesh=mesh, rotation=[float(v) for v in quats[0]])
    channels = [("rotation", quats, "VEC4", sub)]
    if node.part != "spin":  # spin nodes turn about their own centre: no translation
        translation = node.translation("y")
        gl_node.translation = [float(v) for v in translation[0]]
        channels.insert(0, ("translation", translation, "VEC3", 1))
    doc.nodes.append(gl_node)
    for path, values, kind, grid in channels:
        if node.part != "root" and is_constant(values):
            continue  # the static TRS holds it; the root's channels always carry the timeline
        output = buf.accessor(values, kind, name=f"{node.name}/{path}")
        animation.samplers.append(
            gl.AnimationSampler(input=times.accessor(grid), output=output,
                                interpolation="LINEAR")
        )
        animation.channels.append(
            gl.AnimationChannel(sampler=len(animation.samplers) - 1,
                                target=gl.AnimationChannelTarget(node=node_index, path=path))
        )
    return node_index


class _Materials:
    def __init__(self, doc: gl.GLTF2) -> None:
        self.doc = doc
        self.index: dict[str, int] = {}

    def get(self, name: str, color: tuple[float, ...], metallic: float) -> int:
        if name not in self.index:
            pbr = gl.PbrMetallicRoughness(baseColorFactor=[float(c) for c in color],
                                          metallicFactor=metallic, roughnessFactor=0.6)
            self.doc.materials.append(gl.Material(name=name, pbrMetallicRoughness=pbr))
            self.index[name] = len(self.doc.materials) - 1
        return self.index[name]


class _Meshes:
    """Meshes by identity: vehicles sharing a car model share its vertex data."""

    def __init__(self, doc: gl.GLTF2, buf: _Buffer) -> None:
        self.doc = doc
        self.buf = buf
        self.geometry: dict[int, tuple[int, int, int, int | None]] = {}
        self.keep: list[Any] = []  # keeps ids valid while the document is built

    def get(self, mesh: Any, materials: _Materials, fallback: tuple[str, tuple, float],
            name: str) -> int:
        """A node's mesh: vertex colours under a white material, else ``fallback``'s colour."""
        key = id(mesh)
        if key not in self.geometry:
            self.keep.append(mesh)
            self.geometry[key] = self._upload(
                np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces),
                np.asarray(mesh.vertex_normals, dtype=float), name, vertex_colors(mesh),
            )
        geometry = self.geometry[key]
        if geometry[3] is not None:
            material = materials.get("vertex_color", (1.0, 1.0, 1.0, 1.0), 0.0)
        else:
            material = materials.get(*fallback)
        return self._mesh(geometry, material, name)

    def from_arrays(self, vertices: np.ndarray, faces: np.ndarray, material: int,
                    name: str) -> int:
        """A mesh from raw arrays (the terrain), not shared."""
        import trimesh

        normals = trimesh.Trimesh(vertices, faces, process=False).vertex_normals
        return self._mesh(self._upload(vertices, faces, normals, name), material, name)

    def _upload(self, vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray,
                name: str, colors: np.ndarray | None = None) -> tuple[int, int, int, int | None]:
        if len(vertices) == 0 or len(faces) == 0:
            raise RealtimeError(f"{name}: mesh has no triangles")
        positions = points_to_y_up(vertices)
        normals = points_to_y_up(normals)
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        normals = np.where(length > 1e-9, normals / np.maximum(length, 1e-12), [0.0, 1.0, 0.0])
        pos = self.buf.accessor(positions, "VEC3", target=ARRAY_BUFFER, bounds=True)
        nrm = self.buf.accessor(normals, "VEC3", target=ARRAY_BUFFER)
        idx = self.buf.accessor(np.asarray(faces, dtype=np.uint32).reshape(-1), "SCALAR",
                                target=ELEMENT_ARRAY_BUFFER, bounds=True)
        col = None
        if colors is not None:
            col = self.buf.accessor(colors, "VEC4", target=ARRAY_BUFFER)
        return pos, nrm, idx, col

    def _mesh(self, geometry: tuple[int, int, int, int | None], material: int, name: str) -> int:
        pos, nrm, idx, col = geometry
        attributes = gl.Attributes(POSITION=pos, NORMAL=nrm, COLOR_0=col)
        primitive = gl.Primitive(attributes=attributes, indices=idx, material=material, mode=4)
        self.doc.meshes.append(gl.Mesh(name=name, primitives=[primitive]))
        return len(self.doc.meshes) - 1
