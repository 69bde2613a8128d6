"""Levels of detail for vehicle parts: vertex-clustering simplification, built once per mesh.

Each level snaps the vertices onto a grid of cells (a cell size per level) and merges
every cell's vertices into their mean; faces that collapse are dropped. It is fast,
deterministic and keeps the silhouette within one cell, and each level records its
exact geometric error (the furthest any original vertex moved), so the renderer can
pick, per instance and per frame, the coarsest level that stays under a pixel on screen.
Face colours (paint, glass, lights, rims) are kept face by face.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

# Cell sizes of the simplified levels as fractions of the mesh's largest extent.
LOD_CELLS = (1 / 48, 1 / 24, 1 / 12, 1 / 6, 1 / 3)


@dataclass(frozen=True)
class MeshLevel:
    """One level of detail: the mesh and how far (metres) it strays from the original."""

    mesh: trimesh.Trimesh
    error: float


def cluster_vertices(vertices: np.ndarray, faces: np.ndarray, cell: float
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Merge vertices per grid cell of size ``cell``.

    Returns the merged vertices (C, 3), the surviving faces (K, 3) into them, the index
    (K,) of each surviving face in ``faces``, and the largest distance a vertex moved.
    """
    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    cells = np.floor((v - v.min(axis=0)) / cell).astype(np.int64)
    _, cluster = np.unique(cells, axis=0, return_inverse=True)
    cluster = cluster.reshape(-1)
    count = np.bincount(cluster)
    merged = np.stack([np.bincount(cluster, weights=v[:, k]) for k in range(3)], axis=1)
    merged /= count[:, None]
    moved = float(np.max(np.linalg.norm(v - merged[cluster], axis=1))) if len(v) else 0.0
    new = cluster[f]
    keep = (new[:, 0] != new[:, 1]) & (new[:, 1] != new[:, 2]) & (new[:, 0] != new[:, 2])
    index = np.nonzero(keep)[0]
    new = new[keep]
    # Two faces on the same three merged vertices draw the same triangle: keep the first.
    _, first = np.unique(np.sort(new, axis=1), axis=0, return_index=True)
    first = np.sort(first)
    return merged, new[first], index[first], moved


def build_levels(mesh: trimesh.Trimesh, face_colors: np.ndarray,
                 cells: tuple[float, ...] = LOD_CELLS) -> list[MeshLevel]:
    """Level 0 (the mesh itself) and one simplified level per cell fraction that saves work.

    ``face_colors`` (M, 3) in 0..1, one per face of ``mesh``. A level that keeps more
    than 80 % of the previous level's faces, or loses every face, is skipped.
    """
    levels = [MeshLevel(mesh, 0.0)]
    faces = np.asarray(mesh.faces)
    if len(faces) == 0:
        return levels
    extent = float(np.max(np.asarray(mesh.extents)))
    rgba = np.c_[np.round(np.asarray(face_colors, float) * 255), np.full(len(faces), 255)]
    previous = len(faces)
    for fraction in cells:
        verts, new_faces, index, moved = cluster_vertices(mesh.vertices, faces,
                                                          extent * fraction)
        if len(new_faces) == 0 or len(new_faces) > 0.8 * previous:
            continue
        simple = trimesh.Trimesh(verts, new_faces, face_colors=rgba[index].astype(np.uint8),
                                 process=False)
        levels.append(MeshLevel(simple, moved))
        previous = len(new_faces)
    return levels
