"""``run.py bench export``: export time per format for 21 vehicles x 300 frames (medians).

The default scene's tracks are repeated (renamed ``<name>_NN``) up to ``--vehicles`` and
solved together for ``--frames`` frames; each format is then written ``--repeat`` times
into a temporary folder. The times cover building and writing the files (the solve and
the car models are measured once, separately), with the car models' meshes included.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TARGETS = (("usd", "cars.usdc"), ("usd", "cars.usda"), ("gltf", "cars.glb"),
           ("gltf", "cars.gltf"), ("chan", "chan"), ("csv", "cars.csv"))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scene", default=str(ROOT / "scenes" / "default"))
    parser.add_argument("--vehicles", type=int, default=21)
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--repeat", type=int, default=5)


def build(scene_path: str, vehicles: int, frames: int):
    """An ExportScene of ``vehicles`` x ``frames`` from the scene's tracks, repeated."""
    import realtime
    from realtime.carmodel import load_car_model
    from realtime.export.bake import ExportScene, VehicleExport
    from realtime.model.scene import load_scene

    scene = load_scene(scene_path)
    tracks = [scene.tracks[i % len(scene.tracks)] for i in range(vehicles)]
    names = [f"{tr.name}_{i:02d}" for i, tr in enumerate(tracks)]
    start = time.perf_counter()
    motions = realtime.solve_many([t.rig for t in tracks], [t.keys for t in tracks],
                                  terrain=scene.terrain, fps=scene.fps, frames=frames,
                                  names=names)
    solved = time.perf_counter() - start
    models = {}
    for tr in tracks:
        key = (id(tr.rig), str(tr.model))
        if key not in models:
            models[key] = load_car_model(tr.rig, tr.model)
    out = []
    for tr, motion in zip(tracks, motions, strict=True):
        model = models[(id(tr.rig), str(tr.model))]
        out.append(VehicleExport(motion, model.body, tuple(model.wheels), tr.color))
    baked = ExportScene(name=scene.name, fps=scene.fps, vehicles=tuple(out),
                        source=scene.path.name)
    return baked, solved, time.perf_counter() - start - solved


def run(args: argparse.Namespace) -> int:
    from realtime.commands.export import write

    if args.vehicles < 1 or args.frames < 1 or args.repeat < 1:
        raise SystemExit("--vehicles, --frames and --repeat must be at least 1")
    baked, solve_s, model_s = build(args.scene, args.vehicles, args.frames)
    triangles = sum(len(v.body.faces) + sum(len(w.faces) for w in v.wheels)
                    for v in baked.vehicles)
    print(f"export benchmark: {args.vehicles} vehicles x {args.frames} frames, "
          f"{triangles} triangles of car meshes, median of {args.repeat}")
    print(f"  solve {solve_s * 1e3:.0f} ms, car models {model_s * 1e3:.0f} ms (once)")
    with tempfile.TemporaryDirectory(prefix="bench-export-") as folder:
        for fmt, name in TARGETS:
            times = []
            size = 0
            for i in range(args.repeat):
                target = Path(folder) / f"{i}" / name
                target.parent.mkdir(exist_ok=True)
                start = time.perf_counter()
                try:
                    files = write(baked, fmt, target)
                except ModuleNotFoundError as exc:  # a format whose writer is not there yet
                    print(f"  {fmt:4s} {name:10s} not available: {exc}")
                    break
                times.append(time.perf_counter() - start)
                size = sum(f.stat().st_size for f in files)
            if times:
                print(f"  {fmt:4s} {name:10s} {statistics.median(times) * 1e3:8.1f} ms  "
                      f"(min {min(times) * 1e3:.1f}, {size / 1e6:.2f} MB, {len(files)} files)")
    return 0

