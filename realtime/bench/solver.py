"""``run.py bench solver``: solver time for 1, 10 and 100 vehicles whose limits bind.

Each vehicle drives 300 frames at 24 fps (the thesis's 12.5 s "Chase!" shot) through a
hairpin tighter than its steering allows, with speed, acceleration and steering-rate
limits, on flat ground. Prints the median ms per call and the ratio to the thesis's
0.41 s per vehicle per 300 frames.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from realtime.model.rig import Dimensions, Limits, Rig
from realtime.model.take import DriverKey as K
from realtime.solver import solve_many
from realtime.solver.zerocache import forget

THESIS_SECONDS_PER_VEHICLE = 0.41
FRAMES = 300
FPS = 24.0


def bench_vehicles(count: int) -> tuple[list[Rig], list[tuple[K, ...]]]:
    """``count`` vehicles of varied size, each with a hairpin that makes its limits bind."""
    rng = np.random.default_rng(7)
    rigs, takes = [], []
    for i in range(count):
        wb = float(rng.uniform(2.3, 3.2))
        rigs.append(Rig(
            name=f"car{i}",
            dimensions=Dimensions(wheelbase=wb, track_front=1.5, track_rear=1.5),
            limits=Limits(max_speed_kmh=float(rng.uniform(60, 90)), turning_circle=4 * wb + 0.5,
                          max_steer_rate_deg=45.0, max_accel=3.5, max_brake=8.0),
        ))
        x0 = 12.0 * i
        takes.append((
            K(0.0, x0, -60.0, 0.0, speed_kmh=50),
            K(4.0, x0, 0.0, 0.0),
            K(6.5, x0 - 7.0, 0.0, 180.0),
            K(9.5, x0 - 7.0, -40.0, 180.0),
            K(12.5, x0 - 20.0, -75.0, 120.0, speed_kmh=60),
        ))
    return rigs, takes


def time_solve(count: int, repeats: int) -> list[float]:
    rigs, takes = bench_vehicles(count)
    solve_many(rigs, takes, fps=FPS, frames=FRAMES)  # compile / warm caches
    samples = []
    for _ in range(repeats):
        forget()  # every timed solve computes its zero rig (none is remembered)
        start = time.perf_counter()
        motions = solve_many(rigs, takes, fps=FPS, frames=FRAMES)
        samples.append(time.perf_counter() - start)
    bound = sum(int(np.count_nonzero(m.limit_flags)) > 0 for m in motions)
    if bound != count:
        raise AssertionError(f"only {bound} of {count} vehicles hit a limit")
    return samples


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=30, help="timed calls per size")
    parser.add_argument("--sizes", default="1,10,100", help="vehicle counts, comma-separated")


def run(args: argparse.Namespace) -> int:
    sizes = [int(s) for s in args.sizes.split(",")]
    print(f"solver: {FRAMES} frames at {FPS:g} fps, every vehicle's limits binding; "
          f"median of {args.repeats} calls")
    print(f"load average {os.getloadavg()[0]:.2f} (other work on the machine slows every row)")
    print(f"{'vehicles':>8} {'median ms':>10} {'fastest ms':>11} {'ms/vehicle':>11} "
          f"{'vs thesis':>10}")
    for n in sizes:
        samples = time_solve(n, args.repeats)
        med = statistics.median(samples)
        thesis = THESIS_SECONDS_PER_VEHICLE * n
        print(f"{n:>8} {med * 1e3:>10.2f} {min(samples) * 1e3:>11.2f} {med * 1e3 / n:>11.3f} "
              f"{thesis / med:>9.0f}x")
    return 0
