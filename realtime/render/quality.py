"""Quality tiers and the scaled 3D target the window draws its scene into.

A :class:`Tier` names what a frame may cost: anti-aliasing (MSAA samples or a post
FXAA), the shadow map's size, the terrain's shading (``full`` per pixel, or ``fast``:
colour, light, road cover and fog per vertex), a level-of-detail factor and how often the
panels are redrawn. ``TIERS`` runs
from the best to the cheapest; :func:`start_tier` picks the one a GL renderer string
suggests (a software rasteriser starts in ``software``). Headless renders use
``TIERS[0]`` at full resolution, so ``run.py render`` keeps full quality.

:class:`ViewTarget` is the window's 3D view at an internal resolution below the
window's: the scene is drawn into its framebuffer, then :meth:`ViewTarget.present`
scales it up into the window (bilinear, or FXAA where the tier asks), and the panels are
composited on top at the window's own resolution. Both are drawn as a textured
rectangle from a BGRA texture into a window without a depth buffer, which llvmpipe runs on
its fast 2D path (about 3 ms instead of 12 at 1280x720).
"""

from __future__ import annotations

from dataclasses import dataclass

import moderngl

from realtime.render.shaders import ShaderRegistry, set_uniforms

SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast", "software rasterizer", "swiftshader",
                      "lavapipe", "microsoft basic render", "gdi generic")


@dataclass(frozen=True)
class Tier:
    """What one quality level draws; ``detail`` scales the level-of-detail pixel budgets of
    vehicles, terrain and overlay lines (their errors are judged on a smaller screen)."""

    name: str
    samples: int  # MSAA samples of the 3D target; 0 = none
    fxaa: bool  # post-process anti-aliasing when the 3D view is scaled into the window
    shadow_size: int  # shadow map texels per side
    terrain: str  # "full": per-pixel lighting, road and grid; "fast": per-vertex light
    detail: float  # 1 = full level of detail; 0.5 = each level may look twice as coarse
    # How often the panels are rebuilt without input (Hz); 0 = every frame. Input, a change
    # of mode, selection or message rebuilds them at once (the window's Ui decides).
    panel_hz: float = 0.0
    # Panels sample the font atlas unfiltered (text on whole pixels looks the same; plot
    # lines lose a little smoothing): a third off their fill on a software rasteriser.
    panel_nearest: bool = False
    # Multiplies the terrain's on-screen level-of-detail tolerances (grid cell size and
    # height error, ``realtime.render.meshes``); the fast shading lights per vertex, so
    # twice as large cells look the same there, for a third fewer triangles.
    terrain_tolerance: float = 1.0
    # The sun's shadow map covers only the square around the casters in its frustum (the
    # whole sphere around the camera's target otherwise): the same shadows on fewer texels.
    shadow_fit: bool = False


TIERS = (
    Tier("full", samples=4, fxaa=False, shadow_size=2048, terrain="full", detail=1.0),
    Tier("balanced", samples=0, fxaa=True, shadow_size=2048, terrain="full", detail=1.0),
    # FXAA's nine dependent taps cost a software rasteriser about 100 ms at 1280x720 (each
    # texture tap there costs about as much as a simple full-screen pass): none here.
    # Panels at 10 Hz: redrawing their text and plots costs a software rasteriser about as
    # much as the 3D view; kept in a texture, they cost one texel fetch per pixel.
    # Its shadow map fits the casters: half the texels per side, each sharper for one car.
    Tier("software", samples=0, fxaa=False, shadow_size=512, terrain="fast", detail=0.6,
         panel_hz=10.0, panel_nearest=True, terrain_tolerance=2.0, shadow_fit=True),
)
FULL = TIERS[0]


def tier_named(name: str) -> Tier:
    for tier in TIERS:
        if tier.name == name:
            return tier
    raise ValueError(f"no quality tier {name!r}; tiers: {', '.join(t.name for t in TIERS)}")


def is_software(renderer: str) -> bool:
    """Whether a GL renderer string names a software rasteriser (llvmpipe, SwiftShader...)."""
    text = renderer.lower()
    return any(name in text for name in SOFTWARE_RENDERERS)


def start_tier(ctx: moderngl.Context) -> Tier:
    """The tier a window on this GL context starts in: ``software`` on a CPU rasteriser."""
    return tier_named("software") if is_software(ctx.info.get("GL_RENDERER", "")) else FULL


