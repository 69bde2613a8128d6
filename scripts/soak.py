"""Soak: the interactive program plays and drives for many frames; memory and GL names
must stay flat.

    xvfb-run -a python scripts/soak.py --frames 20000 [--scene scenes/default]

Runs :class:`realtime.app.loop.App` in a real (Xvfb) window with a fixed frame step of
1/60 s, in chunks: every chunk alternates playing the take and driving the selected
vehicle live from a control script (throttle, steering both ways, braking), selecting
the next vehicle each time, after a warm-up in both modes. After each chunk it records
the resident memory and how many GL buffers, textures, framebuffers, vertex arrays and
programs exist (``glIs*`` over every name handed out). Prints one line per chunk and a
JSON summary; exit code 1 when memory grew more than 5 % after warm-up or a GL object
count grew.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

PAGE = os.sysconf("SC_PAGE_SIZE")
KINDS = ("buffer", "texture", "framebuffer", "vertex_array", "program")


def resident_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE / 1e6


def live_objects(ctx) -> dict[str, int]:
    """How many GL objects of each kind exist: every name up to the next free one, asked
    with ``glIs*`` (PyOpenGL, on the window's current context)."""
    from OpenGL import GL

    buf = ctx.buffer(reserve=16)
    tex = ctx.texture((2, 2), 4)
    fbo = ctx.framebuffer(color_attachments=[tex])
    prog = ctx.program(vertex_shader="#version 330\nin vec2 p; void main() "
                       "{ gl_Position = vec4(p, 0, 1); }",
                       fragment_shader="#version 330\nout vec4 c; void main() { c = vec4(1); }")
    vao = ctx.vertex_array(prog, [(buf, "2f", "p")])
    tops = {"buffer": (buf.glo, GL.glIsBuffer), "texture": (tex.glo, GL.glIsTexture),
            "framebuffer": (fbo.glo, GL.glIsFramebuffer),
            "vertex_array": (vao.glo, GL.glIsVertexArray), "program": (prog.glo, GL.glIsProgram)}
    for obj in (vao, prog, fbo, tex, buf):
        obj.release()
    ctx.finish()
    return {kind: sum(bool(test(i)) for i in range(1, top + 64)) for kind, (top, test)
            in tops.items()}


def soak(scene_path: str, frames: int, chunk: int, size: tuple[int, int], warmup: int,
         target_fps: float) -> dict:
    from realtime.app.input import ControlScript
    from realtime.app.loop import App
    from realtime.model.scene import load_scene
    from realtime.render.context import open_window

    scene = load_scene(scene_path)
    window = open_window(*size, "soak", vsync=False)
    seconds = frames / 60.0 + 10
    entries = []
    t = 0.0
    pattern = ["throttle=1", "throttle=0.6,steer=1", "throttle=0.6,steer=-1", "brake=1"]
    while t < seconds:
        entries.append(f"{t:g}:{pattern[int(t / 2) % len(pattern)]}")
        t += 2.0
    script = ControlScript.parse("; ".join(entries), "soak script")
    app = App(window, scene, script=script, ui=True, target_fps=target_fps)
    rows = []
    try:
        for half in (0, 1):  # warm-up: both modes, the governor settles on its tier
            if half:
                app.start_drive()
            app.run(max(1, warmup // 2), None, 1 / 60)
        app.stop_drive()
        rows.append({"frames": 0, "rss_mb": round(resident_mb(), 1), "mode": "warm-up",
                     **live_objects(app.ctx)})
        print(json.dumps(rows[-1]), flush=True)
        done = 0
        index = 0
        while done < frames:
            n = min(chunk, frames - done)
            if index % 2:
                app.select(index // 2)
                app.start_drive()
            elif app.live is not None:
                app.stop_drive()
            result = app.run(n, None, 1 / 60)
            done += result.frames
            rows.append({"frames": done, "rss_mb": round(resident_mb(), 1),
                         "mode": app.state.mode, **live_objects(app.ctx)})
            print(json.dumps(rows[-1]), flush=True)
            index += 1
    finally:
        app.close()
        window.close()
    warm = rows[0]
    growth = (rows[-1]["rss_mb"] - warm["rss_mb"]) / warm["rss_mb"]
    climbing = sorted(k for k in KINDS if rows[-1][k] > warm[k])
    return {"frames": done, "rss_warm_mb": warm["rss_mb"], "rss_end_mb": rows[-1]["rss_mb"],
            "growth": growth, "objects_growing": climbing}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scene", default="scenes/default")
    parser.add_argument("--frames", type=int, default=20000)
    parser.add_argument("--chunk", type=int, default=1000)
    parser.add_argument("--size", default="320x180")
    parser.add_argument("--warmup", type=int, default=1000, help="frames before measuring")
    parser.add_argument("--target-fps", type=float, default=1.0,
                        help="the governor's target (default 1: it settles on the top tier, "
                        "so tier changes under a loaded machine do not count as growth)")
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    summary = soak(args.scene, args.frames, args.chunk, (width, height), args.warmup,
                   args.target_fps)
    print(json.dumps(summary))
    return 0 if summary["growth"] < 0.05 and not summary["objects_growing"] else 1


if __name__ == "__main__":
    sys.exit(main())
