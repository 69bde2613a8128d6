"""Terrain split into chunks with bounds and levels of detail, ready for one vertex buffer.

A heightfield terrain is cut into square chunks of ``CHUNK_CELLS`` grid cells. Every
level ``l`` resamples the whole grid with stride ``2**l`` (keeping the last row and
column), so its normals come from its own, smoother surface; a chunk at a level is a
contiguous run of indices. Each chunk and level records its exact height error (the
furthest any original grid point lies from the coarser surface). Where neighbouring
chunks sit at different levels the shared edge may leave a hairline crack, so inner
chunk edges carry a skirt: a strip hanging below the edge, deeper than any error, that
is hidden under the surface except through such a crack. Neighbours at the same level
share their edge's vertices and leave no crack, so a skirt is drawn only where the
chunk across the edge is drawn at another level (:func:`skirt_ranges`). Other meshes are
chunked by face centroid with one level.

Indices are laid out level by level and, within a level, chunk by chunk in rows, so
neighbouring chunks drawn at the same level merge into one draw call; the skirts follow
all of them, chunk by chunk and side by side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CHUNK_CELLS = 32  # grid cells per chunk side (a multiple of the coarsest stride)
LEVELS = 5  # strides 1, 2, 4, 8, 16
MESH_CHUNK_M = 32.0  # chunk size for terrains that are not a grid


@dataclass(frozen=True)
class GridLayout:
    """Where a grid terrain's cells lie in its index buffer, level by level.

    ``xs`` (nx,) and ``ys`` (ny,) are the grid's column and row coordinates (metres,
    increasing); per level ``rows[l]`` and ``cols[l]`` the grid indices it keeps, and for
    each of its cells (between consecutive kept rows and columns) ``cell_first[l]`` the
    first of the six indices of its two triangles and ``cell_chunk[l]`` its chunk.
    """

    xs: np.ndarray
    ys: np.ndarray
    rows: tuple[np.ndarray, ...]
    cols: tuple[np.ndarray, ...]
    cell_first: tuple[np.ndarray, ...]
    cell_chunk: tuple[np.ndarray, ...]

    def cells_in(self, level: int, rect: tuple[float, float, float, float]
                 ) -> tuple[np.ndarray, np.ndarray]:
        """First indices and chunks of the cells at ``level`` that meet ``rect`` (x0, y0,
        x1, y1, metres), both flat."""
        ry, cx = self.ys[self.rows[level]], self.xs[self.cols[level]]
        a0 = max(int(np.searchsorted(ry, rect[1], "left")) - 1, 0)
        a1 = min(int(np.searchsorted(ry, rect[3], "right")) - 1, len(ry) - 2)
        b0 = max(int(np.searchsorted(cx, rect[0], "left")) - 1, 0)
        b1 = min(int(np.searchsorted(cx, rect[2], "right")) - 1, len(cx) - 2)
        if a1 < a0 or b1 < b0:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        return (self.cell_first[level][a0:a1 + 1, b0:b1 + 1].ravel(),
                self.cell_chunk[level][a0:a1 + 1, b0:b1 + 1].ravel())


@dataclass(frozen=True)
class ChunkedTerrain:
    """Vertex rows, indices and per-chunk draw ranges of a chunked terrain.

    ``rows`` (N, 6) float32 position + normal; ``indices`` (I,) uint32 triangles;
    ``lo``/``hi`` (C, 3) chunk bounds (skirts included); ``first``/``count`` (C, L) index
    ranges of each chunk's surface per level; ``errors`` (C, L) height error (m) and
    ``spacing`` (L,) grid spacing (m) per level. A mesh terrain has L = 1 and no skirts.
    Grid terrains: ``skirt_first``/``skirt_count`` (C, L, 4) the index range of each
    chunk's skirt per level and side (bottom, top, left, right: rows before, rows after,
    columns before, columns after; count 0 on the terrain's outline) and ``neighbours``
    (C, 4) the chunk across each side (-1: none).
    """

    rows: np.ndarray
    indices: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    first: np.ndarray
    count: np.ndarray
    errors: np.ndarray
    spacing: np.ndarray
    grid: GridLayout | None = None  # where each chunk's cells lie (grid terrains only)
    skirt_first: np.ndarray | None = None
    skirt_count: np.ndarray | None = None
    neighbours: np.ndarray | None = None

    @property
    def chunk_count(self) -> int:
        return len(self.lo)

    @property
    def level_count(self) -> int:
        return self.first.shape[1]


def grid_normals(points: np.ndarray) -> np.ndarray:
    """(ny, nx, 3) unit normals of a grid of points, triangulated like a HeightField."""
    ny, nx, _ = points.shape
    idx = np.arange(ny * nx).reshape(ny, nx)
    v00, v10 = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    v01, v11 = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    faces = np.concatenate([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)])
    return upward_normals(points.reshape(-1, 3), faces).reshape(ny, nx, 3)


def _samples(n: int, stride: int) -> np.ndarray:
    """Grid indices kept at a stride: every ``stride``-th one and the last."""
    return np.unique(np.r_[np.arange(0, n, stride), n - 1])


def _coarse_heights(heights: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                    i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Heights at grid points (i, j) of the surface through the samples rows x cols."""
    a = np.clip(np.searchsorted(rows, i, side="right") - 1, 0, len(rows) - 2)
    b = np.clip(np.searchsorted(cols, j, side="right") - 1, 0, len(cols) - 2)
    t = (i - rows[a]) / (rows[a + 1] - rows[a])
    s = (j - cols[b]) / (cols[b + 1] - cols[b])
    h00, h10 = heights[rows[a], cols[b]], heights[rows[a], cols[b + 1]]
    h01, h11 = heights[rows[a + 1], cols[b]], heights[rows[a + 1], cols[b + 1]]
    lower = s >= t  # the same diagonal split as HeightField.height
    return np.where(lower, h00 + s * (h10 - h00) + t * (h11 - h10),
                    h00 + t * (h01 - h00) + s * (h11 - h01))