def blit_texture(ctx: moderngl.Context, size: tuple[int, int]) -> tuple[moderngl.Texture, int]:
    """An RGBA8 texture stored as BGRA, and its GL name (0: an ordinary moderngl texture).

    llvmpipe copies and blends a BGRA texture onto a BGRA window on its fast 2D path
    (fixed-point, a few times cheaper than the general shader path); moderngl only makes
    RGBA textures, so this one is made through PyOpenGL. The caller deletes a non-zero
    name with :func:`delete_blit_texture` (moderngl does not own it).
    """
    try:
        import OpenGL.GL as gl

        name = int(gl.glGenTextures(1))
        gl.glBindTexture(gl.GL_TEXTURE_2D, name)
        gl.glTexImage2D(gl.GL_TEXTURE_2D, 0, gl.GL_RGBA, int(size[0]), int(size[1]), 0,
                        gl.GL_BGRA, gl.GL_UNSIGNED_BYTE, None)
        gl.glBindTexture(gl.GL_TEXTURE_2D, 0)
        texture = ctx.external_texture(name, tuple(size), 4, 0, "f1")
    except Exception:  # no PyOpenGL for this context: an ordinary texture does the job
        return ctx.texture(tuple(size), 4), 0
    return texture, name


def delete_blit_texture(texture: moderngl.Texture, name: int) -> None:
    if name:
        import OpenGL.GL as gl

        gl.glDeleteTextures([name])
    else:
        texture.release()


class ViewTarget:
    """The 3D view's framebuffer at an internal size, scaled up into the window by ``present``.

    With MSAA (``samples`` > 0) the scene draws into multisampled buffers that are
    resolved into the colour texture before presenting.
    """

    def __init__(self, ctx: moderngl.Context, registry: ShaderRegistry) -> None:
        self.ctx = ctx
        self.registry = registry
        self.size = (0, 0)
        self.samples = 0
        self._objects: list = []
        self.texture: moderngl.Texture | None = None
        self._texture_name = 0
        self.fbo: moderngl.Framebuffer | None = None
        self._resolve: moderngl.Framebuffer | None = None
        self._vaos: dict[str, tuple[moderngl.Program, moderngl.VertexArray]] = {}

    def ensure(self, size: tuple[int, int], samples: int) -> moderngl.Framebuffer:
        """The framebuffer to draw the scene into, (re)allocated when size or samples change."""
        size = (max(int(size[0]), 16), max(int(size[1]), 16))
        samples = min(int(samples), self.ctx.max_samples) if samples > 1 else 0
        if size == self.size and samples == self.samples and self.fbo is not None:
            return self.fbo
        self._release_buffers()
        ctx = self.ctx
        if samples:  # a multisample resolve needs the same format on both sides: RGBA
            self.texture, self._texture_name = ctx.texture(size, 4), 0
        else:
            self.texture, self._texture_name = blit_texture(ctx, size)
        self.texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.texture.repeat_x = self.texture.repeat_y = False
        if samples:
            color = ctx.renderbuffer(size, 4, samples=samples)
            depth = ctx.depth_renderbuffer(size, samples=samples)
            self.fbo = ctx.framebuffer(color, depth)
            self._resolve = ctx.framebuffer(self.texture)
            self._objects = [self.fbo, color, depth, self._resolve]
        else:
            depth = ctx.depth_renderbuffer(size)
            self.fbo = ctx.framebuffer(self.texture, depth)
            self._resolve = None
            self._objects = [self.fbo, depth]
        self.size, self.samples = size, samples
        return self.fbo

    def present(self, dest: moderngl.Framebuffer, viewport: tuple[int, int, int, int],
                fxaa: bool, hidden_rows: int = 0) -> None:
        """Resolve if multisampled, then draw the view scaled into ``viewport`` of ``dest``;
        ``hidden_rows`` at the bottom of the view (not drawn) are left out: the window rows
        they would cover are not drawn either (an opaque panel covers them)."""
        if self.texture is None:
            return
        if self._resolve is not None:
            self.ctx.copy_framebuffer(self._resolve, self.fbo)
        name = "post_fxaa" if fxaa else "post"
        program = self.registry.get(name)
        held = self._vaos.get(name)
        if held is None or held[0] is not program:  # first use, or hot-reloaded
            if held is not None:
                held[1].release()
            held = self._vaos[name] = (program, self.ctx.vertex_array(program, []))
        dest.use()
        x, y, w, h = viewport
        rect = (0.0, 0.0, 1.0, 1.0)
        hidden_rows = min(max(int(hidden_rows), 0), self.size[1] - 1)
        if hidden_rows:
            # Window rows from the first shown row of the view up. Those below are left as
            # they are (the opaque panel composited over them covers them; a partial clear
            # would make a software rasteriser wait for the frame's work in flight).
            cut = min(int(round(hidden_rows * h / self.size[1])), h - 1)
            rect = (0.0, hidden_rows / self.size[1], 1.0, 1.0 - hidden_rows / self.size[1])
            viewport = (x, y + cut, w, h - cut)
        self.ctx.viewport = viewport
        self.ctx.enable_only(moderngl.NOTHING)
        self.texture.use(location=0)
        set_uniforms(program, u_image=0, u_texel=(1.0 / self.size[0], 1.0 / self.size[1]),
                     u_rect=rect)
        # post: one quad (the rectangle a software rasteriser copies fast); FXAA: a triangle.
        held[1].render(moderngl.TRIANGLES, vertices=3 if fxaa else 6)

    def _release_buffers(self) -> None:
        if self.fbo is not None and self.ctx.fbo in (self.fbo, self._resolve):
            (self.ctx.screen or self.ctx.detect_framebuffer(0)).use()
        for obj in self._objects:
            obj.release()
        if self.texture is not None:
            delete_blit_texture(self.texture, self._texture_name)
        self._objects = []
        self.fbo = self._resolve = self.texture = None
        self.size = (0, 0)

    def release(self) -> None:
        self._release_buffers()
        for _, vao in self._vaos.values():
            vao.release()
        self._vaos.clear()


