"""A scene on screen: solved motions, car models and overlays wired into a SceneRenderer.

:class:`SceneView` takes the scene's solved motions (``realtime.solver.scene.solve_scene``;
the renderer never solves), uploads terrain, vehicle meshes (instanced per distinct mesh)
and path/gizmo overlays, then draws any frame with any camera. It is used by the window
program, ``run.py render`` and the tests.
Named cameras: the scene's own ``[[cameras]]``, plus ``overview`` (frames every path),
``top`` (straight down) and ``follow:VEHICLE`` (rigid, behind a vehicle); all are
functions of the frame alone, so any chunk of frames renders the same on its own.
"""

from __future__ import annotations

from collections.abc import Sequence

import moderngl
import numpy as np
import trimesh

from realtime.errors import RealtimeError
from realtime.model.motion import Motion
from realtime.model.scene import Scene, SceneTrack
from realtime.render import overlays
from realtime.render.camera import View, follow_view, overview_view, top_view
from realtime.render.frames import MotionFrames
from realtime.render.renderer import SceneRenderer

BUILTIN_CAMERAS = ("overview", "top", "follow:VEHICLE")


def vehicle_parts(tracks: Sequence[SceneTrack]) -> list[tuple[trimesh.Trimesh, list]]:
    """(body, [FL, FR, RL, RR]) meshes per track; one CarModel per distinct rig + model."""
    from realtime.carmodel import load_car_model

    cache: dict[tuple, tuple[trimesh.Trimesh, list]] = {}
    out = []
    for track in tracks:
        key = (str(track.rig_path), str(track.model), id(track.rig))
        if key not in cache:
            model = load_car_model(track.rig, track.model)
            cache[key] = (model.body, list(model.wheels))
        out.append(cache[key])
    return out


class SceneView:
    """GPU-ready scene: ``draw(frame, view, fbo, size)`` for any frame of the take.

    ``release()`` frees the renderer only when the view created it; one handed in as
    ``renderer`` stays its owner's (it may draw other scenes)."""

    def __init__(self, ctx: moderngl.Context, scene: Scene, motions: Sequence[Motion],
                 shadow_size: int = 2048, renderer: SceneRenderer | None = None) -> None:
        self.scene = scene
        self.motions = list(motions)
        if len(self.motions) != len(scene.tracks):
            raise ValueError(f"{len(self.motions)} motions for {len(scene.tracks)} tracks")
        self.frames = MotionFrames(self.motions)
        self._owns_renderer = renderer is None
        self.renderer = renderer if renderer is not None else SceneRenderer(
            ctx, shadow_size=shadow_size)
        self.renderer.set_terrain(scene.terrain)
        self.renderer.set_vehicles(vehicle_parts(scene.tracks),
                                   np.array([t.color for t in scene.tracks]))
        self.selected: int | None = None
        self.refresh_overlays()

    @property
    def frame_count(self) -> int:
        return self.frames.frame_count

    def refresh_overlays(self, show_paths: bool = True, show_keys: bool = True) -> None:
        """Rebuild the static overlay lines (after a solve, or a selection change)."""
        intent, over = [], []
        for i, (track, motion) in enumerate(zip(self.scene.tracks, self.motions, strict=True)):
            alpha = 1.0 if self.selected in (None, i) else 0.45
            if show_paths:
                path_intent, path_feasible = overlays.path_segments(motion, alpha)
                intent.append(path_intent)
                over.append(path_feasible)
            if show_keys:
                color = (*[0.55 + 0.45 * c for c in track.color], alpha)
                over.append(overlays.key_gizmos(track.keys, motion, color))
        self.renderer.set_lines("intent", *overlays.merge(intent))
        self.renderer.set_lines("overlay", *overlays.merge(over))

    def camera(self, name: str, frame: int, aspect: float) -> View:
        """A named camera at ``frame``; raises RealtimeError listing the valid names."""
        for cam in self.scene.cameras:
            if cam.name == name:
                return View(cam.position, cam.target, fov_deg=cam.fov_deg)
        if name == "overview":
            return overview_view(self.frames.positions(), aspect=aspect)
        if name == "top":
            return top_view(self.frames.positions(), aspect=aspect)
        if name.startswith("follow:"):
            vehicle = name.split(":", 1)[1]
            names = [t.name for t in self.scene.tracks]
            if vehicle not in names:
                raise RealtimeError(f"camera {name!r}: no vehicle {vehicle!r}; vehicles: "
                                    f"{', '.join(names)}")
            pose = self.frames.pose(frame)
            return follow_view(pose.chassis[names.index(vehicle)])
        raise RealtimeError(f"no camera {name!r}; cameras: {', '.join(self.camera_names())}")

    def camera_names(self) -> list[str]:
        return [c.name for c in self.scene.cameras] + [
            n for n in BUILTIN_CAMERAS if n not in {c.name for c in self.scene.cameras}]

    def draw(self, frame: int, view: View, fbo: moderngl.Framebuffer,
             size: tuple[int, int]) -> None:
        self.renderer.upload(self.frames.pose(frame))
        self.renderer.render(view, fbo, size)

    def release(self) -> None:
        if self._owns_renderer:
            self.renderer.release()
