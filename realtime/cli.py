"""Command line: ``run.py [SCENE]`` opens the program, ``run.py COMMAND ...`` runs a tool.

Each command lives in ``realtime.commands.NAME`` with ``add_arguments(parser)`` and
``run(args) -> int``; modules are imported only when their command runs, so a headless
``solve`` never loads GL.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys

from realtime.errors import RealtimeError
from realtime.heap import keep_freed_memory

COMMANDS = {
    "solve": "solve a scene and print a summary per vehicle; write per-frame CSV",
    "render": "render frames (PNG) or a playblast (MP4) headless through EGL",
    "export": "export baked motion to USD, glTF, .chan or CSV",
    "fit": "auto-rig a car model: find wheels and body, write a rig",
    "record": "drive a vehicle from a controls file and record it as a new take",
    "keyfit": "fit driver keys to a trajectory (CSV or GPX) and write a take",
    "recover": "turn an unfinished recording (its journal) into a take",
    "farm": "plan, submit and follow a shot's chunks on Slurm, OpenCue or OpenJD",
    "verify": "check that every frame of a range is complete in an output folder",
    "bench": "benchmarks: solver, ground, render, export, fit",
}
APP_HELP = "open the interactive program on SCENE (default: scenes/default)"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="run.py",
        description="Drive, record, edit and render CG vehicles. "
        "With no command (or just a scene folder), opens the interactive program.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    app = sub.add_parser("app", help=APP_HELP, description=APP_HELP)
    _module("app").add_arguments(app)
    for name, help_text in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        _module(name).add_arguments(p)
    return parser


def _module(name: str):
    return importlib.import_module(f"realtime.commands.{name}")


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    known = set(COMMANDS) | {"app"}
    if not argv or (argv[0] not in known and argv[0] not in ("-h", "--help")):
        argv = ["app", *argv]
    args = build_parser().parse_args(join_axis_values(argv))
    keep_freed_memory()  # every solve reuses the memory the last one freed
    try:
        code = int(_module(args.command).run(args) or 0)
        sys.stdout.flush()
        return code
    except RealtimeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # stdout closed early (``| head``): stop quietly, like cat
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141


AXIS_OPTIONS = ("--up", "--forward")


def join_axis_values(argv: list[str]) -> list[str]:
    """``--forward -X`` as ``--forward=-X``: argparse would take ``-X`` for an option."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        if argv[i] in AXIS_OPTIONS and i + 1 < len(argv) and re.fullmatch(r"-[XYZxyz]",
                                                                           argv[i + 1]):
            out.append(f"{argv[i]}={argv[i + 1].upper()}")
            i += 2
            continue
        out.append(argv[i])
        i += 1
    return out
