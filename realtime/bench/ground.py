"""``run.py bench ground``: ground detection cost and accuracy, next to raw Embree.

For 1, 10 and 100 vehicles x 300 frames on the default scene's 250k-triangle terrain,
each contact method's ground stage is timed along with its rays: the median of at least
``--repeat`` calls, repeated for at least ``--min-time`` seconds so that the median spans
the machine's load phases rather than landing in one. The very same Embree calls (the
float32 arrays exactly as the stage handed them to ``embreex``, with their ray lengths and
the same kind of query) are then replayed straight on ``embreex``, interleaved call by
call with the timed stage so that both see the same machine load: that is the limit on
this machine, and ``ratio`` is the stage's median over the replay's. The header gives the
load average. A second table measures, on the rough course, how deep any wheel sinks with
each method (terrain sampled densely under every wheel) against its cost: the
accuracy/speed trade-off.
"""

from __future__ import annotations

import argparse
import os
import time
from functools import partial
from pathlib import Path

import numpy as np

from realtime.model.scene import load_scene
from realtime.solver.ground import ground_detect
from realtime.solver.reference_ground import REFERENCE_METHODS, reference_ground_detect
from realtime.solver.rigarrays import RigArrays
from realtime.terrain import Terrain
from realtime.terrain.clearance import wheel_clearance

ROOT = Path(__file__).resolve().parents[2]
MAX_CALLS = 500  # per case, however short its calls
METHODS = (("mesh", None), ("grid", None), ("sampled", (9, 3)), ("sampled", (33, 3)),
           ("adaptive", None))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--vehicles", default="1,10,100", help="vehicle counts (default 1,10,100)")
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--repeat", type=int, default=5, help="calls per case, at least (median)")
    parser.add_argument("--min-time", type=float, default=1.0,
                        help="seconds each case keeps repeating for, at least, up to "
                             f"{MAX_CALLS} calls (default 1; 0: exactly --repeat calls)")
    parser.add_argument("--warmup", type=int, default=3,
                        help="untimed calls per case before timing, stopping early once "
                             "they have taken a second (default 3)")
    parser.add_argument("--methods", default=None,
                        help="some of mesh, grid, sampled, adaptive, comma-separated (default all)")
    parser.add_argument("--no-accuracy", action="store_true", help="skip the rough-course table")


class _Recording(Terrain):
    """The same terrain, keeping every Embree call it makes: the float32 arrays exactly as
    handed to ``embreex`` (origins, directions, ray lengths) and the kind of answer asked."""

    def __init__(self, terrain: Terrain) -> None:
        super().__init__(terrain.vertices, terrain.faces, heightfield=terrain.heightfield,
                         source=terrain.source)
        self.batches: list[tuple[np.ndarray, np.ndarray, np.ndarray | None, bool]] = []
        self.recording = False

    def _run(self, origins, directions, dists, output):
        if self.recording:
            self.batches.append((origins.copy(), directions.copy(),
                                 None if dists is None else dists.copy(), output))
        return super()._run(origins, directions, dists, output)


def _methods(args: argparse.Namespace) -> list[tuple[str, tuple[int, int] | None]]:
    if not args.methods:
        return list(METHODS)
    wanted = args.methods.split(",")
    unknown = sorted(set(wanted) - {m for m, _ in METHODS})
    if unknown:
        raise SystemExit(f"bench ground: unknown method {unknown[0]!r} in --methods; "
                         f"expected some of {', '.join(dict(METHODS))}")
    return [(m, s) for m, s in METHODS if m in wanted]


def detect(arrays, x, y, psi, terrain, method, samples):
    """The production ground stage for grid and mesh, the reference finders for the rest."""
    if method in REFERENCE_METHODS:
        return reference_ground_detect(arrays, x, y, psi, terrain, method=method,
                                       samples=samples)
    return ground_detect(arrays, x, y, psi, terrain, method=method, samples=samples)


def drives(terrain: Terrain, v: int, f: int, seed: int = 0):
    """(V, F) drives weaving across the terrain at 10-20 m/s, 24 fps."""
    rng = np.random.default_rng(seed)
    lo, hi = terrain.bounds[0, :2] + 30.0, terrain.bounds[1, :2] - 30.0
    start = rng.uniform(lo, hi, (v, 2))
    heading0 = rng.uniform(-np.pi, np.pi, (v, 1))
    t = np.arange(f) / 24.0
    psi = heading0 + 0.4 * np.sin(t[None] * rng.uniform(0.3, 0.8, (v, 1)))
    speed = rng.uniform(10.0, 20.0, (v, 1))
    step = speed / 24.0
    x = start[:, :1] + np.cumsum(-np.sin(psi) * step, axis=1)
    y = start[:, 1:] + np.cumsum(np.cos(psi) * step, axis=1)
    return np.clip(x, lo[0], hi[0]), np.clip(y, lo[1], hi[1]), psi


def _warm(fn, calls: int, budget_s: float = 1.0) -> None:
    """Untimed calls first (caches, lazy set-up): at least one, up to ``calls`` while
    they take less than ``budget_s`` in all."""
    start = time.perf_counter()
    fn()
    for _ in range(calls - 1):
        if time.perf_counter() - start > budget_s:
            return
        fn()


def _median_ms(fn, repeat: int) -> float:
    return _medians_ms([fn], repeat)[0]


