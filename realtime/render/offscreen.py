"""Offscreen render targets: multisampled colour + depth, resolved and read back as images."""

from __future__ import annotations

import moderngl
import numpy as np

from realtime.errors import RealtimeError

MAX_SIZE = 8192


def check_size(width: int, height: int) -> None:
    if not (16 <= width <= MAX_SIZE and 16 <= height <= MAX_SIZE):
        raise RealtimeError(
            f"image size {width}x{height} is out of range: width and height must be "
            f"16..{MAX_SIZE} pixels, e.g. 1280x720"
        )


class OffscreenTarget:
    """A framebuffer to draw into and read back: ``fbo`` (MSAA when samples > 1)."""

    def __init__(self, ctx: moderngl.Context, width: int, height: int, samples: int = 4) -> None:
        check_size(width, height)
        self.ctx = ctx
        self.size = (int(width), int(height))
        samples = min(int(samples), ctx.max_samples) if samples > 1 else 0
        self.samples = samples
        self._color = ctx.renderbuffer(self.size, 4, samples=samples)
        self._depth = ctx.depth_renderbuffer(self.size, samples=samples)
        self.fbo = ctx.framebuffer(self._color, self._depth)
        if samples:
            self._resolved = ctx.renderbuffer(self.size, 4)
            self._resolve_depth = ctx.depth_renderbuffer(self.size)
            self.resolve_fbo = ctx.framebuffer(self._resolved, self._resolve_depth)
        else:
            self.resolve_fbo = self.fbo

    def read(self) -> np.ndarray:
        """(H, W, 3) uint8 image, top row first."""
        if self.samples:
            self.ctx.copy_framebuffer(self.resolve_fbo, self.fbo)
        data = self.resolve_fbo.read(components=3, alignment=1)
        image = np.frombuffer(data, dtype=np.uint8).reshape(self.size[1], self.size[0], 3)
        return image[::-1].copy()

    def read_depth(self) -> np.ndarray:
        """(H, W) float depth in [0, 1] (1 = far), top row first; resolves the first sample."""
        if self.samples:
            self.ctx.copy_framebuffer(self.resolve_fbo, self.fbo)
        data = self.resolve_fbo.read(attachment=-1, components=1, dtype="f4")
        depth = np.frombuffer(data, dtype="f4").reshape(self.size[1], self.size[0])
        return depth[::-1].copy()

    def release(self) -> None:
        # moderngl rebinds the current framebuffer when it creates the next one: never leave
        # a released framebuffer bound.
        if self.ctx.fbo in (self.fbo, self.resolve_fbo):
            default = self.ctx.screen or self.ctx.detect_framebuffer(0)
            default.use()
        objs = [self.fbo, self._color, self._depth]
        if self.samples:
            objs += [self.resolve_fbo, self._resolved, self._resolve_depth]
        for obj in objs:
            obj.release()


def parse_size(text: str, option: str = "--size") -> tuple[int, int]:
    """``"WxH"`` -> (W, H); a clear RealtimeError otherwise."""
    parts = text.lower().split("x")
    try:
        width, height = (int(p) for p in parts)
    except ValueError:
        raise RealtimeError(f"{option} {text!r}: expected WIDTHxHEIGHT in pixels, e.g. 1280x720"
                            ) from None
    check_size(width, height)
    return width, height
