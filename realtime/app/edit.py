"""Edits of the animation as commands with undo and redo, over immutable values.

The document is the take and the rigs (:class:`Document`). Every change is a command
with ``apply(doc) -> doc`` and ``undo(doc) -> doc`` that carries the values before and
after, so undo restores exactly what was there. Two kinds cover every edit:

- :class:`ReplaceTrack`: one track's new value (moved, retimed, inserted or deleted
  keys, and later a recording that adds a numbered take: the track value carries it).
- :class:`ReplaceRig`: a rig file's new value (every track driving that rig changes).

:class:`Batch` groups commands into one undo step. The functions below (``move_keys``,
``retime_keys``, ...) build commands from a document; :class:`History` applies them and
knows whether the document differs from the saved one. Nothing here touches GL.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Protocol

from realtime.errors import FileFormatError, RealtimeError
from realtime.model.atomic import write_atomic
from realtime.model.bounds import MAX_EASE, MIN_EASE, MIN_KEY_GAP  # MIN_KEY_GAP: retime margin
from realtime.model.fields import read_text
from realtime.model.rig import Rig, rig_from_dict, rig_to_dict, save_rig
from realtime.model.take import DriverKey, Take, Track, save_take, take_from_dict, take_to_dict

MIN_HANDLE = 0.05  # m: the shortest tangent handle an edit leaves


class StaleEdit(RealtimeError):
    """A command met a document that is not the one it was built for."""


@dataclass(frozen=True)
class Document:
    """What the user edits: the take, and per track its rig and the rig's file."""

    take: Take
    rigs: tuple[Rig, ...]
    rig_files: tuple[str, ...]  # resolved path per track; tracks may share one

    def __post_init__(self) -> None:
        if not len(self.take.tracks) == len(self.rigs) == len(self.rig_files):
            raise ValueError("Document needs one rig and rig file per track")

    @property
    def tracks(self) -> tuple[Track, ...]:
        return self.take.tracks

    def with_track(self, index: int, track: Track) -> Document:
        tracks = list(self.take.tracks)
        tracks[index] = track
        return replace(self, take=replace(self.take, tracks=tuple(tracks)))

    def rig_of(self, file: str) -> Rig:
        return self.rigs[self.rig_files.index(file)]

    def with_rig(self, file: str, rig: Rig) -> Document:
        rigs = tuple(rig if f == file else r for f, r in zip(self.rig_files, self.rigs,
                                                             strict=True))
        return replace(self, rigs=rigs)

    def tracks_of(self, file: str) -> tuple[int, ...]:
        return tuple(i for i, f in enumerate(self.rig_files) if f == file)


class Command(Protocol):
    label: str

    def apply(self, doc: Document) -> Document: ...
    def undo(self, doc: Document) -> Document: ...
    def touched(self, doc: Document) -> tuple[int, ...]: ...


@dataclass(frozen=True)
class ReplaceTrack:
    """Track ``index`` goes from ``before`` to ``after`` (any edit of one track)."""

    index: int
    before: Track
    after: Track
    label: str = "edit keys"

    def apply(self, doc: Document) -> Document:
        if doc.tracks[self.index] != self.before:
            raise StaleEdit(f"{self.label}: track {self.before.name!r} changed since")
        return doc.with_track(self.index, self.after)

    def undo(self, doc: Document) -> Document:
        if doc.tracks[self.index] != self.after:
            raise StaleEdit(f"undo {self.label}: track {self.after.name!r} changed since")
        return doc.with_track(self.index, self.before)

    def touched(self, doc: Document) -> tuple[int, ...]:
        return (self.index,)


@dataclass(frozen=True)
class ReplaceRig:
    """The rig in ``file`` goes from ``before`` to ``after``; its tracks re-solve."""

    file: str
    before: Rig
    after: Rig
    label: str = "edit rig"

    def apply(self, doc: Document) -> Document:
        if doc.rig_of(self.file) != self.before:
            raise StaleEdit(f"{self.label}: rig {self.file} changed since")
        return doc.with_rig(self.file, self.after)

    def undo(self, doc: Document) -> Document:
        if doc.rig_of(self.file) != self.after:
            raise StaleEdit(f"undo {self.label}: rig {self.file} changed since")
        return doc.with_rig(self.file, self.before)

    def touched(self, doc: Document) -> tuple[int, ...]:
        return doc.tracks_of(self.file)