def _medians_ms(fns, repeat: int, min_time: float = 0.0) -> list[float]:
    """Median wall time of each function, calls interleaved so that they share whatever
    else the machine is doing: ``repeat`` rounds, and more while the rounds have taken
    less than ``min_time`` seconds (at most ``MAX_CALLS``). On a shared machine the speed
    of compiled code changes in phases of a fraction of a second; five calls land in one."""
    times = [[] for _ in fns]
    start_all = time.perf_counter()
    rounds = 0
    while rounds < repeat or (time.perf_counter() - start_all < min_time
                              and rounds < MAX_CALLS):
        for fn, spent in zip(fns, times, strict=True):
            start = time.perf_counter()
            fn()
            spent.append(time.perf_counter() - start)
        rounds += 1
    return [1000.0 * float(np.median(spent)) for spent in times]


def _raw_cast(terrain: Terrain, batches):
    """The same Embree calls, replayed straight on ``embreex`` with the arrays ready-made:
    what casting those rays costs and no more (the limit for this method)."""
    scene = terrain._scene

    def cast():
        for o, d, dists, output in batches:
            if output:
                scene.run(o, d, dists=dists, output=1)
            else:
                scene.run(o, d, dists=dists)
    return cast


def run(args: argparse.Namespace) -> int:
    scene = load_scene(ROOT / "scenes" / "default")
    base = scene.terrain
    terrain = _Recording(base)
    rig_list = scene.rigs
    counts = [int(c) for c in args.vehicles.split(",")]
    load = ", ".join(f"{a:.2f}" for a in os.getloadavg())
    spread = f" over at least {args.min_time:g} s" if args.min_time > 0 else ""
    print(f"ground detection on {base} ({args.frames} frames, median of at least "
          f"{args.repeat} calls{spread}; "
          f"load average {load} on {os.cpu_count()} cores)")
    print(f"{'method':<14}{'V':>5}{'ms/call':>10}{'ms/veh':>9}{'rays':>10}{'Mrays/s':>9}"
          f"{'raw ms':>9}{'raw Mr/s':>10}{'ratio':>7}{'rounds':>7}")
    for v in counts:
        arrays = RigArrays.from_rigs([rig_list[i % len(rig_list)] for i in range(v)])
        x, y, psi = drives(base, v, args.frames, seed=v)
        for method, samples in _methods(args):
            if method == "grid" and not base.is_heightfield:
                continue
            call = partial(detect, arrays, x, y, psi, terrain, method, samples)
            _warm(call, args.warmup)
            terrain.batches.clear()
            terrain.recording = True
            _, stats = detect(arrays, x, y, psi, terrain, method, samples)
            terrain.recording = False
            raw_cast = _raw_cast(base, terrain.batches)
            _warm(raw_cast, args.warmup)
            ms, raw = _medians_ms([call, raw_cast], args.repeat, args.min_time)
            terrain.batches.clear()
            label = method if samples is None else f"{method} {samples[0]}x{samples[1]}"
            if stats.rays:
                print(f"{label:<14}{v:>5}{ms:>10.2f}{ms / v:>9.2f}{stats.rays:>10}"
                      f"{stats.rays / ms / 1e3:>9.2f}{raw:>9.2f}{stats.rays / raw / 1e3:>10.2f}"
                      f"{ms / raw:>7.2f}{stats.rounds:>7}")
            else:
                print(f"{label:<14}{v:>5}{ms:>10.2f}{ms / v:>9.2f}{0:>10}{'-':>9}{'-':>9}"
                      f"{'-':>10}{'-':>7}{stats.rounds:>7}")
    if not args.no_accuracy:
        _accuracy(args)
    print("thesis (3ds Max, 2010): 4120 ms per vehicle per 300 frames with ground detection")
    return 0


def _accuracy(args: argparse.Namespace) -> None:
    rough = load_scene(ROOT / "scenes" / "rough")
    import realtime

    motions = realtime.solve_many(rough.rigs, rough.keys, fps=rough.fps)
    x = np.stack([m.zero_xy[:, 0] for m in motions])
    y = np.stack([m.zero_xy[:, 1] for m in motions])
    psi = np.stack([m.heading for m in motions])
    arrays = RigArrays.from_rigs(rough.rigs)
    terrain = rough.terrain
    print(f"\naccuracy on the rough course ({terrain}, {len(motions)} vehicles x "
          f"{x.shape[1]} frames): deepest sink into the terrain, worst float of a free wheel")
    print(f"{'method':<14}{'ms/call':>10}{'sink mm':>9}{'float mm':>10}")
    forward = np.stack([-np.sin(psi), np.cos(psi)], axis=-1)[:, :, None, :]
    for method, samples in _methods(args):
        pose, _ = detect(arrays, x, y, psi, terrain, method, samples)
        call = partial(detect, arrays, x, y, psi, terrain, method, samples)
        ms = _median_ms(call, max(1, args.repeat // 2))
        sink, gap = wheel_clearance(terrain, pose.wheel_center,
                                    np.broadcast_to(forward, pose.wheel_center.shape[:-1] + (2,)),
                                    arrays.wheel_radius[:, None], arrays.wheel_width[:, None] / 2)
        free = (np.abs(pose.suspension) < arrays.suspension_travel[:, None, None] - 1e-6)
        label = method if samples is None else f"{method} {samples[0]}x{samples[1]}"
        print(f"{label:<14}{ms:>10.2f}{1000 * sink.max():>9.1f}{1000 * gap[free].max():>10.1f}")
