"""``run.py bench SUITE``: benchmarks that print medians, one module per suite.

Each suite is ``realtime.bench.SUITE`` with ``add_arguments(parser)`` and ``run(args)``.
"""

from __future__ import annotations

import argparse
import importlib

SUITES = {
    "solver": "solver ms per call for 1, 10, 100 vehicles (300 frames, limits binding)",
    "limits": "zero rig on infeasible keys beside the optimum; solve ms for 1 and 100 vehicles",
    "ground": "ground detection on the 200k-triangle terrain vs raw Embree throughput",
    "render": "render-loop frame time at 1280x720 for 1, 21, 100 vehicles (headless EGL)",
    "export": "export time per format for 21 vehicles x 300 frames",
    "fit": "auto-rig fit time per model, including a 500k-triangle model",
    "farm": "a shot end to end: one process against a Slurm job array (needs Slurm)",
    "drive": "live driving: LiveVehicle.step and motion() per call, input mapping",
    "keyfit": "key fitting: keys per minute against baselines, fit speed, cost per frame",
    "app": "window loop frame time while driving (Xvfb), per pass, beside headless",
    "edit": "edit command -> re-solved motion for 21 vehicles on the rough course",
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="suite", metavar="SUITE", required=True)
    for name, help_text in SUITES.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        try:
            module = importlib.import_module(f"realtime.bench.{name}")
        except ModuleNotFoundError:
            continue
        module.add_arguments(p)


def run(args: argparse.Namespace) -> int:
    module = importlib.import_module(f"realtime.bench.{args.suite}")
    return int(module.run(args) or 0)