@dataclass(frozen=True)
class AddTrack:
    """A new vehicle: ``track`` driven by ``rig`` (from ``rig_file``) joins the take last."""

    track: Track
    rig: Rig
    rig_file: str
    label: str = "add vehicle"

    def apply(self, doc: Document) -> Document:
        if self.track.name in doc.take.names:
            raise StaleEdit(f"{self.label}: a track named {self.track.name!r} exists")
        take = replace(doc.take, tracks=(*doc.take.tracks, self.track))
        return replace(doc, take=take, rigs=(*doc.rigs, self.rig),
                       rig_files=(*doc.rig_files, self.rig_file))

    def undo(self, doc: Document) -> Document:
        if not doc.tracks or doc.tracks[-1] != self.track:
            raise StaleEdit(f"undo {self.label}: track {self.track.name!r} changed since")
        take = replace(doc.take, tracks=doc.take.tracks[:-1])
        return replace(doc, take=take, rigs=doc.rigs[:-1], rig_files=doc.rig_files[:-1])

    def touched(self, doc: Document) -> tuple[int, ...]:
        return (len(doc.tracks) - 1,) if self.track in doc.tracks else ()


def add_vehicle(doc: Document, take_path: str | Path, rig_index: int, x: float, y: float,
                heading_deg: float, t: float = 0.0) -> AddTrack:
    """A parked vehicle with the rig of track ``rig_index`` at (x, y): one key, so it
    holds there until it is recorded or keyed; named after the rig, numbered."""
    import os

    rig, rig_file = doc.rigs[rig_index], doc.rig_files[rig_index]
    names = set(doc.take.names)
    n = 2
    while f"{rig.name}_{n}" in names:
        n += 1
    ref = Path(os.path.relpath(rig_file, Path(take_path).resolve().parent)).as_posix()
    track = Track(f"{rig.name}_{n}", ref, (DriverKey(t, x, y, heading_deg),))
    return AddTrack(track, rig, rig_file, label=f"add vehicle {track.name}")


@dataclass(frozen=True)
class Batch:
    """Several commands as one undo step (undone in reverse order)."""

    commands: tuple[Command, ...]
    label: str = "edit"

    def apply(self, doc: Document) -> Document:
        for cmd in self.commands:
            doc = cmd.apply(doc)
        return doc

    def undo(self, doc: Document) -> Document:
        for cmd in reversed(self.commands):
            doc = cmd.undo(doc)
        return doc

    def touched(self, doc: Document) -> tuple[int, ...]:
        return tuple(sorted({i for c in self.commands for i in c.touched(doc)}))


class History:
    """The document, the undo and redo stacks, and where the last save was."""

    def __init__(self, doc: Document) -> None:
        self.doc = doc
        self._done: list[Command] = []
        self._undone: list[Command] = []
        self._saved: tuple[int, Command | None] = (0, None)

    @property
    def can_undo(self) -> bool:
        return bool(self._done)

    @property
    def undo_label(self) -> str | None:
        return self._done[-1].label if self._done else None

    @property
    def redo_label(self) -> str | None:
        return self._undone[-1].label if self._undone else None

    @property
    def dirty(self) -> bool:
        """Whether the document differs (by history) from the last saved one."""
        top = self._done[-1] if self._done else None
        return not (len(self._done) == self._saved[0] and top is self._saved[1])

    def do(self, cmd: Command) -> tuple[int, ...]:
        """Apply ``cmd``; returns the tracks it changed. Clears the redo stack."""
        self.doc = cmd.apply(self.doc)
        self._done.append(cmd)
        self._undone.clear()
        return cmd.touched(self.doc)

    def undo(self) -> tuple[Command, tuple[int, ...]] | None:
        if not self._done:
            return None
        cmd = self._done.pop()
        self.doc = cmd.undo(self.doc)
        self._undone.append(cmd)
        return cmd, cmd.touched(self.doc)

    def redo(self) -> tuple[Command, tuple[int, ...]] | None:
        if not self._undone:
            return None
        cmd = self._undone.pop()
        self.doc = cmd.apply(self.doc)
        self._done.append(cmd)
        return cmd, cmd.touched(self.doc)

    def mark_saved(self) -> None:
        self._saved = (len(self._done), self._done[-1] if self._done else None)


# -- building commands ---------------------------------------------------------------------


def _replace(doc: Document, index: int, keys: Sequence[DriverKey], label: str) -> ReplaceTrack:
    before = doc.tracks[index]
    return ReplaceTrack(index, before, before.with_keys(list(keys)), label)


def _indices(track: Track, keys: Iterable[int]) -> list[int]:
    chosen = sorted(set(keys))
    if not chosen:
        raise RealtimeError("no key selected")
    if chosen[0] < 0 or chosen[-1] >= len(track.keys):
        raise RealtimeError(f"track {track.name!r} has keys 0..{len(track.keys) - 1}")
    return chosen