def _grid_faces(base: np.ndarray) -> np.ndarray:
    """Faces of a block of samples whose vertex ids are ``base`` (rows, columns)."""
    v00, v10 = base[:-1, :-1].ravel(), base[:-1, 1:].ravel()
    v01, v11 = base[1:, :-1].ravel(), base[1:, 1:].ravel()
    faces = np.empty((2 * len(v00), 3), dtype=np.int64)
    faces[0::2] = np.stack([v00, v10, v11], axis=1)
    faces[1::2] = np.stack([v00, v11, v01], axis=1)
    return faces


def chunk_heightfield(vertices: np.ndarray, shape: tuple[int, int],
                      chunk_cells: int = CHUNK_CELLS, levels: int = LEVELS) -> ChunkedTerrain:
    """Chunks and levels of a grid terrain: ``vertices`` (ny * nx, 3), row i = y, column j = x."""
    ny, nx = shape
    grid = np.asarray(vertices, float).reshape(ny, nx, 3)
    heights = grid[..., 2]
    row_starts = np.arange(0, ny - 1, chunk_cells)
    col_starts = np.arange(0, nx - 1, chunk_cells)
    n_chunks = len(row_starts) * len(col_starts)
    # Level grids: vertices and normals of each resampled surface.
    level_rows, level_cols, level_base, vertex_blocks = [], [], [], []
    offset = 0
    for level in range(levels):
        stride = 2 ** level
        rows, cols = _samples(ny, stride), _samples(nx, stride)
        points = grid[np.ix_(rows, cols)]
        vertex_blocks.append(np.concatenate([points, grid_normals(points)], axis=-1)
                             .reshape(-1, 6))
        level_rows.append(rows)
        level_cols.append(cols)
        level_base.append(offset + np.arange(len(rows) * len(cols)).reshape(len(rows),
                                                                             len(cols)))
        offset += len(rows) * len(cols)
    errors = np.zeros((n_chunks, levels))
    span = np.zeros((n_chunks, levels, 4), dtype=np.int64)  # kept rows and columns
    lo, hi = np.zeros((n_chunks, 3)), np.zeros((n_chunks, 3))
    chunk_faces: list[list[np.ndarray]] = [[None] * n_chunks for _ in range(levels)]
    edges: list[list[tuple]] = [[None] * n_chunks for _ in range(levels)]
    for c, (r0, c0) in enumerate((r, q) for r in row_starts for q in col_starts):
        r1, c1 = min(r0 + chunk_cells, ny - 1), min(c0 + chunk_cells, nx - 1)
        block = grid[r0:r1 + 1, c0:c1 + 1]
        lo[c], hi[c] = block.reshape(-1, 3).min(axis=0), block.reshape(-1, 3).max(axis=0)
        ii, jj = np.meshgrid(np.arange(r0, r1 + 1), np.arange(c0, c1 + 1), indexing="ij")
        for level in range(levels):
            rows, cols = level_rows[level], level_cols[level]
            ra = np.searchsorted(rows, [r0, r1])
            ca = np.searchsorted(cols, [c0, c1])
            base = level_base[level][ra[0]:ra[1] + 1, ca[0]:ca[1] + 1]
            span[c, level] = (ra[0], ra[1], ca[0], ca[1])
            chunk_faces[level][c] = _grid_faces(base)
            if level:
                coarse = _coarse_heights(heights, rows, cols, ii.ravel(), jj.ravel())
                errors[c, level] = float(np.max(np.abs(coarse - heights[ii, jj].ravel())))
            # Inner edges of this chunk (not the terrain's outline) get a skirt.
            edges[level][c] = [line if inner else None for line, inner in (
                (base[0, :], r0 > 0), (base[-1, :], r1 < ny - 1),
                (base[:, 0], c0 > 0), (base[:, -1], c1 < nx - 1))]
    errors = np.maximum.accumulate(errors, axis=1)  # a coarser level never claims less error
    depth = float(errors.max()) + 0.05
    rows_out = np.concatenate(vertex_blocks).astype("f4")
    skirt_rows, index_blocks = [], []
    first = np.zeros((n_chunks, levels), dtype=np.int64)
    count = np.zeros((n_chunks, levels), dtype=np.int64)
    skirt_first = np.zeros((n_chunks, levels, 4), dtype=np.int64)
    skirt_count = np.zeros((n_chunks, levels, 4), dtype=np.int64)
    cursor, next_vertex = 0, len(rows_out)
    for level in range(levels):
        for c in range(n_chunks):
            block = chunk_faces[level][c].reshape(-1)
            first[c, level], count[c, level] = cursor, len(block)
            index_blocks.append(block)
            cursor += len(block)
    for level in range(levels):
        for c in range(n_chunks):
            for side, line in enumerate(edges[level][c]):
                skirt_first[c, level, side] = cursor
                if line is None:
                    continue
                top = rows_out[line]
                bottom = top.copy()
                bottom[:, 2] -= depth
                skirt_rows.append(bottom)
                down = next_vertex + np.arange(len(line))
                next_vertex += len(line)
                quads = np.stack([line[:-1], line[1:], down[1:], down[:-1]], axis=1)
                block = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]]).reshape(-1)
                skirt_count[c, level, side] = len(block)
                index_blocks.append(block)
                cursor += len(block)
    across = len(col_starts)
    index = np.arange(n_chunks).reshape(len(row_starts), across)
    neighbours = np.full((len(row_starts), across, 4), -1, dtype=np.int64)
    neighbours[1:, :, 0], neighbours[:-1, :, 1] = index[:-1], index[1:]
    neighbours[:, 1:, 2], neighbours[:, :-1, 3] = index[:, :-1], index[:, 1:]
    lo[:, 2] -= depth
    cell = max(abs(grid[0, 1, 0] - grid[0, 0, 0]), abs(grid[1, 0, 1] - grid[0, 0, 1]))
    spacing = cell * 2.0 ** np.arange(levels)
    all_rows = np.concatenate([rows_out, *skirt_rows]) if skirt_rows else rows_out
    xs, ys = grid[0, :, 0], grid[:, 0, 1]
    layout = None
    if np.all(np.diff(xs) > 0) and np.all(np.diff(ys) > 0):
        layout = _layout(xs, ys, level_rows, level_cols, span, first)
    return ChunkedTerrain(all_rows.astype("f4"), np.concatenate(index_blocks).astype("u4"),
                          lo, hi, first, count, errors, spacing, layout, skirt_first,
                          skirt_count, neighbours.reshape(n_chunks, 4))


