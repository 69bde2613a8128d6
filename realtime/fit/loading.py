"""Loading a car model into flat arrays: parts (scene nodes) and connected components.

Any format trimesh reads (glTF/GLB, OBJ, PLY, STL, ...) becomes a :class:`ModelGeometry`:
all triangles in model coordinates (node transforms applied), with the part (node) and
the connected component of every face. Components are computed after welding vertices
that share a position within a part, so meshes split at normal or colour seams stay one
piece, and pieces of different nodes never merge. Components are numbered in file order
(by their first face), which is what ``component:N`` in a rig binding refers to.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numba
import numpy as np
import trimesh

from realtime.errors import FileFormatError
from realtime.model.bounds import MAX_BINARY_BYTES
from realtime.model.fields import open_regular


@dataclass
class ModelPart:
    """One scene node with geometry: its name, ancestor names, mesh and node transform.

    ``mesh`` is the node's geometry in its own frame (shared, not copied: it carries the
    colours); ``ModelGeometry.vertices`` holds its vertices transformed to model space.
    """

    name: str
    path: tuple[str, ...]  # node names from the root's child down to this node
    mesh: trimesh.Trimesh
    transform: np.ndarray  # (4, 4) node to model space
    face_start: int
    vertex_start: int


@dataclass
class ModelGeometry:
    """All geometry of a model as flat arrays (model units and axes)."""

    path: Path
    parts: list[ModelPart]
    vertices: np.ndarray  # (N, 3) float64
    faces: np.ndarray  # (M, 3) int64 into vertices
    face_part: np.ndarray  # (M,) part index
    face_component: np.ndarray  # (M,) component index
    vertex_component: np.ndarray  # (N,) component index
    component_count: int
    component_part: np.ndarray  # (C,) part of each component's first face
    _order: np.ndarray | None = field(default=None, repr=False)
    _starts: np.ndarray | None = field(default=None, repr=False)
    _bounds: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    @property
    def extent(self) -> tuple[np.ndarray, np.ndarray]:
        """Minimum and maximum corner (3,) of all vertices."""
        return bounds(self.vertices)

    def _grouping(self) -> tuple[np.ndarray, np.ndarray]:
        """Vertex indices sorted by component, and each component's start in that order."""
        if self._order is None:
            self._order = np.argsort(self.vertex_component, kind="stable")
            self._starts = np.searchsorted(self.vertex_component[self._order],
                                           np.arange(self.component_count + 1))
        return self._order, self._starts

    def component_vertices(self, index: int) -> np.ndarray:
        """(n, 3) vertices of one component."""
        order, starts = self._grouping()
        return self.vertices[order[starts[index]:starts[index + 1]]]

    def component_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-component (C, 3) minimum and maximum corners (computed once)."""
        if self._bounds is None:
            order, starts = self._grouping()
            ordered = self.vertices[order]
            nonempty = starts[:-1] < starts[1:]
            lo = np.full((self.component_count, 3), np.inf)
            hi = np.full((self.component_count, 3), -np.inf)
            lo[nonempty] = np.minimum.reduceat(ordered, starts[:-1][nonempty], axis=0)
            hi[nonempty] = np.maximum.reduceat(ordered, starts[:-1][nonempty], axis=0)
            self._bounds = (lo, hi)
        return self._bounds

    def component_mask(self, components) -> np.ndarray:
        """(C,) boolean lookup table of a set of component indices."""
        mask = np.zeros(self.component_count, bool)
        mask[np.asarray(list(components), dtype=np.int64)] = True
        return mask

    def components_of_parts(self, part_indices) -> np.ndarray:
        parts = np.zeros(len(self.parts), bool)
        parts[np.asarray(list(part_indices), dtype=np.int64)] = True
        found = np.zeros(self.component_count, bool)
        found[self.face_component[parts[self.face_part]]] = True
        return np.flatnonzero(found)


def load_scene(path: str | Path) -> trimesh.Scene:
    """Read a model file with trimesh as a scene; clear errors for missing or bad files."""
    path = Path(path)
    if not os.path.lexists(path):
        raise FileFormatError(path, None, "model file not found")
    if path.is_dir():
        raise FileFormatError(path, None, "is a folder, expected a model file (glb, obj, ...)")
    path, _size = open_regular(path, MAX_BINARY_BYTES)
    try:
        loaded = trimesh.load(path, force="scene", process=False)
    except Exception as exc:  # trimesh raises many types for corrupt files
        raise FileFormatError(path, None, f"cannot read model: {exc}") from None
    if not isinstance(loaded, trimesh.Scene) or not loaded.geometry:
        raise FileFormatError(path, None, "model holds no triangle meshes")
    return loaded


def _node_paths(scene: trimesh.Scene) -> dict[str, tuple[str, ...]]:
    parents = scene.graph.transforms.parents
    root = scene.graph.base_frame
    paths = {}
    for node in scene.graph.nodes_geometry:
        chain = [node]
        while chain[-1] in parents and parents[chain[-1]] != root:
            chain.append(parents[chain[-1]])
        paths[node] = tuple(reversed(chain))
    return paths


def scene_parts(scene: trimesh.Scene, path: Path) -> list[ModelPart]:
    """Every node with triangles, transformed into model space, in graph order."""
    parts = []
    paths = _node_paths(scene)
    face_start = vertex_start = 0
    for node in scene.graph.nodes_geometry:
        transform, geom_name = scene.graph[node]
        geom = scene.geometry.get(geom_name)
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue
        parts.append(ModelPart(node, paths[node], geom, np.asarray(transform, float),
                               face_start, vertex_start))
        face_start += len(geom.faces)
        vertex_start += len(geom.vertices)
    if not parts:
        raise FileFormatError(path, None, "model holds no triangle meshes")
    return parts


def weld_components(vertices: np.ndarray, faces: np.ndarray, vertex_part: np.ndarray,
                    tolerance: float = 1e-5) -> tuple[np.ndarray, int]:
    """Connected component of every vertex after welding equal positions within a part.

    ``tolerance`` is relative to the model's size. Returns (vertex labels (N,), count).
    """
    lo, hi = bounds(vertices)
    span = float((hi - lo).max()) or 1.0
    cells = np.floor((vertices - lo) / (span * tolerance) + 0.5).astype(np.int64)
    bits = int(np.ceil(np.log2(cells.max() + 2)))
    part_bits = int(np.ceil(np.log2(vertex_part.max() + 2)))
    if 3 * bits + part_bits <= 63:
        key = vertex_part.astype(np.int64)
        for axis in range(3):
            key = (key << bits) | cells[:, axis]
        _, weld = np.unique(key, return_inverse=True)
    else:  # many parts: weld positions, then split welded vertices by part
        key = np.zeros(len(cells), np.int64)
        for axis in range(3):
            key = (key << bits) | cells[:, axis]
        order = np.lexsort((key, vertex_part))
        k, p = key[order], vertex_part[order]
        new = np.ones(len(order), bool)
        new[1:] = (k[1:] != k[:-1]) | (p[1:] != p[:-1])
        weld = np.empty(len(order), np.int64)
        weld[order] = np.cumsum(new) - 1
    weld = weld.ravel()
    labels, count = _face_components(int(weld.max()) + 1, weld[faces])
    return labels[weld], int(count)


@numba.njit(cache=True)
def bounds(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Minimum and maximum corner of (N, 3) points in one pass (NumPy's axis-0 reductions
    over (N, 3) arrays are ten times slower)."""
    lo = points[0].copy()
    hi = points[0].copy()
    for i in range(points.shape[0]):
        for k in range(3):
            x = points[i, k]
            if x < lo[k]:
                lo[k] = x
            elif x > hi[k]:
                hi[k] = x
    return lo, hi


