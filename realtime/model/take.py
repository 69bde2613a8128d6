"""Takes, tracks and driver keys: the editable animation, and the edits made to it.

A take file (``*.take.json``) holds one track per vehicle; a track is a list of sparse
driver keys sorted by time. Keys keep the file's units (``heading_deg``,
``speed_kmh``) so that load and save round-trip exactly; properties give radians and
m/s. Edits return new values (keys, tracks and takes are immutable), which is what
undo needs.

Each recording of a track is a numbered :class:`TakeRecord` that is kept, never
overwritten: a track's ``keys`` are its active take's keys (so a file without takes
stays valid), and ``takes`` lists every take with where it came from. Editing keys edits
the active take; recording adds a new one and makes it active.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path

from realtime.errors import FileFormatError
from realtime.model.atomic import write_atomic
from realtime.model.bounds import (
    KEY_GAP_ROUNDING,
    MAX_COORD,
    MAX_EASE,
    MAX_FPS,
    MAX_HANDLE,
    MAX_KEY_TIME,
    MAX_KEYS,
    MAX_SPEED_KMH,
    MAX_TRACKS,
    MIN_EASE,
    MIN_KEY_GAP,
    frame_limit_problem,
)
from realtime.model.conventions import KMH
from realtime.model.fields import FORMAT_VERSION, FieldReader, parse_document, read_text

KEY_FIELDS = {"t", "x", "y", "heading_deg", "tan_in", "tan_out", "reverse", "speed_kmh",
              "ease_in", "ease_out"}
TAKE_SOURCES = ("hand", "drive", "keyfit", "punch-in", "recovered")


@dataclass(frozen=True)
class DriverKey:
    """Where the rear-axle centre is at time ``t`` and which way the vehicle faces.

    ``tan_in``/``tan_out`` are Bezier handle lengths (m) along the key's forward axis
    (``None``: a third of the chord). ``reverse`` means the vehicle backs into this key.
    ``speed_kmh`` pins the timing curve's slope here. ``ease_in``/``ease_out`` are the
    timing curve's handles into and out of this key as a share of the time to the key
    before/after (``None``: a third, the plain curve): more holds the speed near the key's
    speed for longer, so a stronger ease into a stop slows the vehicle earlier and more
    gently; the key's time, place and speed stay (graph editors' weighted tangents).
    """

    t: float
    x: float
    y: float
    heading_deg: float = 0.0
    tan_in: float | None = None
    tan_out: float | None = None
    reverse: bool = False
    speed_kmh: float | None = None
    ease_in: float | None = None
    ease_out: float | None = None

    @property
    def heading(self) -> float:
        return math.radians(self.heading_deg)

    @property
    def speed(self) -> float | None:
        return None if self.speed_kmh is None else self.speed_kmh * KMH

    def to_dict(self) -> dict:
        data: dict = {"t": self.t, "x": self.x, "y": self.y, "heading_deg": self.heading_deg}
        for name in ("tan_in", "tan_out", "speed_kmh", "ease_in", "ease_out"):
            if getattr(self, name) is not None:
                data[name] = getattr(self, name)
        if self.reverse:
            data["reverse"] = True
        return data


@dataclass(frozen=True)
class TakeRecord:
    """One numbered take of a track: its keys and where they came from.

    ``source`` is one of :data:`TAKE_SOURCES`; ``recorded`` an ISO-8601 time (UTC);
    ``note`` free text (for example the time range of a punch-in).
    """

    take: int
    source: str
    keys: tuple[DriverKey, ...]
    recorded: str = ""
    note: str = ""

    def to_dict(self) -> dict:
        data: dict = {"take": self.take, "source": self.source}
        if self.recorded:
            data["recorded"] = self.recorded
        if self.note:
            data["note"] = self.note
        data["keys"] = [k.to_dict() for k in self.keys]
        return data


def now_iso() -> str:
    """The current time as an ISO-8601 string (UTC, seconds), for ``TakeRecord.recorded``."""
    return datetime.now(UTC).replace(microsecond=0).isoformat()


@dataclass(frozen=True)
class Track:
    """One vehicle's keys. ``rig`` is the rig file, relative to the take file's folder.

    ``keys`` are the active take's keys; ``takes`` (possibly empty) every numbered take,
    the one numbered ``active_take`` holding the same keys as ``keys``.
    """

    name: str
    rig: str
    keys: tuple[DriverKey, ...]
    takes: tuple[TakeRecord, ...] = ()
    active_take: int | None = None

    # Edit operations: each returns a new track, validated like a loaded one.

    def with_keys(self, keys: list[DriverKey] | tuple[DriverKey, ...]) -> Track:
        """The same track with the active take's keys replaced (sorted, validated)."""
        keys = tuple(sorted(keys, key=lambda k: k.t))
        if not keys:
            raise ValueError(f"track {self.name!r}: a track needs at least one key")
        check_key_times(keys, "<edit>", f"track {self.name!r}")
        takes = tuple(replace(r, keys=keys) if r.take == self.active_take else r
                      for r in self.takes)
        return replace(self, keys=keys, takes=takes)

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

    # Takes.

    @property
    def take_numbers(self) -> list[int]:
        return [r.take for r in self.takes]

    def add_take(self, keys: tuple[DriverKey, ...] | list[DriverKey], source: str,
                 recorded: str | None = None, note: str = "") -> Track:
        """A new numbered take with ``keys``, made active; every earlier take is kept.

        A track without takes first keeps its current keys as take 1 (source "hand").
        """
        if source not in TAKE_SOURCES:
            raise ValueError(f"take source must be one of {', '.join(TAKE_SOURCES)}, "
                             f"got {source!r}")
        keys = tuple(sorted(keys, key=lambda k: k.t))
        if not keys:
            raise ValueError(f"track {self.name!r}: a take needs at least one key")
        check_key_times(keys, "<take>", f"track {self.name!r}")
        takes = self.takes or (TakeRecord(1, "hand", self.keys),)
        number = max(r.take for r in takes) + 1
        record = TakeRecord(number, source, keys, now_iso() if recorded is None else recorded,
                            note)
        return replace(self, keys=keys, takes=(*takes, record), active_take=number)

    def use_take(self, number: int) -> Track:
        """Make take ``number`` active (its keys become the track's keys)."""
        for record in self.takes:
            if record.take == number:
                return replace(self, keys=record.keys, active_take=number)
        raise KeyError(f"track {self.name!r} has no take {number}; takes: "
                       f"{', '.join(map(str, self.take_numbers)) or 'none'}")


