"""Generate the shipped scene terrains (heightfield .npz files).

    python scripts/make_terrain.py              # both
    python scripts/make_terrain.py hills        # scenes/default/terrain/hills.npz
    python scripts/make_terrain.py rough        # scenes/rough/terrain/course.npz

``hills``: rolling hills with a road flattened along the paths the default scene's take
drives (the solver's zero-rig paths and the keys' intent paths), at least 200k triangles.
``rough``: the rough scene's course (bumps, kerbs, a ramp, 30 degree slopes).
Output is deterministic, so regenerating gives the committed files back.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from realtime.terrain import save_npz  # noqa: E402
from realtime.terrain.procedural import rolling_hills, rough_course, with_roads  # noqa: E402

HILLS = ROOT / "scenes" / "default" / "terrain" / "hills.npz"
ROUGH = ROOT / "scenes" / "rough" / "terrain" / "course.npz"
MIN_TRIANGLES = 240_000


def take_paths(scene: Path) -> list[np.ndarray]:
    """Every track's intent and zero-rig paths (K, 2), solved on flat ground."""
    import realtime

    loaded = realtime.load_scene(scene)
    motions = realtime.solve_many(loaded.rigs, loaded.keys, fps=loaded.fps)
    return [m.intent_xy for m in motions] + [m.zero_xy for m in motions]


def make_hills(out: Path, margin: float = 50.0) -> None:
    paths = take_paths(ROOT / "scenes" / "default")
    allxy = np.concatenate(paths)
    lo, hi = allxy.min(axis=0) - margin, allxy.max(axis=0) + margin
    area = float(np.prod(hi - lo))
    spacing = round(float(np.sqrt(2 * area / MIN_TRIANGLES)) * 0.98, 3)
    lo, hi = np.floor(lo / spacing) * spacing, np.ceil(hi / spacing) * spacing
    field = rolling_hills((lo[0], lo[1], hi[0], hi[1]), spacing)
    field = with_roads(field, paths)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_npz(out, field)
    print(f"{out.relative_to(ROOT)}: {field.shape[1]} x {field.shape[0]} at {spacing} m, "
          f"{field.triangle_count} triangles, heights {field.heights.min():.2f}.."
          f"{field.heights.max():.2f} m")


def make_rough(out: Path) -> None:
    field = rough_course()
    out.parent.mkdir(parents=True, exist_ok=True)
    save_npz(out, field)
    print(f"{out.relative_to(ROOT)}: {field.shape[1]} x {field.shape[0]}, "
          f"{field.triangle_count} triangles")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("which", nargs="*", help="hills, rough (default: both)")
    args = parser.parse_args(argv)
    which = args.which or ["hills", "rough"]
    unknown = set(which) - {"hills", "rough"}
    if unknown:
        parser.error(f"unknown terrain {sorted(unknown)[0]!r}; expected hills or rough")
    if "hills" in which:
        make_hills(HILLS)
    if "rough" in which:
        make_rough(ROUGH)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
