"""Heightfield terrains: a regular grid of heights and the triangles it stands for.

A heightfield is the same surface as its triangle mesh: every grid cell is split into two
triangles along the diagonal from its (x0, y0) corner to its (x1, y1) corner, and
:meth:`HeightField.height` interpolates on those triangles (not bilinearly), so the NumPy
fast path and the Embree path answer within float rounding of each other.

Files: ``.npz`` with ``heights`` (ny, nx), ``origin`` (x, y of heights[0, 0]) and
``spacing`` (dx, dy), metres, and optionally ``road`` (ny, nx, 0..1: road cover for the
renderer to paint, 0.5 on the road's edge); or a grayscale ``.png`` (8 or 16 bit) with the
``spacing`` and ``height_scale`` (metres at full white) options. Row i is y, column j is x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from realtime.errors import FileFormatError
from realtime.model.atomic import atomic_files
from realtime.model.bounds import MAX_COORD, MAX_GRID_SAMPLES, MAX_GRID_SIDE, MAX_HEIGHT

HEIGHTFIELD_FORMAT = 1
SMALL = 8  # ``HeightField.height`` answers this many points or fewer in plain floats


@dataclass(frozen=True)
class HeightField:
    """Heights on a regular grid: ``heights[i, j]`` at ``origin + (j * dx, i * dy)``."""

    heights: np.ndarray  # (ny, nx) float64
    origin: tuple[float, float]
    spacing: tuple[float, float]
    road: np.ndarray | None = None  # (ny, nx) 0..1 road cover (paint only; not geometry)

    @property
    def shape(self) -> tuple[int, int]:
        return self.heights.shape

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """xmin, ymin, xmax, ymax."""
        ny, nx = self.heights.shape
        x0, y0 = self.origin
        return x0, y0, x0 + (nx - 1) * self.spacing[0], y0 + (ny - 1) * self.spacing[1]

    @property
    def triangle_count(self) -> int:
        ny, nx = self.heights.shape
        return 2 * (ny - 1) * (nx - 1)

    def height(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Heights at world (x, y) (any equal shapes) and a mask of points on the grid.

        Points off the grid get height 0 and ``False`` in the mask.
        """
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if x.size <= SMALL and x.shape == y.shape:
            fast = self._height_few(x, y)
            if fast is not None:
                return fast
        ny, nx = self.heights.shape
        gx = (x - self.origin[0]) / self.spacing[0]
        gy = (y - self.origin[1]) / self.spacing[1]
        eps = 1e-9  # a point on the last grid line, up to rounding, is on the terrain
        inside = (gx >= -eps) & (gx <= nx - 1 + eps) & (gy >= -eps) & (gy <= ny - 1 + eps)
        j = np.clip(np.floor(gx), 0, nx - 2).astype(np.intp)
        i = np.clip(np.floor(gy), 0, ny - 2).astype(np.intp)
        s = np.where(inside, np.clip(gx - j, 0.0, 1.0), 0.0)
        t = np.where(inside, np.clip(gy - i, 0.0, 1.0), 0.0)
        h = self.heights
        h00, h10 = h[i, j], h[i, j + 1]
        h01, h11 = h[i + 1, j], h[i + 1, j + 1]
        lower = s >= t  # triangle (00, 10, 11) below the diagonal, else (00, 11, 01)
        z = np.where(lower, h00 + s * (h10 - h00) + t * (h11 - h10),
                     h00 + t * (h01 - h00) + s * (h11 - h01))
        return np.where(inside, z, 0.0), inside

    def _height_few(self, x: np.ndarray, y: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray] | None:
        """``height`` for a few finite points in plain floats, the same operations in the
        same order (so the same bits): the window's live car asks for two or three points
        a step, where NumPy's calls cost far more than the arithmetic. None for a point
        that is not finite (the array path answers those)."""
        xs, ys = x.ravel().tolist(), y.ravel().tolist()
        if not all(math.isfinite(v) for v in xs + ys):
            return None
        h = self.heights
        ny, nx = h.shape
        (ox, oy), (dx, dy) = self.origin, self.spacing
        eps = 1e-9
        zs, ins = [], []
        for px, py in zip(xs, ys, strict=True):
            gx, gy = (px - ox) / dx, (py - oy) / dy
            inside = -eps <= gx <= nx - 1 + eps and -eps <= gy <= ny - 1 + eps
            if not inside:
                zs.append(0.0)
                ins.append(False)
                continue
            j = int(min(max(math.floor(gx), 0), nx - 2))
            i = int(min(max(math.floor(gy), 0), ny - 2))
            s = min(max(gx - j, 0.0), 1.0)
            t = min(max(gy - i, 0.0), 1.0)
            h00, h10 = float(h[i, j]), float(h[i, j + 1])
            h01, h11 = float(h[i + 1, j]), float(h[i + 1, j + 1])
            if s >= t:
                zs.append(h00 + s * (h10 - h00) + t * (h11 - h10))
            else:
                zs.append(h00 + t * (h01 - h00) + s * (h11 - h01))
            ins.append(True)
        return np.array(zs, float).reshape(x.shape), np.array(ins, bool).reshape(x.shape)

    def mesh_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (ny*nx, 3) and faces (2*(ny-1)*(nx-1), 3), counter-clockwise from above."""
        ny, nx = self.heights.shape
        vertices = np.empty((ny, nx, 3))
        vertices[..., 0] = self.origin[0] + np.arange(nx) * self.spacing[0]
        vertices[..., 1] = (self.origin[1] + np.arange(ny) * self.spacing[1])[:, None]
        vertices[..., 2] = self.heights
        v00 = (np.arange(ny - 1)[:, None] * nx + np.arange(nx - 1)).ravel()
        faces = np.empty((2 * len(v00), 3), dtype=np.int64)
        faces[0::2, 0] = faces[1::2, 0] = v00
        faces[0::2, 1] = v00 + 1
        faces[0::2, 2] = faces[1::2, 1] = v00 + nx + 1
        faces[1::2, 2] = v00 + nx
        vertices = vertices.reshape(-1, 3)
        return vertices, faces

    def scaled(self, scale: float) -> HeightField:
        return HeightField(self.heights * scale, (self.origin[0] * scale, self.origin[1] * scale),
                           (self.spacing[0] * scale, self.spacing[1] * scale), self.road)


def check_heightfield(path: str | Path | None, heights: np.ndarray, origin, spacing,
                      road: np.ndarray | None = None) -> HeightField:
    """Validate raw arrays into a :class:`HeightField` (errors name the file and field)."""
    heights = np.asarray(heights)
    if heights.ndim != 2 or min(heights.shape) < 2:
        raise FileFormatError(path, "heights", f"expected a 2D grid of at least 2 x 2 heights, "
                              f"got shape {heights.shape}")
    if not np.issubdtype(heights.dtype, np.number):
        raise FileFormatError(path, "heights", f"expected numbers, got {heights.dtype}")
    if heights.size > MAX_GRID_SAMPLES or max(heights.shape) > MAX_GRID_SIDE:
        raise FileFormatError(path, "heights", f"grid of shape {heights.shape} is too big; at "
                              f"most {MAX_GRID_SIDE} a side and {MAX_GRID_SAMPLES} in all")
    heights = heights.astype(float)
    if not np.all(np.isfinite(heights)):
        bad = np.argwhere(~np.isfinite(heights))[0]
        raise FileFormatError(path, "heights", f"non-finite height at row {bad[0]}, "
                              f"column {bad[1]} (every height must be a finite number)")
    if np.abs(heights).max() > MAX_HEIGHT:
        raise FileFormatError(path, "heights", f"heights must lie within {MAX_HEIGHT:g} m, got "
                              f"{np.abs(heights).max():g}")
    origin = _pair(path, "origin", origin, positive=False)
    spacing = _pair(path, "spacing", spacing, positive=True)
    if max(abs(origin[0]), abs(origin[1])) > MAX_COORD:
        raise FileFormatError(path, "origin", f"must lie within {MAX_COORD:g} m, got {origin}")
    if not all(1e-3 <= d <= 1e4 for d in spacing):
        raise FileFormatError(path, "spacing", f"grid spacing must lie in [0.001, 1e4] m, got "
                              f"{spacing}")
    if road is not None:
        road = np.asarray(road)
        if road.shape != heights.shape or not np.issubdtype(road.dtype, np.number):
            raise FileFormatError(path, "road", f"expected numbers in the heights' shape "
                                  f"{heights.shape}, got {road.dtype} {road.shape}")
        road = road.astype(float) / (255.0 if road.dtype == np.uint8 else 1.0)
        if not np.all((road >= 0.0) & (road <= 1.0)):
            raise FileFormatError(path, "road", "expected road cover between 0 and 1")
    return HeightField(heights, origin, spacing, road)


def _pair(path, field: str, value, positive: bool) -> tuple[float, float]:
    arr = np.asarray(value, dtype=float).ravel()
    if arr.size == 1:
        arr = np.repeat(arr, 2)
    if arr.size != 2 or not np.all(np.isfinite(arr)):
        raise FileFormatError(path, field, f"expected two finite numbers (x, y), got {value!r}")
    if positive and np.any(arr <= 0):
        raise FileFormatError(path, field, f"grid spacing must be greater than zero, got {value!r}")
    return float(arr[0]), float(arr[1])


def _check_header(path: Path, name: str, handle) -> None:
    """Read an .npy header from ``handle``; refuse a shape too big before any data is read."""
    version = np.lib.format.read_magic(handle)
    read = (np.lib.format.read_array_header_1_0 if version == (1, 0)
            else np.lib.format.read_array_header_2_0)
    shape, _fortran, dtype = read(handle, max_header_size=10_000)
    count = math.prod(shape)
    if dtype.hasobject:
        raise FileFormatError(path, name, "holds Python objects; expected numbers")
    if len(shape) > 2 or count > MAX_GRID_SAMPLES or any(n > MAX_GRID_SIDE for n in shape):
        raise FileFormatError(path, name, f"array of shape {shape} is too big; at most "
                              f"{MAX_GRID_SIDE} samples a side and {MAX_GRID_SAMPLES} in all")


def load_npy(path: Path) -> np.ndarray:
    """The array of an .npy file, its header checked (shape, size) before the data is read."""
    try:
        with open(path, "rb") as f:
            _check_header(path, "heights", f)
        return np.load(path, allow_pickle=False)
    except FileFormatError:
        raise
    except Exception as exc:  # NumPy's header parser raises SyntaxError, ValueError, ...
        problem = f"cannot read as a NumPy .npy heightfield: {exc}"
        raise FileFormatError(path, None, problem) from None


def load_npz(path: Path) -> HeightField:
    import zipfile

    try:
        with zipfile.ZipFile(path) as archive:
            members = archive.infolist()
            if len(members) > 16:
                raise FileFormatError(path, None, f"{len(members)} arrays; a heightfield .npz "
                                      "holds at most heights, origin, spacing, road, format")
            for info in members:
                with archive.open(info) as handle:
                    _check_header(path, info.filename.removesuffix(".npy"), handle)
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except FileFormatError:
        raise
    except Exception as exc:  # zipfile and NumPy raise many types for broken archives
        problem = f"cannot read as a NumPy .npz heightfield: {exc or type(exc).__name__}"
        raise FileFormatError(path, None, problem) from None
    for key in ("heights", "origin", "spacing"):
        if key not in arrays:
            raise FileFormatError(path, key, "missing array (a heightfield .npz holds heights "
                                  "(ny, nx), origin (x, y) and spacing (dx, dy))")
    if "format" in arrays and (arrays["format"].size != 1
                               or not np.issubdtype(arrays["format"].dtype, np.number)
                               or int(arrays["format"]) != HEIGHTFIELD_FORMAT):
        raise FileFormatError(path, "format", f"unknown format {arrays['format']!r}; this "
                              f"version reads format {HEIGHTFIELD_FORMAT}")
    return check_heightfield(path, arrays["heights"], arrays["origin"], arrays["spacing"],
                             arrays.get("road"))


def save_npz(path: str | Path, field: HeightField) -> None:
    """Write a heightfield (float32 heights, road cover as 8 bits, compressed), atomically."""
    extra = {} if field.road is None else {
        "road": np.round(np.clip(field.road, 0.0, 1.0) * 255.0).astype(np.uint8)}
    with atomic_files(path) as (tmp,):  # keeps the .npz suffix: numpy adds none
        np.savez_compressed(tmp, heights=field.heights.astype(np.float32),
                            origin=np.array(field.origin), spacing=np.array(field.spacing),
                            format=np.array(HEIGHTFIELD_FORMAT), **extra)


def load_png(path: Path, spacing: float, height_scale: float) -> HeightField:
    from PIL import Image

    try:
        with Image.open(path) as image:
            mode = image.mode
            width, height = image.size  # from the header: nothing decoded yet
            if width * height > MAX_GRID_SAMPLES or max(width, height) > MAX_GRID_SIDE:
                raise FileFormatError(path, None, f"image of {width} x {height} pixels is too "
                                      f"big; at most {MAX_GRID_SIDE} a side and "
                                      f"{MAX_GRID_SAMPLES} pixels in all")
            pixels = np.asarray(image.convert("I") if mode not in ("L", "I;16", "I") else image)
    except Image.DecompressionBombError as exc:
        raise FileFormatError(path, None, f"image too big: {exc}") from None
    except FileFormatError:
        raise
    except Exception as exc:  # Pillow raises OSError, SyntaxError, ... for broken PNGs
        raise FileFormatError(path, None, f"cannot read as a PNG heightfield: {exc}") from None
    if mode not in ("L", "I;16", "I"):
        raise FileFormatError(path, None,
                              f"expected a grayscale PNG (8 or 16 bit), got mode {mode}")
    full = 255.0 if mode == "L" else 65535.0
    # Image row 0 is the top (north, +Y) edge: flip so row i grows with y.
    heights = pixels[::-1].astype(float) / full * height_scale
    return check_heightfield(path, heights, (0.0, 0.0), (spacing, spacing))
