"""``run.py render SCENE --frames A-B --out DIR``: headless PNG frames and MP4 playblasts.

Rendering goes through a standalone EGL context. Each frame depends only on the scene
and its frame number (cameras are stateless), so a farm can render any chunk on its own
and the frames match a full render. PNG and video encoding run on a worker thread while
the next frame renders; video uses the ffmpeg bundled with imageio-ffmpeg (x264).
"""

from __future__ import annotations

import argparse
import queue
import sys
import threading
import time
from pathlib import Path

import numpy as np

from realtime.errors import RealtimeError

DEFAULT_SIZE = "1280x720"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="scene folder (or its scene.toml)")
    parser.add_argument("--frames", default=None,
                        help="frame range A-B (inclusive) or one frame N; default: the whole "
                        "take, on until every vehicle rests at its last key")
    parser.add_argument("--out", default=None, help="folder for PNG frames (frame_NNNNN.png)")
    parser.add_argument("--size", default=DEFAULT_SIZE,
                        help=f"WIDTHxHEIGHT (default {DEFAULT_SIZE})")
    parser.add_argument("--camera", default="overview",
                        help="a scene camera name, overview, top or follow:VEHICLE")
    parser.add_argument("--video", default=None, help="also write an MP4 playblast to this file")
    parser.add_argument("--samples", type=int, default=4, help="MSAA samples (default 4)")
    parser.add_argument("--quiet", action="store_true", help="print only the summary")


class _Writer:
    """Worker thread writing PNGs and feeding ffmpeg, so encoding overlaps rendering."""

    def __init__(self, out: Path | None, video: Path | None, size: tuple[int, int],
                 fps: float) -> None:
        self.out, self.video = out, video
        self.queue: queue.Queue = queue.Queue(maxsize=8)
        self.error: BaseException | None = None
        self._encoder = None
        if video is not None:
            import imageio_ffmpeg

            self._encoder = imageio_ffmpeg.write_frames(
                str(video), size, fps=fps, codec="libx264", pix_fmt_out="yuv420p",
                quality=None, macro_block_size=2,
                output_params=["-preset", "veryfast", "-crf", "18"])
            self._encoder.send(None)
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        from PIL import Image

        while True:
            item = self.queue.get()
            if item is None:
                break
            frame, image = item
            if self.error is not None:
                continue
            try:
                if self.out is not None:
                    Image.fromarray(image).save(self.out / f"frame_{frame:05d}.png",
                                                compress_level=3)
                if self._encoder is not None:
                    self._encoder.send(np.ascontiguousarray(image))
            except BaseException as exc:  # reported on the main thread
                self.error = exc

    def put(self, frame: int, image: np.ndarray) -> None:
        if self.error is not None:
            raise RealtimeError(f"writing frames failed: {self.error}")
        self.queue.put((frame, image))

    def close(self) -> None:
        self.queue.put(None)
        self.thread.join()
        if self._encoder is not None:
            self._encoder.close()
        if self.error is not None:
            raise RealtimeError(f"writing frames failed: {self.error}")


def render_scene(scene_path: str | Path, frames: str | None, out: str | Path | None,
                 size: str = DEFAULT_SIZE, camera: str = "overview",
                 video: str | Path | None = None, samples: int = 4, log=None) -> dict:
    """Render a frame range; returns a summary (frames, seconds, paths)."""
    from realtime.model.frame_range import parse_frame_range
    from realtime.model.scene import load_scene
    from realtime.render.context import standalone_context
    from realtime.render.offscreen import OffscreenTarget, parse_size
    from realtime.render.sceneview import SceneView
    from realtime.solver.scene import solve_scene

    width, height = parse_size(size)
    if out is None and video is None:
        raise RealtimeError("nothing to write: give --out DIR for PNG frames and/or "
                            "--video FILE.mp4")
    video_path = Path(video) if video is not None else None
    if video_path is not None:
        if video_path.suffix.lower() != ".mp4":
            raise RealtimeError(f"--video {video}: expected a file name ending in .mp4")
        if width % 2 or height % 2:
            raise RealtimeError(f"--size {size}: an MP4 needs even width and height")
        video_path.parent.mkdir(parents=True, exist_ok=True)
    scene = load_scene(scene_path)
    motions = solve_scene(scene)  # by default on until every vehicle rests at its last key
    frame_range = parse_frame_range(frames, max(m.frame_count for m in motions))
    out_dir = Path(out) if out is not None else None
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    ctx = standalone_context()
    view = SceneView(ctx, scene, motions)
    view.camera(camera, frame_range.start, width / height)  # fail early on a bad name
    target = OffscreenTarget(ctx, width, height, samples=samples)
    writer = _Writer(out_dir, video_path, (width, height), scene.fps)
    started = time.perf_counter()
    try:
        for frame in frame_range:
            view.draw(frame, view.camera(camera, frame, width / height), target.fbo,
                      (width, height))
            writer.put(frame, target.read())
            if log is not None:
                log(f"frame {frame}")
    finally:
        writer.close()
        target.release()
        view.release()
        ctx.release()
    seconds = time.perf_counter() - started
    return {"frames": len(frame_range), "first": frame_range.start, "last": frame_range.stop - 1,
            "seconds": seconds, "out": str(out_dir) if out_dir else None,
            "video": str(video_path) if video_path else None}


def run(args: argparse.Namespace) -> int:
    log = None if args.quiet else (lambda msg: print(msg, file=sys.stderr))
    summary = render_scene(args.scene, args.frames, args.out, args.size, args.camera, args.video,
                           args.samples, log)
    per = summary["seconds"] / max(summary["frames"], 1)
    where = ", ".join(p for p in (summary["out"], summary["video"]) if p)
    print(f"rendered frames {summary['first']}-{summary['last']} ({summary['frames']}) in "
          f"{summary['seconds']:.2f} s ({per * 1000:.0f} ms/frame) -> {where}")
    return 0
