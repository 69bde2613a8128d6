"""Trajectories from outside the program: CSV files and GPX tracks, in scene metres.

A trajectory CSV has the header ``t,x,y`` and optionally ``heading_deg`` (seconds,
metres, degrees; the project's conventions: Z up, heading 0 faces +Y, counter-clockwise
positive). Without a heading it is taken from the direction of travel. A GPX track (read
with gpxpy) is projected to local metres with pyproj: a transverse Mercator projection
centred on the first point, x east and y north; the projection and origin go into the
take (``georeference``) so positions can be mapped back.

Measured input is noisy, so :func:`smooth` fits smoothing splines (scipy, smoothing
chosen by generalised cross-validation) to x(t) and y(t) on a uniform time grid and takes
headings and speeds from the smoothed path; the key fit then runs on that.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from realtime.capture.csvrows import number_rows
from realtime.capture.keyfit import Samples
from realtime.errors import FileFormatError
from realtime.model.fields import read_text

MAX_ROWS = 2_000_000
RESAMPLE_RATE = 30.0  # Hz: the grid a smoothed trajectory is sampled on
STANDING = 0.2  # m/s: below this, a measured heading is kept, not taken from the path


@dataclass(frozen=True)
class Imported:
    """A trajectory read from a file: its samples, and how positions were projected."""

    samples: Samples
    georeference: dict | None = None
    has_heading: bool = False


def parse_trajectory_csv(text: str, path: str | Path = "<trajectory>") -> Imported:
    """A ``t,x,y[,heading_deg]`` CSV (:func:`_parse_trajectory_csv`); broken CSV: clear error."""
    try:
        return _parse_trajectory_csv(text, path)
    except csv.Error as exc:
        raise FileFormatError(path, None, f"not a readable CSV: {exc}") from None


def _parse_trajectory_csv(text: str, path: str | Path = "<trajectory>") -> Imported:
    """Read a ``t,x,y[,heading_deg]`` CSV; errors name the file, line and column."""
    reader = csv.reader(io.StringIO(text))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise FileFormatError(path, "line 1", "empty file; expected the header t,x,y "
                              "(and optionally heading_deg)") from None
    if header not in (["t", "x", "y"], ["t", "x", "y", "heading_deg"]):
        raise FileFormatError(path, "line 1", "header must be t,x,y or t,x,y,heading_deg, "
                              f"got {','.join(header)!r}")
    rows: list[list[float]] = []
    for line, values in number_rows(reader, header, path, MAX_ROWS, largest=1e9):
        if rows and values[0] <= rows[-1][0]:
            raise FileFormatError(path, f"line {line}: t", f"times must increase, got "
                                  f"{values[0]:g} after {rows[-1][0]:g}")
        rows.append(values)
    if len(rows) < 2:
        raise FileFormatError(path, "line 2", "a trajectory needs at least two rows")
    data = np.array(rows)
    t, x, y = data[:, 0], data[:, 1], data[:, 2]
    has_heading = data.shape[1] == 4
    psi = np.radians(data[:, 3]) if has_heading else path_heading(t, x, y)
    return Imported(Samples.of(t, x, y, psi), None, has_heading)


def read_gpx(text: str, path: str | Path = "<gpx>") -> Imported:
    """Every timed point of a GPX file's tracks, projected to local metres."""
    import gpxpy
    import gpxpy.gpx
    from pyproj import Transformer

    try:
        gpx = gpxpy.parse(text)
    except (gpxpy.gpx.GPXException, ValueError) as exc:
        raise FileFormatError(path, None, f"not a valid GPX file: {exc}") from None
    points = [p for track in gpx.tracks for seg in track.segments for p in seg.points]
    if len(points) < 2:
        raise FileFormatError(path, "trk", "a GPX track with at least two points is needed")
    missing = [i for i, p in enumerate(points) if p.time is None]
    if missing:
        raise FileFormatError(path, f"trkpt[{missing[0]}]", "a track point has no <time>; "
                              "every point needs one to keep the timing")
    start = points[0].time
    t = np.array([(p.time - start).total_seconds() for p in points])
    order = np.argsort(t, kind="stable")
    t = t[order]
    keep = np.concatenate([[True], np.diff(t) > 0])  # drop repeated timestamps
    lat = np.array([points[i].latitude for i in order])[keep]
    lon = np.array([points[i].longitude for i in order])[keep]
    t = t[keep]
    if len(t) < 2:
        raise FileFormatError(path, "trkpt", "the track points share one timestamp")
    lat0, lon0 = float(lat[0]), float(lon[0])
    projection = (f"+proj=tmerc +lat_0={lat0:.9f} +lon_0={lon0:.9f} +k=1 +x_0=0 +y_0=0 "
                  "+ellps=WGS84 +units=m +no_defs")
    to_local = Transformer.from_crs("EPSG:4326", projection, always_xy=True)
    x, y = to_local.transform(lon, lat)
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    georeference = {"projection": projection, "origin_lat": lat0, "origin_lon": lon0,
                    "start_time": start.isoformat(), "source": Path(str(path)).name}
    return Imported(Samples.of(t, x, y, path_heading(t, x, y)), georeference, False)


def load_trajectory(path: str | Path) -> Imported:
    """A trajectory CSV or a GPX file (by its suffix)."""
    path = Path(path)
    text = read_text(path)
    if path.suffix.lower() == ".gpx":
        return read_gpx(text, path)
    return parse_trajectory_csv(text, path)


def path_heading(t: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Heading of travel (unwrapped); where the vehicle stands, the last moving heading."""
    vx, vy = np.gradient(x, t), np.gradient(y, t)
    speed = np.hypot(vx, vy)
    psi = np.arctan2(-vx, vy)
    moving = speed > STANDING
    if not moving.any():
        return np.zeros_like(t)
    idx = np.where(moving, np.arange(len(t)), 0)
    np.maximum.accumulate(idx, out=idx)
    first = int(np.argmax(moving))
    idx[:first] = first
    return np.unwrap(psi[idx])


def smooth(samples: Samples, has_heading: bool = False,
           rate: float = RESAMPLE_RATE) -> Samples:
    """Smoothing splines through x(t) and y(t) (smoothing by generalised
    cross-validation), sampled every 1/rate s; heading from the smoothed path unless the
    input had its own, speed along it (forwards)."""
    from scipy.interpolate import make_smoothing_spline

    t = samples.time
    grid = np.arange(t[0], t[-1] + 0.5 / rate, 1.0 / rate)
    grid = grid[grid <= t[-1] + 1e-9]
    if len(t) < 5:
        x, y = np.interp(grid, t, samples.x), np.interp(grid, t, samples.y)
    else:
        x = make_smoothing_spline(t, samples.x)(grid)
        y = make_smoothing_spline(t, samples.y)(grid)
    if has_heading:
        psi = np.interp(grid, t, samples.psi)
    else:
        psi = path_heading(grid, x, y)
    vx, vy = np.gradient(x, grid), np.gradient(y, grid)
    speed = -np.sin(psi) * vx + np.cos(psi) * vy
    speed[np.abs(speed) < STANDING / 4] = 0.0
    return Samples(grid, x, y, psi, speed)
