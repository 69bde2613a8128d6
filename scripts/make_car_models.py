#!/usr/bin/env python3
"""Generate the shipped car models in ``scenes/models/`` from primitives.

Each car of :data:`realtime.fit.synth.SPECS` (true dimensions known) is written twice as
GLB in glTF's own convention (+Y up, +Z forward, metres):

- ``NAME.glb``: parts as named nodes; every car uses another naming style (``Tire_FL``,
  ``wheel_front_left/tire``, ``WheelLF``, ...), as real models do;
- ``NAME_merged.glb``: everything merged into one unnamed mesh with vertex colours.

Also writes ``truth.json`` with the true dimensions. Run: ``python scripts/make_car_models.py``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from realtime.carparts import CarSpec, Part, build_parts  # noqa: E402
from realtime.fit.synth import SPECS  # noqa: E402
from realtime.model.atomic import write_atomic  # noqa: E402

# Vehicle frame (+Y forward, +X right, +Z up) to glTF's (+Z forward, +Y up, +X left).
TO_GLTF = np.array([[-1, 0, 0, 0], [0, 0, 1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=float)

LONG = {"FL": "front_left", "FR": "front_right", "RL": "rear_left", "RR": "rear_right"}
STYLES = {
    # car -> (group node name or None, child name) from wheel code and kind (tire/rim)
    "city_car": lambda code, kind: (f"wheel_{LONG[code]}", f"{kind}_{code.lower()}_mesh"),
    "sedan": lambda code, kind: (None, f"{kind.capitalize()}_{code}"),
    "muscle_car": lambda code, kind: (f"Wheel{code[1]}{code[0]}", f"Wheel{code[1]}{code[0]}"
                                      f"{kind.capitalize()}"),
    "offroader": lambda code, kind: (None, f"{'tyre' if kind == 'tire' else 'rim'}-"
                                     f"{LONG[code].replace('_', '-')}"),
    "bus": lambda code, kind: (f"wheel_{code[0].lower()}_{code[1].lower()}",
                               f"{kind}.00{('FL', 'FR', 'RL', 'RR').index(code) + 1}"),
}


def named_scene(spec: CarSpec, parts: list[Part]) -> trimesh.Scene:
    scene = trimesh.Scene()
    style = STYLES.get(spec.name, STYLES["sedan"])
    groups: set[str] = set()
    for part in parts:
        mesh = part.mesh.copy()
        mesh.apply_transform(TO_GLTF)
        if part.role == "body":
            scene.add_geometry(mesh, node_name=part.name, geom_name=part.name)
            continue
        group, child = style(part.role, part.kind)
        if group is not None and group not in groups:
            scene.graph.update(frame_from=scene.graph.base_frame, frame_to=group)
            groups.add(group)
        scene.add_geometry(mesh, node_name=child, geom_name=child,
                           parent_node_name=group or scene.graph.base_frame)
    return scene


def strip_names(path: Path) -> None:
    """Remove node and mesh names from a GLB so only geometry can tell the parts apart."""
    import pygltflib

    gltf = pygltflib.GLTF2().load(str(path))
    for item in [*gltf.nodes, *gltf.meshes, *gltf.scenes]:
        item.name = None
    gltf.save(str(path))


def write_car(spec: CarSpec, folder: Path) -> list[Path]:
    parts = build_parts(spec)
    named = folder / f"{spec.name}.glb"
    write_atomic(named, named_scene(spec, parts).export(file_type="glb"))
    merged_mesh = trimesh.util.concatenate([p.mesh for p in parts])
    merged_mesh.apply_transform(TO_GLTF)
    merged = folder / f"{spec.name}_merged.glb"
    write_atomic(merged, trimesh.Scene(merged_mesh).export(file_type="glb"))
    strip_names(merged)
    for path in (named, merged):
        path.chmod(0o644)
    return [named, merged]


def truth(spec: CarSpec) -> dict:
    keys = ("wheelbase", "track_front", "track_rear", "wheel_radius_front",
            "wheel_radius_rear", "wheel_width_front", "wheel_width_rear")
    return {k: getattr(spec, k) for k in keys} | {"length": spec.length, "width": spec.width}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "scenes" / "models")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for spec in SPECS.values():
        for path in write_car(spec, args.out):
            print(f"{path.name}  {path.stat().st_size / 1e6:.2f} MB")
    manifest = {"format": 1, "units": "m", "up": "+Y", "forward": "+Z",
                "cars": {name: truth(spec) for name, spec in SPECS.items()}}
    write_atomic(args.out / "truth.json", json.dumps(manifest, indent=2) + "\n")
    (args.out / "truth.json").chmod(0o644)
    return 0


if __name__ == "__main__":
    sys.exit(main())
