"""``run.py bench limits``: the zero rig on keys it cannot follow, beside the optimum.

For every scenario of :mod:`realtime.bench.limits_cases`, the real-time solver's motion
and the reference optimum (:mod:`realtime.solver.optimum`, scipy SLSQP, offline) in the
same run: the integral of squared position error at matched time (m^2 s), the largest
error (m), the distance driven from the last limit bite until it stays within 1 cm and
0.5 deg of the intent (m; ``inf``: not before the end), and the miss at the last key
(m, deg). Then the solve time (whole solver, median) for 1 and 100 vehicles x 300
frames drawn from the same scenarios, with the share of frames where a limit binds.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from dataclasses import replace

import numpy as np

from realtime.bench.limits_cases import SCENARIOS, Deviation, deviation
from realtime.solver import solve, solve_many
from realtime.solver.optimum import optimum
from realtime.solver.zerocache import forget

FRAMES = 300
FPS = 24.0
TARGET_RATIO = 1.5
TARGET_MS = 50.0


def _row(name: str, who: str, d: Deviation) -> str:
    rejoin = "inf" if not np.isfinite(d.rejoin) else f"{d.rejoin:.1f}"
    return (f"{name:15s} {who:9s} {d.integral:10.3f} {d.maximum:8.2f} {rejoin:>8s} "
            f"{d.stop_miss:8.3f} {d.stop_heading:7.2f}")


def compare(iterations: int) -> list[tuple[str, Deviation, Deviation]]:
    """Real-time and optimum deviations for every scenario."""
    rows = []
    for s in SCENARIOS:
        m = solve(s.rig, s.keys)
        rt = deviation(m.time, m.zero_xy, m.heading, m.intent_xy, m.intent_heading,
                       m.limit_flags, s.keys[-1])
        o = optimum(s.rig, s.keys, m, max_iterations=iterations)
        best = deviation(o.time, o.xy, o.heading, m.intent_xy, m.intent_heading,
                         m.limit_flags, s.keys[-1])
        rows.append((s.name, rt, best))
    return rows


def fleet(count: int) -> tuple[list, list]:
    """``count`` vehicles cycling through the scenarios, each shifted sideways."""
    rigs, takes = [], []
    for i in range(count):
        s = SCENARIOS[i % len(SCENARIOS)]
        dx = 40.0 * i
        rigs.append(s.rig)
        takes.append(tuple(replace(k, x=k.x + dx) for k in s.keys))
    return rigs, takes


def time_fleet(count: int, repeats: int) -> tuple[list[float], float]:
    rigs, takes = fleet(count)
    motions = solve_many(rigs, takes, fps=FPS, frames=FRAMES)  # compile, warm caches
    samples = []
    for _ in range(repeats):
        forget()  # every timed solve computes its zero rig (none is remembered)
        start = time.perf_counter()
        solve_many(rigs, takes, fps=FPS, frames=FRAMES)
        samples.append(time.perf_counter() - start)
    binding = float(np.mean([np.mean(m.limit_flags != 0) for m in motions]))
    return samples, binding


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=15, help="timed solves per size")
    parser.add_argument("--iterations", type=int, default=300,
                        help="optimiser iterations per scenario")
    parser.add_argument("--no-optimum", action="store_true",
                        help="skip the optimum (timings only)")


def run(args: argparse.Namespace) -> int:
    print("limits: the real-time zero rig beside the optimum (same rig limits, same kinematics)")
    print(f"load average {os.getloadavg()[0]:.2f} (other work on the machine slows every row)")
    if not args.no_optimum:
        print(f"{'scenario':15s} {'solver':9s} {'dev m2s':>10s} {'max m':>8s} {'rejoin m':>8s} "
              f"{'stop m':>8s} {'stop deg':>7s}")
        for name, rt, best in compare(args.iterations):
            print(_row(name, "realtime", rt))
            print(_row(name, "optimum", best))
            ratio = rt.integral / max(best.integral, 1e-9)
            verdict = "meets" if ratio <= TARGET_RATIO else "misses"
            print(f"{'':15s} ratio {ratio:.2f} ({verdict} the {TARGET_RATIO}x target)")
    print(f"solve time, {FRAMES} frames at {FPS:g} fps, whole solver; median of {args.repeats}")
    for count in (1, 100):
        samples, binding = time_fleet(count, args.repeats)
        med = statistics.median(samples) * 1e3
        note = f" (target {TARGET_MS:g} ms)" if count == 100 else ""
        print(f"{count:>4} vehicles: {med:8.2f} ms median, {min(samples) * 1e3:8.2f} ms fastest, "
              f"limits binding on {binding * 100:.0f}% of frames{note}")
    return 0
