"""``run.py bench keyfit``: keys per minute, fit speed and incremental cost of key fitting.

For each scripted drive (the sedan's rig; the two-minute drive on the hills terrain), the
fit at the default tolerances is compared, in the same run and at the same maximum error
of the keys' path, with two baselines that key the drive at chosen samples (heading and
speed from the sample, automatic handles): uniform sampling (the longest interval that
stays within that error) and Ramer-Douglas-Peucker on the positions (the largest
epsilon that does). Also printed: batch fitting time per minute of driving (median) and
its ratio to real time, and the incremental work per drawn frame (60 Hz frames, two
120 Hz samples each; median and 99th percentile).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from realtime.capture import scripted
from realtime.capture.fitreport import fit_report
from realtime.capture.keyfit import FitSettings, KeyFitter, Samples, fit_keys
from realtime.capture.recording import FIT_SAMPLES_PER_FRAME
from realtime.model.conventions import KMH
from realtime.model.rig import Rig, load_rig
from realtime.model.take import DriverKey
from realtime.solver.intent import intent_block
from realtime.solver.layout import I_X, I_Y

SCENES = Path(__file__).resolve().parents[2] / "scenes"
RIG = SCENES / "default" / "rigs" / "sedan.rig.toml"
FRAME_SAMPLES = 2  # 120 Hz samples per 60 Hz frame


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=5, help="batch fits timed per drive")
    parser.add_argument("--drives", default="", help="comma-separated drive names (default all)")


@dataclass
class DriveResult:
    name: str
    minutes: float
    keys: int
    uniform: int
    rdp: int
    max_error: float  # m: the keys' path against the drive (the baselines' target)
    solve_error: float  # m: the full solve (zero rig included)
    heading_error: float  # deg
    fit_ms_per_minute: float
    frame_ms_median: float
    frame_ms_worst: float
    identical: bool  # incremental and batch fits gave the same keys
    samples: int


def sample_keys(samples: Samples, idx: np.ndarray) -> list[DriverKey]:
    """Keys at the chosen samples: their pose and speed, automatic handles."""
    keys = []
    prev_dir = 1.0
    for i in idx:
        v = float(samples.speed[i])
        direction = prev_dir if abs(v) < 0.02 else math.copysign(1.0, v)
        keys.append(DriverKey(float(samples.time[i]), float(samples.x[i]), float(samples.y[i]),
                              math.degrees(float(samples.psi[i])), reverse=direction < 0,
                              speed_kmh=abs(v) / KMH if abs(v) >= 0.02 else None))
        prev_dir = direction
    return keys


def path_error(keys: list[DriverKey], samples: Samples) -> float:
    """Largest distance of the keys' path to the samples at matched time."""
    block = intent_block([keys], samples.time, np.array([3.0])).frames[0]
    return float(np.max(np.hypot(block[I_X] - samples.x, block[I_Y] - samples.y)))


