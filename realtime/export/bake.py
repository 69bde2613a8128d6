"""What an export holds: baked motion per vehicle, its meshes, the frame range, the terrain.

:func:`bake_scene` solves a scene (``realtime.solve_many``), keeps the requested frame
range and binds each vehicle's car model (or placeholder geometry); every writer takes
the resulting :class:`ExportScene`, so they all export exactly the same thing.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from realtime.errors import RealtimeError
from realtime.model.frame_range import parse_frame_range
from realtime.model.motion import Motion

if TYPE_CHECKING:
    import trimesh

    from realtime.model.scene import Scene

@dataclass(frozen=True)
class VehicleExport:
    """One vehicle: its motion and the meshes that follow it.

    ``body`` is in the vehicle frame (+Y forward, +Z up), ``wheels`` (FL, FR, RL, RR) in
    their hub frames (origin at the wheel centre, +X along the axle). Vehicles whose
    meshes are the same objects share them in the file.
    """

    motion: Motion
    body: trimesh.Trimesh | None = None
    wheels: tuple[trimesh.Trimesh, ...] = ()
    color: tuple[float, float, float] = (0.8, 0.2, 0.2)

    @property
    def name(self) -> str:
        return self.motion.name


@dataclass(frozen=True)
class ExportScene:
    """Everything an exporter writes. Frame numbers are ``round(time * fps)``.

    ``full_motions``, when given, are the vehicles' whole solved motions (the exported
    ones are cut to the frame range): the CSV table numbers its frames from them.
    """

    name: str
    fps: float
    vehicles: tuple[VehicleExport, ...]
    terrain_vertices: np.ndarray | None = None  # (N, 3) world, Z up
    terrain_faces: np.ndarray | None = None  # (M, 3)
    source: str = ""
    extras: dict[str, Any] = field(default_factory=dict)
    full_motions: tuple[Motion, ...] = ()  # the unsliced solve, for the channel table

    def __post_init__(self) -> None:
        if not self.vehicles:
            raise RealtimeError("nothing to export: the take has no vehicles")
        counts = {v.motion.frame_count for v in self.vehicles}
        if counts == {0}:
            raise RealtimeError("nothing to export: the frame range holds no frames")
        if len(counts) != 1:
            raise RealtimeError(f"vehicles have different frame counts {sorted(counts)}")
        names = [v.name for v in self.vehicles]
        if len(set(names)) != len(names):
            raise RealtimeError(f"vehicle names must be unique, got {names}")

    @property
    def frames(self) -> np.ndarray:
        """(F,) integer frame numbers."""
        return np.rint(self.vehicles[0].motion.time * self.fps).astype(int)

    @property
    def times(self) -> np.ndarray:
        """(F,) seconds."""
        return np.asarray(self.vehicles[0].motion.time, dtype=float)

    @property
    def first_frame(self) -> int:
        return int(self.frames[0])

    @property
    def last_frame(self) -> int:
        return int(self.frames[-1])

    @property
    def has_terrain(self) -> bool:
        return self.terrain_vertices is not None and self.terrain_faces is not None

    def metadata(self) -> dict[str, Any]:
        """Frame rate, range and source, as every format records them."""
        return {
            "fps": self.fps,
            "frame_start": self.first_frame,
            "frame_end": self.last_frame,
            "scene": self.name,
            "source": self.source,
            "up_axis_source": "Z",
            "units": "metres",
            **self.extras,
        }


def vertex_colors(mesh: Any) -> np.ndarray | None:
    """(N, 4) RGBA in 0..1 of a trimesh's vertex (or face) colours, else ``None``."""
    visual = getattr(mesh, "visual", None)
    if visual is None or getattr(visual, "kind", None) not in ("vertex", "face"):
        return None
    colors = np.asarray(visual.vertex_colors, dtype=float)
    if colors.shape != (len(mesh.vertices), 4):
        return None
    return colors / 255.0


def slice_motion(motion: Motion, start: int, stop: int) -> Motion:
    """Frames ``start..stop-1`` of a motion (every per-frame array is cut)."""
    count = motion.frame_count
    changes = {}
    for f in dataclasses.fields(motion):
        value = getattr(motion, f.name)
        if isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == count \
                and f.name != "wheel_rest":
            changes[f.name] = value[start:stop]
    return dataclasses.replace(motion, **changes)


def bake_scene(
    scene: Scene,
    frames: str | None = None,
    *,
    terrain: bool = False,
    placeholder: bool = False,
) -> ExportScene:
    """Solve ``scene`` and gather what the exporters write.

    ``frames``: ``"A-B"``; ``terrain``: include the terrain mesh (flat ground has none);
    ``placeholder``: use placeholder geometry even where a rig has a car model.
    """
    import realtime
    from realtime.carmodel import load_car_model, placeholder_car_model

    if not scene.tracks:
        raise RealtimeError(f"{scene.take_path}: nothing to export: the take has no tracks")
    # By default on until every vehicle rests at its last key; --frames cuts it.
    motions = realtime.solve_many(
        scene.rigs, scene.keys, terrain=scene.terrain, fps=scene.fps,
        names=[tr.name for tr in scene.tracks],
    )
    frame_range = parse_frame_range(frames, motions[0].frame_count)
    models: dict[tuple[int, str | None, bool], Any] = {}
    vehicles = []
    for track, motion in zip(scene.tracks, motions, strict=True):
        key = (id(track.rig), None if track.model is None else str(track.model), placeholder)
        if key not in models:
            if placeholder:
                models[key] = placeholder_car_model(track.rig)
            else:  # the scene's model for this track, else the rig's binding or placeholder
                models[key] = load_car_model(track.rig, track.model)
        model = models[key]
        vehicles.append(
            VehicleExport(
                motion=slice_motion(motion, frame_range.start, frame_range.stop),
                body=model.body,
                wheels=tuple(model.wheels),
                color=tuple(track.color),
            )
        )
    vertices = faces = None
    if terrain and scene.terrain is not None:
        vertices = np.asarray(scene.terrain.vertices, dtype=float)
        faces = np.asarray(scene.terrain.faces, dtype=np.int64)
    return ExportScene(
        name=scene.name,
        fps=scene.fps,
        vehicles=tuple(vehicles),
        terrain_vertices=vertices,
        terrain_faces=faces,
        source=scene.path.name,
        full_motions=tuple(motions),
    )