@numba.njit(cache=True)
def _face_components(n: int, faces: np.ndarray) -> tuple[np.ndarray, int]:
    """Union-find over the triangles' edges: component label (0..count-1) per vertex."""
    parent = np.arange(n)
    for f in range(faces.shape[0]):
        for e in range(2):
            a, b = faces[f, e], faces[f, e + 1]
            while parent[a] != a:
                parent[a] = parent[parent[a]]
                a = parent[a]
            while parent[b] != b:
                parent[b] = parent[parent[b]]
                b = parent[b]
            if a != b:
                if a < b:
                    parent[b] = a
                else:
                    parent[a] = b
    labels = np.empty(n, np.int64)
    count = 0
    for v in range(n):
        root = v
        while parent[root] != root:
            root = parent[root]
        if root == v:
            labels[v] = count
            count += 1
        else:
            labels[v] = labels[root]  # roots are the smallest index, so already labelled
    return labels, count


def load_geometry(path: str | Path, scene: trimesh.Scene | None = None) -> ModelGeometry:
    """Load a model file into flat arrays with parts and connected components."""
    path = Path(path)
    scene = load_scene(path) if scene is None else scene
    parts = scene_parts(scene, path)
    vertices = np.concatenate([
        p.mesh.vertices if np.allclose(p.transform, np.eye(4))
        else trimesh.transform_points(p.mesh.vertices, p.transform) for p in parts
    ]).astype(np.float64)
    faces = np.concatenate([p.mesh.faces + p.vertex_start for p in parts]).astype(np.int64)
    counts = [len(p.mesh.vertices) for p in parts]
    vertex_part = np.repeat(np.arange(len(parts)), counts)
    face_part = np.repeat(np.arange(len(parts)), [len(p.mesh.faces) for p in parts])
    labels, count = weld_components(vertices, faces, vertex_part)
    face_label = labels[faces[:, 0]]
    # Number components in file order: by the first face that uses them.
    first = np.full(count, len(faces), dtype=np.int64)
    np.minimum.at(first, face_label, np.arange(len(faces)))
    used = first < len(faces)
    order = np.argsort(first[used], kind="stable")
    remap = np.full(count, -1, dtype=np.int64)
    remap[np.flatnonzero(used)[order]] = np.arange(int(used.sum()))
    vertex_component = remap[labels]
    # Vertices no face uses get their own label past the end; they carry no geometry.
    loose = vertex_component < 0
    count = int(used.sum())
    if loose.any():
        vertex_component[loose] = count
    component_part = face_part[np.sort(first[used])]
    if loose.any():
        component_part = np.append(component_part, 0)
    return ModelGeometry(
        path=path, parts=parts, vertices=vertices, faces=faces, face_part=face_part,
        face_component=remap[face_label], vertex_component=vertex_component,
        component_count=count + (1 if loose.any() else 0), component_part=component_part,
    )
