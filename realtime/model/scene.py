"""Scene: a folder with ``scene.toml`` naming the terrain, the take and optional cameras.

::

    format = 1
    name = "default"
    terrain = "terrain/hills.npz"      # a mesh or heightfield file, or "flat"
    take = "demo.take.json"
    [terrain_options]                  # optional: scale, up ("+Z" | "+Y")
    [vehicles.bus]                     # optional per-track settings
    model = "../models/bus.glb"        # drive another model with this track's rig
    color = [0.9, 0.7, 0.1]
    [[cameras]]
    name = "overview"; position = [x, y, z]; target = [x, y, z]; fov_deg = 50

Paths are relative to the scene folder; the take's rig paths to the take's folder.
"""

from __future__ import annotations

import os
import stat
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from realtime.errors import FileFormatError
from realtime.model.fields import FieldReader, parse_document, read_text
from realtime.model.rig import Rig, load_rig
from realtime.model.take import DriverKey, Take, load_take

PALETTE = (
    (0.85, 0.22, 0.18), (0.18, 0.45, 0.85), (0.95, 0.75, 0.15), (0.2, 0.7, 0.35),
    (0.6, 0.3, 0.75), (0.95, 0.5, 0.15), (0.2, 0.75, 0.8), (0.85, 0.85, 0.85),
)


@dataclass(frozen=True)
class Camera:
    name: str
    position: tuple[float, float, float]
    target: tuple[float, float, float]
    fov_deg: float = 50.0


@dataclass(frozen=True)
class SceneTrack:
    """A track with its rig loaded: everything the solver needs for one vehicle."""

    name: str
    rig: Rig
    keys: tuple[DriverKey, ...]
    rig_path: Path
    model: Path | None = None
    color: tuple[float, float, float] = (0.8, 0.2, 0.2)


@dataclass
class Scene:
    path: Path
    name: str
    take: Take
    take_path: Path
    tracks: list[SceneTrack]
    terrain_path: Path | None = None
    terrain_options: dict[str, Any] = field(default_factory=dict)
    cameras: list[Camera] = field(default_factory=list)

    @property
    def fps(self) -> float:
        return self.take.fps

    @property
    def frame_count(self) -> int:
        return self.take.frame_count

    @property
    def rigs(self) -> list[Rig]:
        return [tr.rig for tr in self.tracks]

    @property
    def keys(self) -> list[tuple[DriverKey, ...]]:
        return [tr.keys for tr in self.tracks]

    @cached_property
    def terrain(self):  # -> realtime.terrain.Terrain | None
        """The loaded terrain, or ``None`` for flat ground (loaded on first use)."""
        if self.terrain_path is None:
            return None
        from realtime.terrain import load_terrain

        return load_terrain(self.terrain_path, **self.terrain_options)

    def track(self, name: str) -> SceneTrack:
        for tr in self.tracks:
            if tr.name == name:
                return tr
        names = ", ".join(t.name for t in self.tracks)
        raise KeyError(f"no vehicle named {name!r}; vehicles: {names}")


def resolve_scene_file(path: str | Path) -> Path:
    from realtime.model.atomic import check_path

    path = check_path(path)
    try:
        if stat.S_ISDIR(path.stat().st_mode):
            path = path / "scene.toml"
    except FileNotFoundError:
        pass
    except OSError as exc:  # a symlink loop, a name too long
        raise FileFormatError(path, None, f"cannot read: {exc.strerror or exc}") from None
    if not os.path.lexists(path):
        raise FileFormatError(path, None, "scene not found (expected a folder with scene.toml)")
    return path


def scene_take_path(file: Path) -> Path:
    """The take file a ``scene.toml`` names (without loading the rest of the scene)."""
    data = parse_document(file, read_text(file), "toml")
    return file.parent / FieldReader(file, data).string("take", required=True)


def load_scene(path: str | Path) -> Scene:
    """Load and validate a scene folder (or its ``scene.toml``), its take and its rigs."""
    file = resolve_scene_file(path)
    folder = file.parent
    data = parse_document(file, read_text(file), "toml")
    top = FieldReader(file, data)
    top.format_version()
    top.reject_unknown(
        {"format", "name", "terrain", "terrain_options", "take", "vehicles", "cameras"}
    )
    terrain = top.string("terrain", required=True)
    terrain_path = None
    if terrain != "flat":
        terrain_path = folder / terrain
        if not terrain_path.exists():
            raise top.fail("terrain", f"terrain file {terrain_path} not found (or write \"flat\")")
    options = top.table("terrain_options")
    take_path = folder / top.string("take", required=True)
    if not take_path.exists():
        raise top.fail("take", f"take file {take_path} not found")
    take = load_take(take_path)
    vehicles = top.table("vehicles")
    if vehicles is not None:
        vehicles.reject_unknown(set(take.names))
    rigs: dict[Path, Rig] = {}
    tracks = []
    for index, tr in enumerate(take.tracks):
        rig_path = (take_path.parent / tr.rig).resolve()
        if not rig_path.exists():
            raise FileFormatError(take_path, f"tracks[{index}].rig",
                                  f"rig file {rig_path} not found")
        if rig_path not in rigs:
            rigs[rig_path] = load_rig(rig_path)
        settings = vehicles.table(tr.name) if vehicles is not None else None
        model = None
        color = PALETTE[index % len(PALETTE)]
        if settings is not None:
            settings.reject_unknown({"model", "color"})
            if settings.has("model"):
                model = folder / settings.string("model")
                if not model.exists():
                    raise settings.fail("model", f"model file {model} not found")
            color = settings.vector("color", 3, color)
        tracks.append(SceneTrack(tr.name, rigs[rig_path], tr.keys, rig_path, model, color))
    return Scene(
        path=folder,
        name=top.string("name", folder.name),
        take=take,
        take_path=take_path,
        tracks=tracks,
        terrain_path=terrain_path,
        terrain_options=dict(options.data) if options is not None else {},
        cameras=_cameras(top),
    )


def _cameras(top: FieldReader) -> list[Camera]:
    raw = top.data.get("cameras", [])
    if not isinstance(raw, list):
        raise top.fail("cameras", "expected a list of [[cameras]] tables")
    cameras = []
    for i, item in enumerate(raw):
        cam = FieldReader(top.path, item, f"cameras[{i}]")
        cam.reject_unknown({"name", "position", "target", "fov_deg"})
        cameras.append(
            Camera(
                name=cam.string("name", required=True),
                position=cam.vector("position", 3, required=True),
                target=cam.vector("target", 3, required=True),
                fov_deg=cam.number("fov_deg", 50.0, low=1.0, high=170.0),
            )
        )
    return cameras
