"""``run.py bench render``: render-loop frame time at 1280x720 for 1, 21 and 100 vehicles.

Headless EGL (Mesa llvmpipe on a machine without a GPU), the default scene's terrain,
the default take's tracks repeated side by side to reach each vehicle count. Per count:
the median time of one full frame (upload + shadow pass + colour pass + overlays +
read back), and the solver-plus-upload time per frame (the take solved once, amortised
over its frames, plus packing and writing the instance buffers for one frame), and what
the frame drew after culling and level of detail: triangles of the colour pass
(vehicles + terrain), of the shadow pass, vehicle parts drawn of all, overlay line
segments drawn (after culling and level of detail) of the segments the paths and gizmos
hand in (one per frame of each path), and draw calls.
Instancing works when drawing 100 vehicles costs at most twice drawing one.
A second table splits the frame by pass (shadow, vehicles, terrain, sky, overlays,
read-back), each ending in ``ctx.finish()``. ``--tier`` renders at a window quality tier
(``realtime.render.quality``) instead of the headless full quality.
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace
from pathlib import Path

DEFAULT_SCENE = Path(__file__).resolve().parents[2] / "scenes" / "default"
COUNTS = (1, 21, 100)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scene", default=str(DEFAULT_SCENE), help="scene folder")
    parser.add_argument("--size", default="1280x720", help="WIDTHxHEIGHT (default 1280x720)")
    parser.add_argument("--repeats", type=int, default=7, help="timed frames per count")
    parser.add_argument("--samples", type=int, default=4, help="MSAA samples (default 4)")
    parser.add_argument("--counts", default=",".join(map(str, COUNTS)),
                        help="vehicle counts, comma separated")
    parser.add_argument("--tier", default="full", choices=("full", "balanced", "software"),
                        help="quality tier (default full: what run.py render draws)")


def replicated(scene, count: int):
    """The scene with its tracks repeated (each copy shifted 9 m along X) to ``count``."""
    from realtime.model.take import DriverKey

    tracks = []
    for i in range(count):
        base = scene.tracks[i % len(scene.tracks)]
        shift = 9.0 * (i // len(scene.tracks))
        keys = tuple(DriverKey(**{**k.__dict__, "x": k.x + shift}) for k in base.keys)
        tracks.append(replace(base, name=f"{base.name}_{i}", keys=keys))
    return replace(scene, tracks=tracks)


def _median_ms(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1000.0)
    return statistics.median(times)


def _split(renderer, one_frame, target, repeats: int) -> dict[str, float]:
    """Median ms per pass over ``repeats`` frames, the read-back included."""
    timer = renderer.timer
    timer.enabled = True
    timer.reset()
    read = target.read
    target.read = lambda: (read(), timer.lap("read-back"))[0]
    try:
        for _ in range(repeats):
            timer.start()
            one_frame()
        timer.stop()
    finally:
        target.read = read
        timer.enabled = False
    return timer.medians()


def run(args: argparse.Namespace) -> int:
    from realtime.model.scene import load_scene
    from realtime.render.context import standalone_context
    from realtime.render.offscreen import OffscreenTarget, parse_size
    from realtime.render.renderer import SceneRenderer
    from realtime.render.sceneview import SceneView
    from realtime.solver.scene import solve_scene

    width, height = parse_size(args.size)
    counts = [int(c) for c in args.counts.split(",")]
    base = load_scene(args.scene)
    terrain = base.terrain
    ctx = standalone_context()
    from realtime.render.quality import tier_named

    tier = tier_named(args.tier)
    renderer = SceneRenderer(ctx)
    renderer.apply_tier(tier)
    samples = args.samples if tier.name == "full" else tier.samples
    target = OffscreenTarget(ctx, width, height, samples=samples)
    tri = 2 if terrain is None else len(terrain.faces)
    print(f"render bench: {width}x{height}, tier {tier.name}, MSAA {target.samples}, "
          f"{ctx.info['GL_RENDERER']}, "
          f"terrain {tri} triangles, median of {args.repeats} frames")
    print(f"{'vehicles':>8} {'frame ms':>9} {'fps':>6} {'solve ms/frame':>15} "
          f"{'upload ms':>10} {'draw groups':>12} {'colour tris':>12} {'shadow tris':>12} "
          f"{'parts drawn':>12} {'line segments':>14} {'draw calls':>11}")
    rows = {}
    splits = {}
    for count in counts:
        scene = replicated(base, count)
        scene.__dict__["terrain"] = terrain  # share the loaded terrain (a cached property)
        start = time.perf_counter()
        motions = solve_scene(scene)
        solve_ms = (time.perf_counter() - start) * 1000.0 / max(motions[0].frame_count, 1)
        view = SceneView(ctx, scene, motions, renderer=renderer)
        cam = view.camera("overview", 0, width / height)
        frame = view.frame_count // 2
        pose = view.frames.pose(frame)
        upload_ms = _median_ms(lambda pose=pose: renderer.upload(pose), args.repeats)

        def one_frame(view=view, cam=cam, frame=frame) -> None:
            view.draw(frame, cam, target.fbo, (width, height))
            target.read()

        one_frame()  # warm up: llvmpipe compiles shader variants on first use
        frame_ms = _median_ms(one_frame, args.repeats)
        rows[count] = frame_ms
        splits[count] = _split(renderer, one_frame, target, args.repeats)
        st = renderer.stats
        colour = st["vehicle_triangles"] + st["terrain_triangles"]
        parts = f"{st['instances_drawn']}/{st['instances']}"
        handed = sum(layer.levels.source_segments for layer, _ in renderer.line_layers.values())
        lines = f"{st['line_segments']}/{handed}"
        print(f"{count:>8} {frame_ms:>9.1f} {1000 / frame_ms:>6.1f} {solve_ms:>15.2f} "
              f"{upload_ms:>10.3f} {len(renderer.groups):>12} {colour:>12} "
              f"{st['shadow_triangles']:>12} {parts:>12} {lines:>14} {st['draw_calls']:>11}")
    names = list(next(iter(splits.values()))) if splits else []
    print("per pass, median ms (each pass ends in ctx.finish()):")
    print(f"{'vehicles':>8} " + " ".join(f"{n:>9}" for n in names))
    for count, split in splits.items():
        print(f"{count:>8} " + " ".join(f"{split.get(n, 0.0):9.1f}" for n in names))
    if 1 in rows and 100 in rows:
        ratio = rows[100] / rows[1]
        verdict = "ok" if ratio <= 2.0 else "over the 2x target"
        print(f"100 vehicles / 1 vehicle frame time: {ratio:.2f}x ({verdict})")
    target.release()
    renderer.release()
    ctx.release()
    return 0
