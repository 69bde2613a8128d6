"""Takes, tracks and driver keys: the editable animation, and the edits made to it.

A take (``*.take.json``) holds one track per vehicle; a track is a list of sparse
driver keys sorted by time. Keys keep the file's units (``heading_deg``,
``speed_kmh``) so that load and save round-trip exactly; properties give radians and
m/s. Edits return new values (keys, tracks and takes are immutable), which is what
undo needs.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

from realtime.errors import FileFormatError
from realtime.model.atomic import write_atomic
from realtime.model.conventions import KMH
from realtime.model.fields import FORMAT_VERSION, FieldReader, read_text

KEY_FIELDS = {"t", "x", "y", "heading_deg", "tan_in", "tan_out", "reverse", "speed_kmh"}


@dataclass(frozen=True)
class DriverKey:
    """Where the rear-axle centre is at time ``t`` and which way the vehicle faces.

    ``tan_in``/``tan_out`` are Bezier handle lengths (m) along the key's forward axis
    (``None``: a third of the chord). ``reverse`` means the vehicle backs into this key.
    ``speed_kmh`` pins the timing curve's slope here.
    """

    t: float
    x: float
    y: float
    heading_deg: float = 0.0
    tan_in: float | None = None
    tan_out: float | None = None
    reverse: bool = False
    speed_kmh: float | None = None

    @property
    def heading(self) -> float:
        return math.radians(self.heading_deg)

    @property
    def speed(self) -> float | None:
        return None if self.speed_kmh is None else self.speed_kmh * KMH

    def to_dict(self) -> dict:
        data: dict = {"t": self.t, "x": self.x, "y": self.y, "heading_deg": self.heading_deg}
        for name in ("tan_in", "tan_out", "speed_kmh"):
            if getattr(self, name) is not None:
                data[name] = getattr(self, name)
        if self.reverse:
            data["reverse"] = True
        return data


@dataclass(frozen=True)
class Track:
    """One vehicle's keys. ``rig`` is the rig file, relative to the take file's folder."""

    name: str
    rig: str
    keys: tuple[DriverKey, ...]

    # Edit operations: each returns a new track, validated like a loaded one.

    def with_keys(self, keys: list[DriverKey] | tuple[DriverKey, ...]) -> Track:
        keys = tuple(sorted(keys, key=lambda k: k.t))
        check_key_times(keys, "<edit>", f"track {self.name!r}")
        return replace(self, keys=keys)

    def insert_key(self, key: DriverKey) -> Track:
        return self.with_keys([*self.keys, key])

    def delete_key(self, index: int) -> Track:
        if len(self.keys) <= 1:
            raise ValueError(f"track {self.name!r}: cannot delete its last key")
        return self.with_keys(self.keys[:index] + self.keys[index + 1 :])

    def edit_key(self, index: int, **changes: object) -> Track:
        """Change fields of one key (``x``, ``y``, ``heading_deg``, ``t``, handles...)."""
        keys = list(self.keys)
        keys[index] = replace(keys[index], **changes)
        return self.with_keys(keys)


@dataclass(frozen=True)
class Take:
    fps: float
    tracks: tuple[Track, ...]
    source: str | None = None

    @property
    def duration(self) -> float:
        return max((tr.keys[-1].t for tr in self.tracks), default=0.0)

    @property
    def frame_count(self) -> int:
        """Frames 0..N-1 cover every key of every track."""
        return int(math.floor(self.duration * self.fps + 1e-9)) + 1

    def track(self, name: str) -> Track:
        for tr in self.tracks:
            if tr.name == name:
                return tr
        raise KeyError(f"no track named {name!r}; tracks: {', '.join(self.names)}")

    @property
    def names(self) -> list[str]:
        return [tr.name for tr in self.tracks]

    def with_track(self, track: Track) -> Take:
        tracks = [track if tr.name == track.name else tr for tr in self.tracks]
        if track.name not in self.names:
            tracks.append(track)
        return replace(self, tracks=tuple(tracks))


def check_key_times(keys: tuple[DriverKey, ...], path: str | Path, where: str) -> None:
    for i in range(1, len(keys)):
        if keys[i].t <= keys[i - 1].t:
            problem = "duplicate" if keys[i].t == keys[i - 1].t else "unsorted"
            raise FileFormatError(
                path, f"{where}.keys[{i}].t",
                f"{problem} key time {keys[i].t:g} after {keys[i - 1].t:g}; "
                "keys must have strictly increasing times",
            )


def key_from_dict(reader: FieldReader) -> DriverKey:
    reader.reject_unknown(KEY_FIELDS)
    return DriverKey(
        t=reader.number("t", required=True, non_negative=True),
        x=reader.number("x", required=True),
        y=reader.number("y", required=True),
        heading_deg=reader.number("heading_deg", required=True),
        tan_in=reader.number("tan_in", positive=True),
        tan_out=reader.number("tan_out", positive=True),
        reverse=reader.boolean("reverse"),
        speed_kmh=reader.number("speed_kmh", non_negative=True),
    )


def take_from_dict(data: object, path: str | Path = "<take>") -> Take:
    top = FieldReader(path, data)
    top.format_version()
    top.reject_unknown({"format", "fps", "tracks"})
    fps = top.number("fps", 24.0, positive=True)
    raw_tracks = top.data.get("tracks")
    if not isinstance(raw_tracks, list) or not raw_tracks:
        raise top.fail("tracks", "expected a non-empty list of tracks")
    tracks = []
    names: set[str] = set()
    for ti, raw in enumerate(raw_tracks):
        tr = FieldReader(path, raw, f"tracks[{ti}]")
        tr.reject_unknown({"name", "rig", "keys"})
        name = tr.string("name", required=True)
        if name in names:
            raise tr.fail("name", f"duplicate track name {name!r}")
        names.add(name)
        raw_keys = tr.data.get("keys")
        if not isinstance(raw_keys, list) or not raw_keys:
            raise tr.fail("keys", "expected a non-empty list of keys")
        keys = tuple(
            key_from_dict(FieldReader(path, k, f"tracks[{ti}].keys[{ki}]"))
            for ki, k in enumerate(raw_keys)
        )
        check_key_times(keys, path, f"tracks[{ti}]")
        tracks.append(Track(name=name, rig=tr.string("rig", required=True), keys=keys))
    return Take(fps=fps, tracks=tuple(tracks), source=str(path))


def take_to_dict(take: Take) -> dict:
    return {
        "format": FORMAT_VERSION,
        "fps": take.fps,
        "tracks": [
            {"name": tr.name, "rig": tr.rig, "keys": [k.to_dict() for k in tr.keys]}
            for tr in take.tracks
        ],
    }


def load_take(path: str | Path) -> Take:
    path = Path(path)
    try:
        data = json.loads(read_text(path))
    except json.JSONDecodeError as exc:
        raise FileFormatError(path, None, f"not valid JSON: {exc}") from None
    return take_from_dict(data, path)


def save_take(take: Take, path: str | Path) -> None:
    write_atomic(path, json.dumps(take_to_dict(take), indent=1) + "\n")