@dataclass(frozen=True)
class Take:
    """Every track of a shot at one frame rate. ``georeference`` (optional) records how
    imported geographic positions were projected to scene metres (see ``capture/imports``).
    """

    fps: float
    tracks: tuple[Track, ...]
    source: str | None = None
    georeference: dict | None = None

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
    if len(keys) > MAX_KEYS:
        raise FileFormatError(path, f"{where}.keys", f"{len(keys)} keys; at most {MAX_KEYS}")
    for i in range(1, len(keys)):
        if keys[i].t <= keys[i - 1].t:
            problem = "duplicate" if keys[i].t == keys[i - 1].t else "unsorted"
            raise FileFormatError(
                path, f"{where}.keys[{i}].t",
                f"{problem} key time {keys[i].t:g} after {keys[i - 1].t:g}; "
                "keys must have strictly increasing times",
            )
        if keys[i].t - keys[i - 1].t < MIN_KEY_GAP - KEY_GAP_ROUNDING:
            raise FileFormatError(
                path, f"{where}.keys[{i}].t",
                f"key time {keys[i].t!r} is less than {MIN_KEY_GAP:g} s after "
                f"{keys[i - 1].t!r}; keys must be at least {MIN_KEY_GAP:g} s apart",
            )


def key_from_dict(reader: FieldReader) -> DriverKey:
    reader.reject_unknown(KEY_FIELDS)
    return DriverKey(
        t=reader.number("t", required=True, non_negative=True, high=MAX_KEY_TIME),
        x=reader.number("x", required=True, low=-MAX_COORD, high=MAX_COORD),
        y=reader.number("y", required=True, low=-MAX_COORD, high=MAX_COORD),
        heading_deg=reader.number("heading_deg", required=True, low=-1e6, high=1e6),
        tan_in=reader.number("tan_in", positive=True, high=MAX_HANDLE),
        tan_out=reader.number("tan_out", positive=True, high=MAX_HANDLE),
        reverse=reader.boolean("reverse"),
        speed_kmh=reader.number("speed_kmh", non_negative=True, high=MAX_SPEED_KMH),
        ease_in=reader.number("ease_in", low=MIN_EASE, high=MAX_EASE),
        ease_out=reader.number("ease_out", low=MIN_EASE, high=MAX_EASE),
    )


def _keys_from(reader: FieldReader, path: str | Path, where: str) -> tuple[DriverKey, ...]:
    raw_keys = reader.data.get("keys")
    if not isinstance(raw_keys, list) or not raw_keys:
        raise reader.fail("keys", "expected a non-empty list of keys")
    if len(raw_keys) > MAX_KEYS:
        raise reader.fail("keys", f"{len(raw_keys)} keys; at most {MAX_KEYS}")
    keys = tuple(
        key_from_dict(FieldReader(path, k, f"{where}.keys[{ki}]"))
        for ki, k in enumerate(raw_keys)
    )
    check_key_times(keys, path, where)
    return keys


