"""``run.py fit MODEL [--out NAME.rig.toml]``: auto-rig a car model and write its rig.

Finds the four wheels and the body, measures wheelbase, tracks, wheel radii and widths and
ride height, detects the model's up axis, forward direction and units (or takes them from
``--up``, ``--forward``, ``--units``), prints what it found and how sure it is, and writes
a rig whose ``[geometry]`` binds the model (path relative to the rig file). ``--template``
takes limits and secondary settings from an existing rig (rig library).
"""

from __future__ import annotations

import argparse
import os
from dataclasses import replace
from pathlib import Path

from realtime.errors import RealtimeError
from realtime.fit.axes import UNITS
from realtime.model.geometry import AXES
from realtime.model.rig import load_rig, save_rig


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("model", type=Path, help="car model: glTF/GLB, OBJ, PLY, STL, ...")
    parser.add_argument("--out", type=Path, default=None,
                        help="rig file to write (default: MODEL's name .rig.toml beside it)")
    parser.add_argument("--up", choices=AXES, help="the model's up axis (default: detect)")
    parser.add_argument("--forward", choices=AXES,
                        help="the axis the model faces (default: detect)")
    parser.add_argument("--units", help=f"model units: {', '.join(UNITS)} or metres per unit "
                        "(default: detect)")
    parser.add_argument("--name", help="rig name (default: the model file's name)")
    parser.add_argument("--template", type=Path,
                        help="rig to take limits and secondary settings from")
    parser.add_argument("--dry-run", action="store_true", help="report only, write nothing")


def run(args: argparse.Namespace) -> int:
    from realtime.fit import fit_model

    template = load_rig(args.template) if args.template else None
    if args.up and args.forward and args.up[1] == args.forward[1]:
        raise RealtimeError(f"--forward {args.forward} must be perpendicular to --up {args.up}")
    result = fit_model(args.model, up=args.up, forward=args.forward, units=args.units,
                       name=args.name, template=template)
    print(result.report())
    if result.confidence.get("forward", 1.0) < 0.6:
        forward = result.geometry.forward
        other = ("-" if forward[0] == "+" else "+") + forward[1]
        print(f"  low confidence in the front: if the model faces the other way, run again "
              f"with --forward {other}")
    if result.overall < 0.6:
        print("  low confidence: check the axes above and pass --up/--forward/--units "
              "if they are wrong")
    if args.dry_run:
        return 0
    out = args.out or args.model.with_name(args.model.name.split(".")[0] + ".rig.toml")
    if not out.name.endswith(".rig.toml"):
        raise RealtimeError(f"--out {out}: a rig file name ends in .rig.toml")
    folder = out.parent if str(out.parent) else Path(".")
    model_ref = Path(os.path.relpath(args.model.resolve(), folder.resolve())).as_posix()
    rig = replace(result.rig, geometry=replace(result.geometry, model=model_ref))
    save_rig(rig, out)
    print(f"wrote {out}")
    return 0
