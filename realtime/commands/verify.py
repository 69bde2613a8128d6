"""``run.py verify SCENE --frames A-B --out DIR``: is every frame there, whole and current?

Checks each PNG frame against the output's manifest (size, SHA-256, and the key of the
scene's files and the render settings, so give the same ``--size``/``--camera``/
``--samples`` as the render). Prints one line per chunk (``--chunk N``, or the chunks of
the farm job in DIR) and one per frame that is not complete; exits 1 if any is not.
"""

from __future__ import annotations

import argparse

from realtime.commands.render import DEFAULT_SIZE


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="scene folder (or its scene.toml)")
    parser.add_argument("--frames", default=None, metavar="A-B",
                        help="inclusive frame range (default: the whole take)")
    parser.add_argument("--out", required=True, help="the render's output folder")
    parser.add_argument("--size", default=DEFAULT_SIZE, help="WIDTHxHEIGHT of the render")
    parser.add_argument("--camera", default="overview", help="the render's camera")
    parser.add_argument("--samples", type=int, default=4, help="the render's MSAA samples")
    parser.add_argument("--chunk", type=int, default=None, metavar="N",
                        help="report in chunks of N frames (default: the farm job's, or one)")


def run(args: argparse.Namespace) -> int:
    from realtime.errors import RealtimeError
    from realtime.farm.job import farm_dir, load_job
    from realtime.farm.plan import plan_chunks
    from realtime.farm.report import render_store
    from realtime.model.frame_range import parse_frame_range
    from realtime.model.scene import load_scene
    from realtime.solver.scene import default_frame_count

    scene = load_scene(args.scene)
    frames = parse_frame_range(args.frames, default_frame_count(scene))
    first, last = frames.start, frames.stop - 1
    store = render_store(scene, args.out, ["--size", args.size, "--camera", args.camera,
                                           "--samples", str(args.samples)])
    size = args.chunk
    start = first
    if size is None and (farm_dir(args.out) / "job.json").exists():
        try:
            plan = load_job(args.out).plan
            size, start = plan.chunk_size, plan.first
        except RealtimeError:
            size = None
    size = size or len(frames)
    # chunks on the job's grid, cut to the range asked for
    grid_start = start + ((first - start) // size) * size if first >= start else first
    chunks = [(max(c.first, first), min(c.last, last))
              for c in plan_chunks(grid_start, last, size)]
    bad = 0
    for a, b in chunks:
        index = (a - start) // size if a >= start else 0
        states = store.states(range(a, b + 1))
        missing = [s for s in states if not s.complete]
        bad += len(missing)
        verdict = "complete" if not missing else f"{len(missing)} not complete"
        print(f"chunk {index} frames {a}-{b}: {verdict} ({len(states) - len(missing)}/"
              f"{len(states)})")
        for s in missing:
            print(f"  frame {s.frame} {s.state}: {s.detail}")
    total = len(frames)
    print(f"verify {args.out}: frames {first}-{last}, {total - bad}/{total} complete")
    return 0 if bad == 0 else 1
