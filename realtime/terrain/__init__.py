"""Terrain loading: meshes (OBJ, glTF/GLB, PLY, STL, OFF) and heightfields (NPZ, NPY, PNG).

``load_terrain(path, **options)`` is what a scene's ``terrain`` and ``[terrain_options]``
become. Options:

- ``scale`` (number > 0, default 1): multiplies every coordinate (e.g. 0.01 for centimetres).
- ``up`` ("+Z" default, "+Y", "-Y"): the file's up axis; "+Y" suits glTF and most DCC exports.
- ``spacing`` (m per grid step): heightfield PNG/NPY files only, default 1.
- ``height_scale`` (m at full white): PNG heightfields only, default 10.

Every problem with the file or an option raises :class:`~realtime.errors.FileFormatError`
naming the file, the field and what is expected.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from realtime.errors import FileFormatError
from realtime.model.atomic import check_path
from realtime.model.bounds import MAX_BINARY_BYTES
from realtime.model.fields import open_regular
from realtime.terrain.core import RayHits, Terrain, check_mesh
from realtime.terrain.heightfield import (
    HeightField,
    check_heightfield,
    load_npy,
    load_npz,
    load_png,
    save_npz,
)

__all__ = ["HeightField", "RayHits", "Terrain", "load_terrain", "save_npz"]

MESH_FORMATS = (".obj", ".glb", ".gltf", ".ply", ".stl", ".off")
GRID_FORMATS = (".npz", ".npy", ".png")
OPTIONS = {"scale", "up", "spacing", "height_scale"}
UP_AXES = ("+Z", "+Y", "-Y")


def load_terrain(path: str | Path, **options) -> Terrain:
    """Load and validate a terrain file (see the module docstring for the options)."""
    path = check_path(path)
    unknown = sorted(set(options) - OPTIONS)
    if unknown:
        raise FileFormatError(path, f"terrain_options.{unknown[0]}",
                              f"unknown option; expected one of {', '.join(sorted(OPTIONS))}")
    ext = path.suffix.lower()
    if ext not in MESH_FORMATS + GRID_FORMATS:
        raise FileFormatError(path, None, f"unsupported terrain format {ext or '(none)'!r}; "
                              f"expected one of {', '.join(MESH_FORMATS + GRID_FORMATS)}")
    if not os.path.lexists(path):
        raise FileFormatError(path, None, "terrain file not found")
    path, _size = open_regular(path, MAX_BINARY_BYTES)
    scale = _number(path, options, "scale", 1.0)
    up = options.get("up", "+Z")
    if up not in UP_AXES:
        raise FileFormatError(path, "terrain_options.up",
                              f"expected one of {', '.join(UP_AXES)}, got {up!r}")
    if ext in GRID_FORMATS:
        if up != "+Z":
            raise FileFormatError(path, "terrain_options.up",
                                  "a heightfield is always Z up; remove the option")
        return Terrain.from_heightfield(_heightfield(path, ext, options).scaled(scale), path)
    for name in ("spacing", "height_scale"):
        if name in options:
            raise FileFormatError(path, f"terrain_options.{name}", "only for heightfield files")
    vertices, faces = _read_mesh(path)
    vertices = _to_z_up(vertices, up) * scale
    return Terrain(vertices, faces, source=path)


def _heightfield(path: Path, ext: str, options: dict) -> HeightField:
    if ext == ".npz":
        for name in ("spacing", "height_scale"):
            if name in options:
                raise FileFormatError(path, f"terrain_options.{name}",
                                      "an .npz heightfield carries its own spacing; remove it")
        return load_npz(path)
    spacing = _number(path, options, "spacing", 1.0)
    if ext == ".png":
        return load_png(path, spacing, _number(path, options, "height_scale", 10.0))
    if "height_scale" in options:
        raise FileFormatError(path, "terrain_options.height_scale", "only for PNG heightfields")
    heights = load_npy(path)
    return check_heightfield(path, heights, (0.0, 0.0), (spacing, spacing))


def _read_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    try:
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for broken files
        raise FileFormatError(path, None, f"cannot read as a mesh: {exc}") from None
    if not isinstance(loaded, trimesh.Trimesh):
        raise FileFormatError(path, None, "holds no triangles (a terrain needs a surface mesh)")
    vertices = np.asarray(loaded.vertices, dtype=float)
    faces = np.asarray(loaded.faces)
    vertices, faces = check_mesh(path, vertices, faces)
    # Weld duplicated vertices so the contact walk can cross shared edges.
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    return np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces)


def _to_z_up(vertices: np.ndarray, up: str) -> np.ndarray:
    x, y, z = vertices.T
    if up == "+Y":
        return np.stack([x, -z, y], axis=1)
    if up == "-Y":
        return np.stack([x, z, -y], axis=1)
    return vertices


def _number(path: Path, options: dict, name: str, default: float) -> float:
    value = options.get(name, default)
    bad = isinstance(value, bool) or not isinstance(value, int | float)
    if bad or not math.isfinite(value) or not 0 < value <= 1e4:
        raise FileFormatError(path, f"terrain_options.{name}",
                              f"expected a number greater than zero and at most 1e4, got {value!r}")
    return float(value)