def skirt_ranges(chunks: ChunkedTerrain, ids: np.ndarray, levels: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Index ranges (first, count) of the skirts that chunks ``ids`` drawn at ``levels``
    need: on each side whose neighbour is drawn too, at another level (a crack can open
    there only). Same-level neighbours share their edge's vertices; an undrawn neighbour
    lies outside the view, and its side with it."""
    if chunks.neighbours is None or not len(ids):
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    drawn = np.full(chunks.chunk_count, -1, np.int64)
    drawn[ids] = levels
    across = chunks.neighbours[ids]
    other = np.where(across >= 0, drawn[np.maximum(across, 0)], -1)
    need = (other >= 0) & (other != levels[:, None])
    first = chunks.skirt_first[ids, levels][need]
    count = chunks.skirt_count[ids, levels][need]
    return first, count


def _layout(xs: np.ndarray, ys: np.ndarray, level_rows: list[np.ndarray],
            level_cols: list[np.ndarray], span: np.ndarray, first: np.ndarray) -> GridLayout:
    """Each level's cells: the first of their indices and their chunk (a chunk's block at a
    level starts with its cells, two triangles each, row by row)."""
    cell_first, cell_chunk = [], []
    for level, (rows, cols) in enumerate(zip(level_rows, level_cols, strict=True)):
        starts = np.zeros((len(rows) - 1, len(cols) - 1), np.int64)
        chunk_of = np.zeros_like(starts)
        for c, (r0, r1, c0, c1) in enumerate(span[:, level].tolist()):
            across = c1 - c0
            local = np.arange(r1 - r0)[:, None] * across + np.arange(across)[None, :]
            starts[r0:r1, c0:c1] = first[c, level] + 6 * local
            chunk_of[r0:r1, c0:c1] = c
        cell_first.append(starts)
        cell_chunk.append(chunk_of)
    return GridLayout(xs.copy(), ys.copy(), tuple(level_rows), tuple(level_cols),
                      tuple(cell_first), tuple(cell_chunk))


def chunk_mesh(rows: np.ndarray, faces: np.ndarray, chunk_m: float = MESH_CHUNK_M
               ) -> ChunkedTerrain:
    """One-level chunks of any triangle mesh, by face centroid on an XY grid of ``chunk_m``."""
    f = np.asarray(faces, np.int64)
    pos = np.asarray(rows, float)[:, :3]
    tri = pos[f]  # (M, 3, 3)
    centre = tri.mean(axis=1)[:, :2]
    lo_xy = centre.min(axis=0)
    cells = np.floor((centre - lo_xy) / chunk_m).astype(np.int64)
    ncols = int(cells[:, 0].max()) + 1 if len(f) else 1
    key = cells[:, 1] * ncols + cells[:, 0]
    order = np.argsort(key, kind="stable")
    keys, starts, counts = np.unique(key[order], return_index=True, return_counts=True)
    tri_lo, tri_hi = tri.min(axis=1)[order], tri.max(axis=1)[order]
    lo = np.minimum.reduceat(tri_lo, starts, axis=0)
    hi = np.maximum.reduceat(tri_hi, starts, axis=0)
    return ChunkedTerrain(np.asarray(rows, "f4"), f[order].reshape(-1).astype("u4"), lo, hi,
                          (starts * 3)[:, None], (counts * 3)[:, None],
                          np.zeros((len(keys), 1)), np.array([0.0]))


def upward_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(N, 3) area-weighted smooth vertex normals of a terrain, every face turned to face up
    (faces wound clockwise seen from above would otherwise light from below)."""
    face_n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    face_n[face_n[:, 2] < 0] *= -1
    normals = np.zeros_like(v)
    for corner in range(3):
        np.add.at(normals, f[:, corner], face_n)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.where(length > 1e-12, normals / np.maximum(length, 1e-12), [0.0, 0.0, 1.0])