def rdp(x: np.ndarray, y: np.ndarray, epsilon: float) -> np.ndarray:
    """Indices kept by Ramer-Douglas-Peucker on the polyline (x, y)."""
    keep = np.zeros(len(x), dtype=bool)
    keep[0] = keep[-1] = True
    stack = [(0, len(x) - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        dx, dy = x[b] - x[a], y[b] - y[a]
        px, py = x[a + 1:b] - x[a], y[a + 1:b] - y[a]
        norm = math.hypot(dx, dy)
        dist = np.abs(px * dy - py * dx) / norm if norm > 1e-12 else np.hypot(px, py)
        i = int(np.argmax(dist))
        if dist[i] > epsilon:
            m = a + 1 + i
            keep[m] = True
            stack += [(a, m), (m, b)]
    return np.flatnonzero(keep)


def _with_stops(samples: Samples, idx: np.ndarray) -> np.ndarray:
    """Baselines keep every start and end of standing still, as the fit does."""
    standing = np.abs(samples.speed) < 0.02
    edges = np.flatnonzero(np.diff(standing.astype(np.int8)) != 0)
    return np.unique(np.concatenate([idx, edges, edges + 1, [0, len(samples) - 1]]))


def uniform_baseline(samples: Samples, target: float) -> int:
    """Fewest keys at uniform intervals whose path stays within ``target``."""
    best = len(samples)
    n = len(samples)
    for step in np.unique(np.geomspace(2, n / 2, 60).astype(int)):
        idx = _with_stops(samples, np.arange(0, n, step))
        if path_error(sample_keys(samples, idx), samples) <= target:
            best = min(best, len(idx))
    return best


def rdp_baseline(samples: Samples, target: float) -> int:
    """Fewest Ramer-Douglas-Peucker keys whose path stays within ``target``."""
    best = len(samples)
    for eps in np.geomspace(1e-4, 5.0, 60):
        idx = _with_stops(samples, rdp(samples.x, samples.y, eps))
        if path_error(sample_keys(samples, idx), samples) <= target:
            best = min(best, len(idx))
    return best


def incremental(samples: Samples, rig: Rig) -> tuple[list[DriverKey], list[float]]:
    """The fit as the window runs it: samples pushed per frame, bounded work per frame."""
    fitter = KeyFitter(rig)
    costs = []
    for i, row in enumerate(zip(samples.time, samples.x, samples.y, samples.psi,
                                samples.speed, samples.limit_flags, samples.steer,
                                strict=True)):
        fitter.push(*(float(v) for v in row[:5]), int(row[5]), float(row[6]))
        if i % FRAME_SAMPLES == FRAME_SAMPLES - 1:
            start = time.perf_counter()
            fitter.advance(FIT_SAMPLES_PER_FRAME)
            costs.append((time.perf_counter() - start) * 1000.0)
    return fitter.finish(), costs


def measure(drive: scripted.ScriptedDrive, rig: Rig, terrain, repeats: int) -> DriveResult:
    traj = scripted.replay(rig, drive.controls, drive.start,
                           terrain if drive.on_terrain else None)
    samples = Samples.from_trajectory(traj)
    minutes = (samples.time[-1] - samples.time[0]) / 60.0
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        keys = fit_keys(samples, rig)
        times.append(time.perf_counter() - start)
    inc_keys, costs = incremental(samples, rig)
    error = path_error(keys, samples)
    report = fit_report(rig, keys, samples, terrain if drive.on_terrain else None)
    return DriveResult(
        name=drive.name, minutes=minutes, keys=len(keys),
        uniform=uniform_baseline(samples, error), rdp=rdp_baseline(samples, error),
        max_error=error, solve_error=report.max_position_error,
        heading_error=report.max_heading_error_deg,
        fit_ms_per_minute=statistics.median(times) * 1000.0 / minutes,
        frame_ms_median=statistics.median(costs),
        frame_ms_worst=float(np.percentile(costs, 99)),
        identical=inc_keys == keys, samples=len(samples))


def run(args: argparse.Namespace) -> int:
    from realtime.model.scene import load_scene

    rig = load_rig(RIG)
    terrain = load_scene(SCENES / "default").terrain
    wanted = {n for n in args.drives.split(",") if n}
    fit_keys(Samples.from_trajectory(scripted.replay(rig, scripted.slalom().controls)), rig)
    settings = FitSettings()
    print(f"key fitting, sedan rig, tolerance {settings.tolerance * 100:g} cm / "
          f"{settings.heading_tolerance_deg:g} deg; baselines at the fit's max error; "
          f"median of {args.repeats} batch fits")
    header = (f"{'drive':18s} {'min':>5s} {'keys/min':>8s} {'uniform':>8s} {'RDP':>8s} "
              f"{'ratio':>6s} {'err cm':>6s} {'solve cm':>8s} {'deg':>5s} {'ms/min':>7s} "
              f"{'x real':>7s} {'frame ms':>8s} {'p99':>6s} same")
    print(header)
    for drive in scripted.drives():
        if wanted and drive.name not in wanted:
            continue
        r = measure(drive, rig, terrain, args.repeats)
        per = 1.0 / r.minutes
        better = min(r.uniform, r.rdp)
        never = {n: "*" if n >= r.samples else " " for n in (r.uniform, r.rdp)}
        print(f"{r.name:18s} {r.minutes:5.2f} {r.keys * per:8.1f} "
              f"{r.uniform * per:7.1f}{never[r.uniform]} {r.rdp * per:7.1f}{never[r.rdp]} "
              f"{r.keys / better:6.2f} {r.max_error * 100:6.2f} "
              f"{r.solve_error * 100:8.2f} {r.heading_error:5.2f} {r.fit_ms_per_minute:7.1f} "
              f"{60000.0 / r.fit_ms_per_minute:7.0f} {r.frame_ms_median:8.3f} "
              f"{r.frame_ms_worst:6.2f} {'yes' if r.identical else 'NO'}")
    print("* no setting of the baseline reached the fit's error: every sample a key")
    print("targets: ratio <= 0.5 (keys / better baseline), x real >= 50, frame ms <= 1")
    return 0