class ScaledView:
    """The window's 3D view: a :class:`FrameGovernor` choosing size and tier, a ViewTarget.

    ``draw`` applies the governor's tier to the renderer, draws the scene at the internal
    resolution and scales it into the window; ``frame(ms)`` feeds the governor.
    """

    def __init__(self, ctx: moderngl.Context, renderer, target_fps: float | None = None,
                 tier: Tier | None = None) -> None:
        from realtime.render.governor import DEFAULT_TARGET_FPS, FrameGovernor

        tier = tier or start_tier(ctx)
        self.start_tier = tier.name  # the governor may move up or down from it
        # A software rasteriser starts a little below full size; the governor settles it.
        scale = 0.75 if tier.name == "software" else 1.0
        self.governor = FrameGovernor(tier, target_fps or DEFAULT_TARGET_FPS, scale=scale)
        self.renderer = renderer
        self.target = ViewTarget(ctx, renderer.shaders)
        self.window_size = (0, 0)

    def frame(self, frame_ms: float) -> bool:
        return self.governor.frame(frame_ms)

    def draw(self, view, screen: moderngl.Framebuffer, window_size: tuple[int, int],
             panels=None, covered_rows: int = 0) -> None:
        """Draw the 3D view at the internal resolution, scale it into the window, then
        composite ``panels`` (a :class:`realtime.render.panels.PanelLayer` holding panels of
        the window's size, or None). The window needs no depth buffer: the view has its own.

        ``covered_rows``: window rows at the bottom that the panels cover opaquely (the
        timeline); the 3D view is not drawn there (the camera is the same).
        """
        tier = self.governor.tier
        self.window_size = window_size
        self.renderer.apply_tier(tier)
        size = self.governor.size(window_size)
        fbo = self.target.ensure(size, tier.samples)
        # The view's rows wholly under the cover, less one for the bilinear scale-up.
        hidden = max(int(covered_rows * size[1] // max(window_size[1], 1)) - 1, 0) \
            if panels is not None and not tier.fxaa else 0
        self.renderer.render(view, fbo, size, hidden_rows=hidden)
        self.target.present(screen, (0, 0, *window_size), tier.fxaa, hidden_rows=hidden)
        if panels is not None:
            panels.composite(screen, opaque_rows=covered_rows)
        self.renderer.timer.lap("post")

    def describe(self) -> str:
        return self.governor.describe(self.window_size)

    def release(self) -> None:
        self.target.release()
