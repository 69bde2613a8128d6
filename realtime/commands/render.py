"""``run.py render SCENE --frames A-B --out DIR``: headless PNG frames and MP4 playblasts.

Rendering goes through a standalone EGL context. Each frame depends only on the scene
and its frame number (cameras are stateless), so a farm can render any chunk on its own
and the frames match a full render. PNG and video encoding run on a worker thread while
the next frame renders; video uses the ffmpeg bundled with imageio-ffmpeg (x264).

PNG frames are written atomically with a manifest entry each (``realtime.farm.manifest``),
so ``--skip-complete`` renders only the frames that are missing, stale or damaged. Each
frame prints one line on stdout when it starts, when it is written and when it fails
(``frame N start``, ``frame N done ...``, ``frame N error: ...``), for farm log parsers.
"""

from __future__ import annotations

import argparse
import queue
import threading
import time
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from realtime.errors import RealtimeError
from realtime.farm.manifest import MANIFEST_DIR
from realtime.model.atomic import atomic_files, check_folder, check_target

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
    parser.add_argument("--skip-complete", action="store_true",
                        help="render only frames whose file and manifest entry are not "
                        "complete for this scene and these settings (PNG frames only)")
    parser.add_argument("--quiet", action="store_true", help="print only the summary")


class _Writer:
    """Worker thread writing PNGs and feeding ffmpeg, so encoding overlaps rendering.

    The first failure (a full or read-only disk) stops all writing; :meth:`put` and
    :meth:`close` then raise one line naming the folder (or video) and the frame.
    """

    def __init__(self, store, video: Path | None, size: tuple[int, int],
                 fps: float, log=None, video_name: Path | None = None) -> None:
        self.store, self.video, self.log = store, video, log
        self.video_name = video_name or video  # what the user called the video
        self.queue: queue.Queue = queue.Queue(maxsize=8)
        self.error: RealtimeError | None = None
        self._encoder = None
        if video is not None:
            import imageio_ffmpeg

            self._encoder = imageio_ffmpeg.write_frames(
                str(video), size, fps=fps, codec="libx264", pix_fmt_out="yuv420p",
                quality=None, macro_block_size=2, ffmpeg_log_level="fatal",
                output_params=["-preset", "veryfast", "-crf", "18"])
            self._encoder.send(None)
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        import io

        from PIL import Image

        while True:
            item = self.queue.get()
            if item is None:
                break
            frame, image, started = item
            if self.error is not None:
                continue
            entry = None
            try:
                if self.store is not None:
                    data = io.BytesIO()
                    Image.fromarray(image).save(data, format="PNG", compress_level=3)
                    entry = self.store.write(frame, data.getvalue())
            except Exception as exc:  # reported on the main thread
                self._fail(frame, exc, frames_error(self.store.folder, frame, exc))
                continue
            try:
                if self._encoder is not None:
                    self._encoder.send(np.ascontiguousarray(image))
            except Exception as exc:
                self._fail(frame, exc, video_error(self.video_name, exc, frame))
                continue
            if self.log is not None:
                written = f" {entry['file']} {entry['size']} bytes" if entry else ""
                self.log(f"frame {frame} done {time.perf_counter() - started:.3f} s{written}")

    def _fail(self, frame: int, exc: BaseException, error: RealtimeError) -> None:
        self.error = error
        if self.log is not None:
            self.log(f"frame {frame} error: {error}")

    def put(self, frame: int, image: np.ndarray, started: float) -> None:
        if self.error is not None:
            raise self.error
        self.queue.put((frame, image, started))

    def close(self) -> None:
        self.queue.put(None)
        self.thread.join()
        if self._encoder is not None:
            try:
                self._encoder.close()
            except Exception as exc:
                if self.error is None:
                    self.error = video_error(self.video_name, exc)
        if self.error is not None:
            raise self.error


def _reason(exc: BaseException) -> str:
    """The system's words for a failed write, on one line."""
    from realtime.errors import FileFormatError
    from realtime.model.atomic import WriteError

    if isinstance(exc, WriteError):
        return exc.reason
    if isinstance(exc, FileFormatError):  # a frame's own path in the way (a folder, ...)
        return f"{Path(exc.path).name}: {exc.problem}" if exc.path else exc.problem
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    text = str(exc).strip()
    for line in text.splitlines():  # ffmpeg's message: the line that says what went wrong
        if "No space" in line or "ermission" in line or "Read-only" in line:
            return line.strip()[:200]
    return (text.splitlines()[0][:200] if text else type(exc).__name__)


def frames_error(folder: Path, frame: int, exc: BaseException) -> RealtimeError:
    return RealtimeError(f"{folder}: cannot write frame {frame}: {_reason(exc)}; the frames "
                         "before it are complete (rerun with --skip-complete to go on)")


