"""``run.py export SCENE --format usd|gltf|chan|csv --out PATH [--frames A-B]``.

Solves the scene and writes the baked motion: per vehicle a node hierarchy (``<vehicle>``,
``<vehicle>/body``, ``<vehicle>/wheel_FL`` steer pivot with its ``spin`` child, ...) with
the car model's meshes (placeholder geometry where the rig has none) for USD and glTF,
one ``.chan`` per node, or the per-frame CSV table of ``run.py solve``. Every file is
written beside its target and renamed into place, so a failed export leaves nothing
half-written.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from realtime.errors import RealtimeError

FORMATS = ("usd", "gltf", "chan", "csv")
SUFFIX_FORMAT = {".usd": "usd", ".usda": "usd", ".usdc": "usd", ".glb": "gltf",
                 ".gltf": "gltf", ".csv": "csv"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="scene folder (or its scene.toml)")
    parser.add_argument("--format", choices=FORMATS,
                        help="output format (default: from the --out suffix; chan needs it)")
    parser.add_argument("--out", required=True,
                        help="output file (.usda/.usdc/.usd, .glb/.gltf, .csv) or, for "
                        "chan, a folder")
    parser.add_argument("--frames", metavar="A-B",
                        help="inclusive frame range to export (default: the whole take)")
    parser.add_argument("--vehicle", action="append", metavar="NAME",
                        help="export only this vehicle (repeat for several)")
    parser.add_argument("--terrain", action="store_true",
                        help="include the terrain mesh (usd, gltf)")
    parser.add_argument("--placeholder", action="store_true",
                        help="placeholder car geometry even where a rig has a model")
    parser.add_argument("--up", choices=("y", "z"), default="y",
                        help="chan: up axis of the values (default y: Nuke, Houdini, Maya)")
    parser.add_argument("--space", choices=("local", "world"), default="local",
                        help="chan: values relative to the parent node or in world space")
    parser.add_argument("--no-header", action="store_true",
                        help="chan: leave out the # comment lines (numbers only)")


def export_format(fmt: str | None, out: Path) -> str:
    if fmt is not None:
        return fmt
    found = SUFFIX_FORMAT.get(out.suffix.lower())
    if found is None:
        raise RealtimeError(
            f"--format: cannot tell the format from {out.name!r}; give --format "
            f"{'|'.join(FORMATS)} (or an --out ending in {', '.join(SUFFIX_FORMAT)})"
        )
    return found


def run(args: argparse.Namespace) -> int:
    from realtime.export.bake import bake_scene
    from realtime.model.atomic import check_target
    from realtime.model.scene import load_scene

    out = Path(args.out)
    fmt = export_format(args.format, out)
    check_target(out, folder=fmt == "chan")  # fail before the solve, not after it
    if fmt == "chan":
        from realtime.export.chan import check_chan_folder

        check_chan_folder(out)
    start = time.perf_counter()
    scene = load_scene(args.scene)
    if args.vehicle:
        missing = [n for n in args.vehicle if n not in scene.take.names]
        if missing:
            raise RealtimeError(f"--vehicle: no vehicle {missing[0]!r} in the take; "
                                f"vehicles: {', '.join(scene.take.names)}")
        scene.tracks = [tr for tr in scene.tracks if tr.name in args.vehicle]
    baked = bake_scene(scene, args.frames, terrain=args.terrain, placeholder=args.placeholder)
    files = write(baked, fmt, out, up=args.up, space=args.space, header=not args.no_header)
    seconds = time.perf_counter() - start
    size = sum(f.stat().st_size for f in files if f.exists())
    where = files[0] if len(files) == 1 else out
    print(f"wrote {fmt} {where}: {len(baked.vehicles)} vehicles, frames "
          f"{baked.first_frame}-{baked.last_frame} at {baked.fps:g} fps, {len(files)} files, "
          f"{size / 1e6:.2f} MB in {seconds:.2f} s")
    return 0


def write(baked, fmt: str, out: Path, *, up: str = "y", space: str = "local",
          header: bool = True) -> list[Path]:
    """Write an :class:`ExportScene` in ``fmt``; return the files written."""
    if fmt == "usd":
        from realtime.export.usd import write_usd

        return write_usd(baked, out)
    if fmt == "gltf":
        from realtime.export.gltf import write_gltf

        return write_gltf(baked, out)
    if fmt == "chan":
        from realtime.export.chan import write_chan

        return write_chan(baked, out, up=up, space=space, header=header)
    if fmt == "csv":
        from realtime.export.table import write_table_csv

        return write_table_csv(baked, out)
    raise RealtimeError(f"--format: expected one of {', '.join(FORMATS)}, got {fmt!r}")