def move_keys(doc: Document, index: int, keys: Iterable[int], dx: float,
              dy: float) -> ReplaceTrack:
    """Move keys over the ground by (dx, dy) m; their handles travel with them."""
    track = doc.tracks[index]
    new = list(track.keys)
    for k in _indices(track, keys):
        new[k] = replace(new[k], x=new[k].x + dx, y=new[k].y + dy)
    return _replace(doc, index, new, "move keys")


def rotate_keys(doc: Document, index: int, keys: Iterable[int], angle_deg: float,
                pivot: tuple[float, float] | None = None) -> ReplaceTrack:
    """Turn keys' headings by ``angle_deg`` (CCW); several keys also swing about ``pivot``."""
    track = doc.tracks[index]
    chosen = _indices(track, keys)
    if pivot is None:
        pivot = (sum(track.keys[k].x for k in chosen) / len(chosen),
                 sum(track.keys[k].y for k in chosen) / len(chosen))
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    new = list(track.keys)
    for k in chosen:
        key = new[k]
        rx, ry = key.x - pivot[0], key.y - pivot[1]
        new[k] = replace(key, x=pivot[0] + c * rx - s * ry, y=pivot[1] + s * rx + c * ry,
                         heading_deg=key.heading_deg + angle_deg)
    return _replace(doc, index, new, "rotate keys")


def retime_limits(track: Track, keys: Iterable[int]) -> tuple[float, float]:
    """The range of time shifts (s) that keeps every key in order and at t >= 0."""
    chosen = set(_indices(track, keys))
    low, high = -math.inf, math.inf
    times = [k.t for k in track.keys]
    for k in chosen:
        low = max(low, -times[k])
        if k > 0 and k - 1 not in chosen:
            low = max(low, times[k - 1] + MIN_KEY_GAP - times[k])
        if k + 1 < len(times) and k + 1 not in chosen:
            high = min(high, times[k + 1] - MIN_KEY_GAP - times[k])
    return low, high


def retime_keys(doc: Document, index: int, keys: Iterable[int], dt: float,
                fps: float | None = None) -> ReplaceTrack:
    """Shift keys in time by ``dt`` s, clamped so no key passes or meets a neighbour.

    With ``fps`` the first selected key lands on a frame (snapping). Retiming never
    deletes a key.
    """
    track = doc.tracks[index]
    chosen = _indices(track, keys)
    if fps:
        first = track.keys[chosen[0]].t
        dt = round((first + dt) * fps) / fps - first
    low, high = retime_limits(track, chosen)
    dt = min(max(dt, low), high)
    new = list(track.keys)
    for k in chosen:
        new[k] = replace(new[k], t=max(new[k].t + dt, 0.0))
    return _replace(doc, index, new, "retime keys")


def edit_key(doc: Document, index: int, key: int, label: str = "edit key",
             **changes: object) -> ReplaceTrack:
    """Set fields of one key (``heading_deg``, ``tan_in``, ``speed_kmh``, ...)."""
    track = doc.tracks[index]
    _indices(track, [key])
    new = list(track.keys)
    new[key] = replace(new[key], **changes)
    return _replace(doc, index, new, label)


def ease_key(doc: Document, index: int, key: int, side: str, ease: float | None) -> ReplaceTrack:
    """Set a key's ease into it (``side="in"``) or out of it (``"out"``): its timing handle's
    share of the time to the neighbouring key, clamped to [MIN_EASE, MAX_EASE]; ``None``
    puts back the plain curve."""
    if side not in ("in", "out"):
        raise ValueError(f"ease side must be 'in' or 'out', got {side!r}")
    if ease is not None:
        ease = min(max(float(ease), MIN_EASE), MAX_EASE)
    return edit_key(doc, index, key, f"ease {side}", **{f"ease_{side}": ease})


def insert_key(doc: Document, index: int, t: float, x: float, y: float,
               heading_deg: float) -> ReplaceTrack:
    """A new key at time ``t`` (on the path where the vehicle is meant to be then)."""
    track = doc.tracks[index]
    if any(abs(k.t - t) < MIN_KEY_GAP for k in track.keys):
        raise RealtimeError(f"track {track.name!r} already has a key at {t:.3f} s")
    reverse = False
    later = [k for k in track.keys if k.t > t]
    if later:
        reverse = later[0].reverse  # the new key splits that segment, same direction
    key = DriverKey(t=float(t), x=float(x), y=float(y), heading_deg=float(heading_deg),
                    reverse=reverse)
    return _replace(doc, index, [*track.keys, key], "insert key")