def video_error(video: Path, exc: BaseException, frame: int | None = None) -> RealtimeError:
    """ffmpeg (its errors silenced: one line per buffer on a full disk) stops reading when
    it cannot write; the folder says why."""
    import os

    reason = _reason(exc)
    folder = video.parent if str(video.parent) else Path(".")
    try:
        fs = os.statvfs(folder)
        if fs.f_bavail * fs.f_frsize < 1 << 20:
            reason = "No space left on device"
        elif not os.access(folder, os.W_OK):
            reason = "Read-only file system or folder"
    except OSError:
        pass
    at = f" at frame {frame}" if frame is not None else ""
    return RealtimeError(f"{video}: cannot write the video{at}: {reason}; no video was "
                         "written")


def render_scene(scene_path: str | Path, frames: str | None, out: str | Path | None,
                 size: str = DEFAULT_SIZE, camera: str = "overview",
                 video: str | Path | None = None, samples: int = 4, log=None,
                 skip_complete: bool = False) -> dict:
    """Render a frame range; returns a summary (frames, skipped, seconds, paths).

    ``log`` receives one line per frame at its start, end and error.
    """
    from realtime.farm.manifest import FrameStore, render_key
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
        if skip_complete:
            raise RealtimeError("--skip-complete renders PNG frames only; leave out --video "
                                "(make the playblast from the complete frames afterwards)")
    if skip_complete and out is None:
        raise RealtimeError("--skip-complete needs --out DIR (the frames to check)")
    # Where the output goes is checked (and created) before the solve and the GL context.
    out_dir = check_folder(out) if out is not None else None
    if out_dir is not None and (out_dir / MANIFEST_DIR).exists():
        check_folder(out_dir / MANIFEST_DIR)
    if video_path is not None:
        check_folder(video_path.parent)
        check_target(video_path)
    scene = load_scene(scene_path)
    motions = solve_scene(scene)  # by default on until every vehicle rests at its last key
    frame_range = parse_frame_range(frames, max(m.frame_count for m in motions))
    store = None
    if out_dir is not None:
        store = FrameStore(out_dir, render_key(scene, render_settings(width, height, camera,
                                                                      samples)))
    to_render = list(frame_range)
    if skip_complete:
        store.remove_temps(frame_range)
        to_render = [s.frame for s in store.states(frame_range) if not s.complete]
        if log is not None:
            for frame in sorted(set(frame_range) - set(to_render)):
                log(f"frame {frame} skip complete")
    if not to_render:
        return {"frames": 0, "skipped": len(frame_range), "first": frame_range.start,
                "last": frame_range.stop - 1, "seconds": 0.0, "out": str(out_dir),
                "video": None}
    ctx = standalone_context()
    view = SceneView(ctx, scene, motions)
    started = time.perf_counter()
    with ExitStack() as outputs:
        # The video is encoded into a temporary beside it and renamed when complete.
        temp_video = (outputs.enter_context(atomic_files(video_path))[0]
                      if video_path is not None else None)
        target = None
        try:
            view.camera(camera, frame_range.start, width / height)  # fail early on a bad name
            target = OffscreenTarget(ctx, width, height, samples=samples)
            writer = _Writer(store, temp_video, (width, height), scene.fps, log, video_path)
            try:
                for frame in to_render:
                    if log is not None:
                        log(f"frame {frame} start")
                    frame_started = time.perf_counter()
                    try:
                        view.draw(frame, view.camera(camera, frame, width / height), target.fbo,
                                  (width, height))
                        image = target.read()
                    except Exception as exc:
                        if log is not None:
                            log(f"frame {frame} error: {exc}")
                        raise
                    writer.put(frame, image, frame_started)
            finally:
                writer.close()
        finally:
            if target is not None:
                target.release()
            view.release()
            ctx.release()
    seconds = time.perf_counter() - started
    return {"frames": len(to_render), "skipped": len(frame_range) - len(to_render),
            "first": frame_range.start, "last": frame_range.stop - 1, "seconds": seconds,
            "out": str(out_dir) if out_dir else None,
            "video": str(video_path) if video_path else None}


def render_settings(width: int, height: int, camera: str, samples: int) -> dict:
    """The settings that change a frame's pixels (part of its manifest key)."""
    return {"kind": "render", "size": [width, height], "camera": camera, "samples": samples}


def _stdout_log(lock: threading.Lock):
    def log(message: str) -> None:
        with lock:
            print(message, flush=True)
    return log


def run(args: argparse.Namespace) -> int:
    log = None if args.quiet else _stdout_log(threading.Lock())
    summary = render_scene(args.scene, args.frames, args.out, args.size, args.camera, args.video,
                           args.samples, log, skip_complete=args.skip_complete)
    per = summary["seconds"] / max(summary["frames"], 1)
    where = ", ".join(p for p in (summary["out"], summary["video"]) if p)
    skipped = f", {summary['skipped']} already complete" if summary["skipped"] else ""
    print(f"rendered frames {summary['first']}-{summary['last']} ({summary['frames']}{skipped}) "
          f"in {summary['seconds']:.2f} s ({per * 1000:.0f} ms/frame) -> {where}", flush=True)
    return 0