def _takes_from(tr: FieldReader, path: str | Path, where: str,
                keys: tuple[DriverKey, ...]) -> tuple[tuple[TakeRecord, ...], int | None]:
    raw = tr.data.get("takes")
    if raw is None:
        if tr.has("active_take"):
            raise tr.fail("active_take", "given without a list of takes")
        return (), None
    if not isinstance(raw, list) or not raw:
        raise tr.fail("takes", "expected a non-empty list of takes")
    records = []
    for i, item in enumerate(raw):
        rd = FieldReader(path, item, f"{where}.takes[{i}]")
        rd.reject_unknown({"take", "source", "recorded", "note", "keys"})
        number = rd.number("take", required=True, low=1, high=1e6)
        if number != int(number):
            raise rd.fail("take", f"expected a whole take number, got {number:g}")
        if int(number) in [r.take for r in records]:
            raise rd.fail("take", f"duplicate take number {int(number)}")
        source = rd.string("source", required=True)
        if source not in TAKE_SOURCES:
            raise rd.fail("source", f"expected one of {', '.join(TAKE_SOURCES)}, got {source!r}")
        records.append(TakeRecord(int(number), source, _keys_from(rd, path, rd.prefix),
                                  rd.string("recorded", ""), rd.string("note", "")))
    active = tr.number("active_take", records[-1].take, low=1, high=1e6)
    chosen = [r for r in records if r.take == active]
    if not chosen:
        raise tr.fail("active_take", f"no take numbered {active:g} in takes "
                      f"({', '.join(str(r.take) for r in records)})")
    if chosen[0].keys != keys:
        raise tr.fail("keys", f"differ from the active take {int(active)}'s keys; "
                      "keys must be the active take's keys")
    return tuple(records), int(active)


def take_from_dict(data: object, path: str | Path = "<take>") -> Take:
    top = FieldReader(path, data)
    top.format_version()
    top.reject_unknown({"format", "fps", "tracks", "georeference"})
    fps = top.number("fps", 24.0, positive=True, high=MAX_FPS)
    georeference = top.table("georeference")
    raw_tracks = top.data.get("tracks")
    if not isinstance(raw_tracks, list) or not raw_tracks:
        raise top.fail("tracks", "expected a non-empty list of tracks")
    if len(raw_tracks) > MAX_TRACKS:
        raise top.fail("tracks", f"{len(raw_tracks)} tracks; at most {MAX_TRACKS}")
    tracks = []
    names: set[str] = set()
    for ti, raw in enumerate(raw_tracks):
        where = f"tracks[{ti}]"
        tr = FieldReader(path, raw, where)
        tr.reject_unknown({"name", "rig", "keys", "takes", "active_take"})
        name = tr.string("name", required=True)
        if not name.isprintable() or any(0xD800 <= ord(c) < 0xE000 for c in name):
            raise tr.fail("name", f"expected printable text, got {name!r}")
        if name in names:
            raise tr.fail("name", f"duplicate track name {name!r}")
        names.add(name)
        keys = _keys_from(tr, path, where)
        takes, active = _takes_from(tr, path, where, keys)
        tracks.append(Track(name=name, rig=tr.string("rig", required=True), keys=keys,
                            takes=takes, active_take=active))
    last = max(tr.keys[-1].t for tr in tracks)
    too_long = frame_limit_problem(fps, last)
    if too_long:
        raise top.fail("fps", too_long)
    return Take(fps=fps, tracks=tuple(tracks), source=str(path),
                georeference=dict(georeference.data) if georeference is not None else None)


def track_to_dict(track: Track) -> dict:
    data: dict = {"name": track.name, "rig": track.rig,
                  "keys": [k.to_dict() for k in track.keys]}
    if track.takes:
        data["active_take"] = track.active_take
        data["takes"] = [r.to_dict() for r in track.takes]
    return data


def take_to_dict(take: Take) -> dict:
    data: dict = {"format": FORMAT_VERSION, "fps": take.fps}
    if take.georeference:
        data["georeference"] = take.georeference
    data["tracks"] = [track_to_dict(tr) for tr in take.tracks]
    return data


def load_take(path: str | Path) -> Take:
    path = Path(path)
    data = parse_document(path, read_text(path), "json")
    return take_from_dict(data, path)


def save_take(take: Take, path: str | Path) -> None:
    write_atomic(path, json.dumps(take_to_dict(take), indent=1) + "\n")