def delete_keys(doc: Document, index: int, keys: Iterable[int]) -> ReplaceTrack:
    track = doc.tracks[index]
    chosen = set(_indices(track, keys))
    if len(chosen) >= len(track.keys):
        raise RealtimeError(f"track {track.name!r}: cannot delete every key (one must stay)")
    return _replace(doc, index, [k for i, k in enumerate(track.keys) if i not in chosen],
                    "delete keys")


def toggle_reverse(doc: Document, index: int, keys: Iterable[int]) -> ReplaceTrack:
    """Flip whether the vehicle backs into each key."""
    track = doc.tracks[index]
    new = list(track.keys)
    for k in _indices(track, keys):
        new[k] = replace(new[k], reverse=not new[k].reverse)
    return _replace(doc, index, new, "toggle reverse")


def reset_handles(doc: Document, index: int, keys: Iterable[int]) -> ReplaceTrack:
    track = doc.tracks[index]
    new = list(track.keys)
    for k in _indices(track, keys):
        new[k] = replace(new[k], tan_in=None, tan_out=None)
    return _replace(doc, index, new, "reset handles")


def change_rig(doc: Document, file: str, rig: Rig, label: str = "edit rig") -> ReplaceRig:
    return ReplaceRig(file, doc.rig_of(file), rig, label)


# -- files -------------------------------------------------------------------------------


def autosave_path(take_path: str | Path) -> Path:
    take_path = Path(take_path)
    return take_path.with_name(take_path.name + ".autosave")


def save_document(doc: Document, take_path: str | Path,
                  saved: Document | None = None) -> list[Path]:
    """Write the take and every rig that differs from ``saved`` (all if None), atomically
    file by file (rigs first, so a take never names a rig value that is not on disk).
    Removes the autosave. Returns the files written."""
    written = []
    for file in dict.fromkeys(doc.rig_files):
        rig = doc.rig_of(file)
        if saved is None or file not in saved.rig_files or saved.rig_of(file) != rig:
            save_rig(rig, file)
            written.append(Path(file))
    save_take(doc.take, take_path)
    written.append(Path(take_path))
    autosave_path(take_path).unlink(missing_ok=True)
    return written


def write_autosave(doc: Document, take_path: str | Path) -> Path:
    """The whole document beside the take (``NAME.take.json.autosave``), atomically."""
    path = autosave_path(take_path)
    data = {"format": 1, "saved_at": time.time(), "take": take_to_dict(doc.take),
            "rigs": {f: rig_to_dict(doc.rig_of(f)) for f in dict.fromkeys(doc.rig_files)}}
    write_atomic(path, json.dumps(data, indent=1) + "\n")
    return path


@dataclass(frozen=True)
class Autosave:
    path: Path
    saved_at: float
    doc: Document


def read_autosave(take_path: str | Path, current: Document) -> Autosave | None:
    """The autosave beside the take if it is newer than the take file and differs from
    ``current``; ``None`` otherwise. A damaged autosave raises FileFormatError."""
    take_path = Path(take_path)
    path = autosave_path(take_path)
    if not path.exists():
        return None
    try:
        data = json.loads(read_text(path))
        take = take_from_dict(data["take"], path)
        rigs_data = data["rigs"]
        saved_at = float(data["saved_at"])
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise FileFormatError(path, None, f"not a readable autosave ({exc}); delete it") from None
    if take.names != current.take.names:
        raise FileFormatError(path, "take.tracks", "its tracks are not the take's; delete it")
    if not isinstance(rigs_data, dict):
        raise FileFormatError(path, "rigs", "expected a table of rig files; delete it")
    rigs = tuple(rig_from_dict(rigs_data[f], path) if f in rigs_data else r
                 for f, r in zip(current.rig_files, current.rigs, strict=True))
    doc = Document(replace(take, source=current.take.source), rigs, current.rig_files)
    if take_path.exists() and take_path.stat().st_mtime > saved_at:
        return None
    if doc.take == current.take and doc.rigs == current.rigs:
        return None
    return Autosave(path, saved_at, doc)


def recover(current: Document, saved: Autosave) -> Batch:
    """One undoable step from ``current`` to the autosaved document."""
    cmds: list[Command] = []
    for i, (a, b) in enumerate(zip(current.tracks, saved.doc.tracks, strict=True)):
        if a != b:
            cmds.append(ReplaceTrack(i, a, b, "recover"))
    for file in dict.fromkeys(current.rig_files):
        if current.rig_of(file) != saved.doc.rig_of(file):
            cmds.append(ReplaceRig(file, current.rig_of(file), saved.doc.rig_of(file), "recover"))
    return Batch(tuple(cmds), "recover autosave")


