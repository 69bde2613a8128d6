"""Frames that can be trusted: atomic writes and the output folder's per-frame manifest.

A frame is written to a temporary file in its own folder, flushed, fsynced and renamed
over its final name (``frame_NNNNN.png``), so a reader never sees half a frame under a
final name. Only then is its manifest entry written the same way, in
``OUT/manifest/frame_NNNNN.json``: the frame number, the file, its size, its SHA-256 and
the render key (the hash of the scene's files and the render settings). One small file
per frame, not one shared file, so farm tasks writing the same folder at once never
contend for a lock (locks are unreliable on network file systems).

A frame is complete only when its file and entry exist, the file's size and hash match
the entry and the entry's key matches the render asked for now. Everything else is
missing, stale (rendered from other scene files or settings) or damaged, and a render
with ``--skip-complete`` renders it again.

Files go through the project's one atomic writer (:mod:`realtime.model.atomic`).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from realtime.errors import RealtimeError
from realtime.model.atomic import write_atomic

if TYPE_CHECKING:
    from realtime.model.scene import Scene

MANIFEST_DIR = "manifest"
COMPLETE = "complete"


def frame_name(frame: int) -> str:
    return f"frame_{frame:05d}.png"


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _scene_files(scene: Scene) -> list[Path]:
    """Every file a render of ``scene`` reads: scene, take, terrain, rigs and models."""
    files = [scene.path / "scene.toml", scene.take_path]
    if scene.terrain_path is not None:
        files.append(scene.terrain_path)
    for track in scene.tracks:
        files.append(track.rig_path)
        if track.model is not None:
            files.append(track.model)
        geometry = track.rig.geometry
        if geometry is not None and geometry.model:
            files.append(track.rig_path.parent / geometry.model)
    return sorted({f.resolve() for f in files if f.exists()})


def render_key(scene: Scene, settings: dict[str, Any]) -> str:
    """SHA-256 of the scene's files (their contents, not their paths) and the settings.

    Moving a scene folder keeps its key; editing a key, a rig or the terrain, or
    changing the size, camera or samples, changes it.
    """
    digest = hashlib.sha256(b"realtime-render-key 1\n")
    for path in _scene_files(scene):
        digest.update(path.name.encode() + b"\0" + sha256_file(path).encode() + b"\n")
    digest.update(json.dumps(settings, sort_keys=True).encode())
    return digest.hexdigest()


@dataclass(frozen=True)
class FrameState:
    frame: int
    state: str  # complete | missing | unrecorded | stale | damaged
    detail: str = ""

    @property
    def complete(self) -> bool:
        return self.state == COMPLETE


class FrameStore:
    """The PNG frames of one output folder and their manifest, for one render key."""

    def __init__(self, folder: str | Path, key: str) -> None:
        self.folder = Path(folder)
        self.key = key
        self.entries = self.folder / MANIFEST_DIR

    def path(self, frame: int) -> Path:
        return self.folder / frame_name(frame)

    def entry_path(self, frame: int) -> Path:
        return self.entries / f"frame_{frame:05d}.json"

    def write(self, frame: int, data: bytes) -> dict[str, Any]:
        """Write a frame and then its manifest entry, each atomically; return the entry."""
        self.entries.mkdir(parents=True, exist_ok=True)
        path = self.path(frame)
        write_atomic(path, data)
        entry = {"format": 1, "frame": frame, "file": path.name, "size": len(data),
                 "sha256": sha256_bytes(data), "key": self.key}
        try:
            write_atomic(self.entry_path(frame), json.dumps(entry, sort_keys=True) + "\n")
        except RealtimeError:
            path.unlink(missing_ok=True)  # no frame without its entry (a full disk)
            raise
        return entry

    def check(self, frame: int) -> FrameState:
        path, entry_path = self.path(frame), self.entry_path(frame)
        if not path.exists():
            return FrameState(frame, "missing", f"{path.name} not written")
        try:
            entry = json.loads(entry_path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            return FrameState(frame, "unrecorded", f"{path.name} has no manifest entry")
        except (OSError, ValueError) as exc:
            return FrameState(frame, "damaged", f"{entry_path.name}: unreadable entry ({exc})")
        if not isinstance(entry, dict):
            return FrameState(frame, "damaged", f"{entry_path.name}: not a manifest entry")
        if entry.get("key") != self.key:
            return FrameState(frame, "stale", "rendered from other scene files or settings")
        size = path.stat().st_size
        if size != entry.get("size"):
            return FrameState(frame, "damaged", f"{size} bytes, the manifest says "
                              f"{entry.get('size')}")
        if sha256_file(path) != entry.get("sha256"):
            return FrameState(frame, "damaged", "contents differ from the manifest's hash")
        return FrameState(frame, COMPLETE)

    def states(self, frames: range) -> list[FrameState]:
        return [self.check(f) for f in frames]

    def remove_temps(self, frames: range) -> int:
        """Delete temporaries that killed writers of these frames left; return how many."""
        places = [self.path(f) for f in frames] + [self.entry_path(f) for f in frames]
        removed = 0
        for path in places:  # the atomic writer's temporaries: .STEM.XXXXXXXX.tmpSUFFIX
            for tmp in path.parent.glob(f".{path.stem}.*.tmp{path.suffix}"):
                tmp.unlink(missing_ok=True)
                removed += 1
        return removed
