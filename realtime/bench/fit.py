"""``run.py bench fit``: auto-rig time per model, including a >= 500k-triangle model.

Times ``fit_model`` (load from disk plus fit) and the fit alone on already loaded geometry,
median of ``--repeat`` runs, for every shipped model in ``scenes/models`` and a dense model
generated on demand (finely tessellated wheels and body, vertices shared as a modelling
package would write them). Target: <= 200 ms per model.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import trimesh

from realtime.carparts import build_parts
from realtime.fit import fit_geometry
from realtime.fit.loading import load_geometry
from realtime.fit.synth import SPECS

ROOT = Path(__file__).resolve().parents[2]
MODELS = ROOT / "scenes" / "models"
TARGET_MS = 200.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeat", type=int, default=5, help="runs per model (median)")
    parser.add_argument("--triangles", type=int, default=500_000,
                        help="size of the generated dense model")


def dense_model(folder: Path, triangles: int) -> Path:
    """Write a sedan with at least ``triangles`` triangles as GLB; return its path."""
    base = SPECS["sedan"]
    spec = base
    segments = 48
    while True:
        spec = replace(base, name="dense", segments=segments, body_stations=segments * 4)
        parts = build_parts(spec)
        count = sum(len(p.mesh.faces) for p in parts)
        if count >= triangles:
            break
        segments = int(segments * max(1.2, (triangles / count) ** 0.5))
    scene = trimesh.Scene()
    for p in parts:
        mesh = p.mesh.copy()
        mesh.merge_vertices(merge_tex=True, merge_norm=True)
        scene.add_geometry(mesh, node_name=p.name, geom_name=p.name)
    path = folder / "dense_sedan.glb"
    path.write_bytes(scene.export(file_type="glb"))
    return path


def _median_ms(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def run(args: argparse.Namespace) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        paths = sorted(MODELS.glob("*.glb"))
        print(f"generating a >= {args.triangles} triangle model ...", flush=True)
        paths.append(dense_model(Path(tmp), args.triangles))
        print(f"{'model':28s} {'triangles':>9s} {'load+fit ms':>12s} {'fit ms':>8s}  result")
        worst = 0.0
        for path in paths:
            geometry = load_geometry(path)
            result = fit_geometry(geometry)
            total = _median_ms(lambda p=path: fit_geometry(load_geometry(p)), args.repeat)
            fit_only = _median_ms(lambda g=geometry: fit_geometry(g), args.repeat)
            worst = max(worst, total)
            d = result.rig.dimensions
            print(f"{path.name:28s} {len(geometry.faces):9d} {total:12.1f} {fit_only:8.1f}  "
                  f"wheelbase {d.wheelbase:.3f} m, {result.method}, "
                  f"confidence {result.overall:.0%}")
        verdict = "within" if worst <= TARGET_MS else "over"
        print(f"slowest load+fit {worst:.1f} ms: {verdict} the {TARGET_MS:.0f} ms target")
    return 0