# -- handles and path bends (the Bezier controls of DESIGN step 1) ------------------------


def _forward(heading_deg: float) -> tuple[float, float]:
    psi = math.radians(heading_deg)
    return -math.sin(psi), math.cos(psi)


def _sign(track: Track, segment_end: int) -> float:
    """+1 for a forward segment into key ``segment_end``, -1 for a reverse one."""
    return -1.0 if track.keys[segment_end].reverse else 1.0


def drag_handle(doc: Document, index: int, key: int, side: str, x: float, y: float,
                keep_heading: bool = False) -> ReplaceTrack:
    """Put the ``side`` ("in" | "out") handle end of a key at (x, y).

    The handle turns the key's heading with it (handles stay on the key's forward axis,
    so the path stays smooth); with ``keep_heading`` only its length changes.
    """
    track = doc.tracks[index]
    k = track.keys[key]
    if side == "out":
        if key + 1 >= len(track.keys):
            raise RealtimeError("the last key has no out handle")
        sign = _sign(track, key + 1)
        vx, vy = x - k.x, y - k.y
    elif side == "in":
        if key == 0:
            raise RealtimeError("the first key has no in handle")
        sign = _sign(track, key)
        vx, vy = k.x - x, k.y - y
    else:
        raise ValueError(f"handle side {side!r}; expected 'in' or 'out'")
    changes: dict[str, object] = {}
    if keep_heading:
        fx, fy = _forward(k.heading_deg)
        length = sign * (vx * fx + vy * fy)
    else:
        length = math.hypot(vx, vy)
        if length > 1e-9:
            fx, fy = sign * vx / length, sign * vy / length
            heading = math.degrees(math.atan2(-fx, fy))
            # Keep the heading's turn count (a key at 350 deg stays near 350).
            heading += 360.0 * round((k.heading_deg - heading) / 360.0)
            changes["heading_deg"] = heading
    changes["tan_out" if side == "out" else "tan_in"] = max(length, MIN_HANDLE)
    return edit_key(doc, index, key, "drag handle", **changes)


def bend_segment(doc: Document, index: int, segment: int, u: float, x: float,
                 y: float) -> ReplaceTrack:
    """Lengthen or shorten the two handles of segment ``segment`` (keys i -> i+1) so its
    Bezier passes through (x, y) at parameter ``u`` (as near as handles on the keys'
    forward axes allow). Headings and key positions stay."""
    track = doc.tracks[index]
    a_key, b_key = track.keys[segment], track.keys[segment + 1]
    sign = _sign(track, segment + 1)
    p0 = (a_key.x, a_key.y)
    p3 = (b_key.x, b_key.y)
    f0 = tuple(sign * c for c in _forward(a_key.heading_deg))
    f3 = tuple(sign * c for c in _forward(b_key.heading_deg))
    u = min(max(u, 0.05), 0.95)
    w0, w3 = (1 - u) ** 3 + 3 * (1 - u) ** 2 * u, 3 * (1 - u) * u ** 2 + u ** 3
    base = (w0 * p0[0] + w3 * p3[0], w0 * p0[1] + w3 * p3[1])
    ca, cb = 3 * (1 - u) ** 2 * u, -3 * (1 - u) * u ** 2
    chord = math.hypot(p3[0] - p0[0], p3[1] - p0[1])
    a0 = a_key.tan_out if a_key.tan_out is not None else chord / 3
    b0 = b_key.tan_in if b_key.tan_in is not None else chord / 3
    # Least squares with a little pull towards the current lengths (parallel handles).
    m = ((ca * f0[0], cb * f3[0]), (ca * f0[1], cb * f3[1]))
    r = (x - base[0], y - base[1])
    lam = 1e-3
    g00 = m[0][0] ** 2 + m[1][0] ** 2 + lam
    g01 = m[0][0] * m[0][1] + m[1][0] * m[1][1]
    g11 = m[0][1] ** 2 + m[1][1] ** 2 + lam
    h0 = m[0][0] * r[0] + m[1][0] * r[1] + lam * a0
    h1 = m[0][1] * r[0] + m[1][1] * r[1] + lam * b0
    det = g00 * g11 - g01 * g01
    a = (h0 * g11 - h1 * g01) / det
    b = (g00 * h1 - g01 * h0) / det
    new = list(track.keys)
    new[segment] = replace(a_key, tan_out=max(a, MIN_HANDLE))
    new[segment + 1] = replace(b_key, tan_in=max(b, MIN_HANDLE))
    return _replace(doc, index, new, "bend path")
