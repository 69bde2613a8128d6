"""``run.py bench solver``: solver time for 1, 10 and 100 vehicles whose limits bind.

Each vehicle drives 300 frames at 24 fps (the thesis's 12.5 s "Chase!" shot) through a
hairpin tighter than its steering allows, with speed, acceleration and steering-rate
limits, on flat ground. Prints the median ms per call and the ratio to the thesis's
0.41 s per vehicle per 300 frames. The vehicles run late (the keys ask more than the rigs
can do), so their zero rig runs on past the 300 frames until each rests, as in any solve
(a range is always a stretch of the same motion), and the answer is cut to 300 frames: the
ratio to the thesis counts those extra zero-rig frames against us. ``--split`` adds where
the largest size's call spends its CPU time, stage by stage: the zero-rig kernel's on
every thread, the zero-rig cache's around it, and the other stages (on the calling
thread).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import os
import statistics
import threading
import time
from collections.abc import Iterator

import numpy as np

import realtime.solver as solver
from realtime.model.rig import Dimensions, Limits, Rig
from realtime.model.take import DriverKey as K
from realtime.solver import solve_many, zerocache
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


# The stages ``--split`` times: (module, function, label), the calling thread's CPU time
# inside each call; a stage's calls to those listed after it count in both.
STAGES = (
    (solver, "checked", "key checks"),
    (solver, "intent", "intent"),
    (solver, "reference_table", "reference"),
    (solver, "key_digests", "zero-rig cache: key digests"),
    (zerocache, "_digest", "zero-rig cache: array digests"),
    (solver, "ackermann", "pose: Ackermann"),
    (solver, "ground_stage", "pose: ground"),
    (solver, "secondary_angles", "pose: secondary"),
    (solver, "assemble", "pose: assemble"),
    (solver, "_pose", "pose: all"),
    (solver, "key_report_kernel", "key report kernel"),
    (solver, "_key_report", "key reports"),
    (solver, "_motion", "motions"),
    (solver, "batch_finite", "finite guard"),
)
ZERO_RIG = (solver, "zero_rig")  # the cached zero rig, on the calling thread
PART = (zerocache, "_integrate")  # a part of it, on the cache's worker threads
KERNEL = (zerocache, "integrate_zero_rig")  # the zero-rig kernel, on any thread
CALL, OUTSIDE = "call (process CPU)", "outside the zero-rig kernel"
CACHE = "zero-rig cache: outside the kernel (every thread)"


@contextlib.contextmanager
def _timed(spent: dict[str, float]) -> Iterator[None]:
    """Each stage's thread CPU time summed into ``spent`` while inside (by label), the
    kernel's under "kernel", the zero rig's on the calling thread and its parts' on the
    others under "zero rig"."""
    saved = []
    lock = threading.Lock()
    caller = threading.get_ident()

    def wrap(module, name: str, label: str, others: bool = False) -> None:
        original = getattr(module, name, None)
        if original is None:
            return

        @functools.wraps(original)
        def timed(*args, **kwargs):
            if others and threading.get_ident() == caller:
                return original(*args, **kwargs)
            start = time.thread_time()
            try:
                return original(*args, **kwargs)
            finally:
                with lock:
                    spent[label] = spent.get(label, 0.0) + time.thread_time() - start

        saved.append((module, name, original))
        setattr(module, name, timed)

    for module, name, label in STAGES:
        wrap(module, name, label)
    wrap(*ZERO_RIG, "zero rig")
    wrap(*PART, "zero rig", others=True)
    wrap(*KERNEL, "kernel")
    try:
        yield
    finally:
        for module, name, original in reversed(saved):
            setattr(module, name, original)


def split(count: int, repeats: int) -> list[tuple[str, float]]:
    """Median CPU ms per stage of a ``count``-vehicle call, then the zero-rig cache's
    outside the kernel, the kernel's, the call's process CPU time, and everything outside
    the zero-rig kernel."""
    rigs, takes = bench_vehicles(count)
    solve_many(rigs, takes, fps=FPS, frames=FRAMES)
    rows: list[dict[str, float]] = []
    for _ in range(repeats):
        forget()
        spent: dict[str, float] = {}
        with _timed(spent):
            start = time.process_time()
            solve_many(rigs, takes, fps=FPS, frames=FRAMES)
            spent[CALL] = time.process_time() - start
        kernel = spent.get("kernel", 0.0)
        spent[CACHE] = spent.get("zero rig", kernel) - kernel
        spent[OUTSIDE] = spent[CALL] - kernel
        rows.append(spent)
    labels = [label for _, _, label in STAGES] + [CACHE, "kernel", CALL, OUTSIDE]
    return [(label, statistics.median(r.get(label, 0.0) for r in rows) * 1e3)
            for label in labels if any(label in r for r in rows)]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=30, help="timed calls per size")
    parser.add_argument("--sizes", default="1,10,100", help="vehicle counts, comma-separated")
    parser.add_argument("--split", action="store_true",
                        help="also the largest size's CPU time per stage")


def run(args: argparse.Namespace) -> int:
    sizes = [int(s) for s in args.sizes.split(",")]
    print(f"solver: {FRAMES} frames at {FPS:g} fps, every vehicle's limits binding; "
          f"median of {args.repeats} calls")
    print("(the vehicles run late: their zero rig runs on past the range until each rests, "
          "as in every solve, and the answer is cut to the range)")
    print(f"load average {os.getloadavg()[0]:.2f} (other work on the machine slows every row)")
    print(f"{'vehicles':>8} {'median ms':>10} {'fastest ms':>11} {'ms/vehicle':>11} "
          f"{'vs thesis':>10}")
    for n in sizes:
        samples = time_solve(n, args.repeats)
        med = statistics.median(samples)
        thesis = THESIS_SECONDS_PER_VEHICLE * n
        print(f"{n:>8} {med * 1e3:>10.2f} {min(samples) * 1e3:>11.2f} {med * 1e3 / n:>11.3f} "
              f"{thesis / med:>9.0f}x")
    if args.split:
        n = max(sizes)
        print(f"CPU ms per {n}-vehicle call, by stage (median of {args.repeats}; load "
              f"{os.getloadavg()[0]:.2f})")
        for label, ms in split(n, args.repeats):
            print(f"  {label:<48} {ms:>9.2f}")
    return 0
