"""Recording a take: a live drive becomes keys while it is driven, then a numbered take.

A :class:`Recording` drives one track's :class:`LiveVehicle` from take time ``start``:
each fixed step pushes the sample into the incremental :class:`KeyFitter` (keys behind
the driver are final, so they can be drawn as they appear) and into the journal beside
the take (flushed at least twice a second, so a crash loses less than a second). Stopping
turns the keys into a new take of the track; earlier takes are kept. A punch-in
re-records ``start``..``punch_out`` of an existing track: the keys outside that range are
kept exactly, the drive starts from the solved pose at ``start`` (same place, heading,
speed and steering, so the join is smooth) and the keys after ``punch_out`` follow on.

``time_scale`` < 1 records in slow motion: the driver sees the world at that rate, keys
land at true take time (the caller steps the car by ``dt * time_scale``).
No GL and no window: the window program and ``run.py record`` both use it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

from realtime.capture.drive import LiveVehicle
from realtime.capture.journal import JournalHeader, JournalWriter, journal_path
from realtime.capture.keyfit import FitSettings, KeyFitter
from realtime.model.take import DriverKey, Take, TakeRecord, Track, now_iso

DEFAULT_COUNTDOWN = 3.0  # s of playback before recording starts
FIT_SAMPLES_PER_FRAME = 2000  # bounded fitting work per drawn frame (samples evaluated)


@dataclass(frozen=True)
class RecordSettings:
    countdown: float = DEFAULT_COUNTDOWN
    time_scale: float = 1.0  # 1, 0.5 or 0.25: slow-motion recording
    fit: FitSettings = field(default_factory=FitSettings)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.countdown) and self.countdown >= 0):
            raise ValueError(f"countdown must be >= 0 s, got {self.countdown!r}")
        if not (0 < self.time_scale <= 1):
            raise ValueError(f"time_scale must lie in (0, 1], got {self.time_scale!r}")


def merge_keys(old: tuple[DriverKey, ...], new: list[DriverKey], start: float,
               punch_out: float | None) -> list[DriverKey]:
    """Old keys before ``start`` and after the new ones (when punching out), exactly as
    they were, around the new keys."""
    if not new:
        return list(old)
    end = new[-1].t
    before = [k for k in old if k.t < start - 1e-9]
    after = [k for k in old if punch_out is not None and k.t > max(end, punch_out) + 1e-9]
    return [*before, *new, *after]


class Recording:
    """One recording of ``track`` in the take file at ``take_path``.

    ``car`` is the live vehicle, already placed at the pose for take time ``start``.
    """

    def __init__(self, take_path: str | Path, track: str, rig_ref: str, car: LiveVehicle,
                 start: float, *, settings: RecordSettings | None = None,
                 punch_out: float | None = None, new_track: bool = False) -> None:
        self.settings = settings or RecordSettings()
        self.track = track
        self.rig_ref = rig_ref
        self.car = car
        self.start = float(start)
        self.punch_out = punch_out
        self.new_track = new_track
        self.fitter = KeyFitter(car.rig, self.settings.fit)
        self.journal_path = journal_path(take_path)
        header = JournalHeader(track, rig_ref, self.start, punch_out, new_track, now_iso(),
                               asdict(self.settings.fit))
        self.journal = JournalWriter(self.journal_path, header)
        self._push()

    # -- while driving ------------------------------------------------------------------

    def step(self, controls, dt: float) -> None:
        """One fixed step of the drive (``dt`` in take time)."""
        self.car.step(controls, dt)
        self._push()

    def _push(self) -> None:
        c = self.car
        self.fitter.push(c.time, c.x, c.y, c.psi, c.speed, c.limit_flags, c.steer)
        self.journal.append(c.time, c.x, c.y, c.psi, c.speed, c.limit_flags)

    def frame(self, budget: int = FIT_SAMPLES_PER_FRAME) -> None:
        """Bounded fitting work, once per drawn frame."""
        self.fitter.advance(budget)

    @property
    def elapsed(self) -> float:
        return self.car.time - self.start

    @property
    def key_count(self) -> int:
        return len(self.fitter.keys)

    @property
    def error(self) -> float:
        """Position error (m) of the last segment the fitter accepted."""
        return self.fitter.last_error

    def preview_keys(self) -> list[DriverKey]:
        return self.fitter.preview_keys()

    # -- stopping -----------------------------------------------------------------------

    def finish(self, take: Take) -> Take:
        """Close the fit and return ``take`` with the recording as a new take of the
        track (made active). The journal stays until :meth:`saved` is called."""
        keys = self.fitter.finish()
        self.journal.flush()
        return add_recorded_take(take, self.track, self.rig_ref, keys, self.start,
                                 self.punch_out, self.new_track)

    def saved(self) -> None:
        """The take is on disk: the journal is no longer needed."""
        self.journal.close(remove=True)

    def discard(self) -> None:
        self.journal.close(remove=True)


def add_recorded_take(take: Take, track: str, rig_ref: str, keys: list[DriverKey],
                      start: float, punch_out: float | None, new_track: bool,
                      source: str | None = None) -> Take:
    """``take`` with ``keys`` recorded from ``start`` as a new take of ``track``; a new
    track starts with the recording as its take 1."""
    if new_track or track not in take.names:
        keys_t = tuple(keys)
        record = TakeRecord(1, source or "drive", keys_t, now_iso())
        return take.with_track(Track(track, rig_ref, keys_t, (record,), 1))
    current = take.track(track)
    merged = merge_keys(current.keys, keys, start, punch_out)
    punched = start > current.keys[0].t + 1e-9 or punch_out is not None
    kind = source or ("punch-in" if punched else "drive")
    note = f"re-recorded {start:.2f}-{keys[-1].t:.2f} s" if punched else ""
    return take.with_track(current.add_take(merged, kind, note=note))


@dataclass(frozen=True)
class Recovered:
    take: Take
    track: str
    keys: int
    samples: int
    seconds: float
    truncated: bool


def recovered_take(take_path: str | Path, take: Take) -> tuple[Take, Recovered]:
    """``take`` with the unfinished recording journaled beside ``take_path`` fitted and
    added as a new take ("recovered"); nothing is written."""
    import numpy as np

    from realtime.capture.journal import read_journal
    from realtime.capture.keyfit import Samples, fit_keys
    from realtime.errors import FileFormatError
    from realtime.model.rig import load_rig

    take_path = Path(take_path)
    journal = read_journal(journal_path(take_path))
    head = journal.header
    if len(journal.samples) < 2:
        raise FileFormatError(journal.path, None, "the recording holds fewer than two "
                              "samples; nothing to recover (delete the journal)")
    rig = load_rig((take_path.parent / head.rig).resolve())
    known = set(FitSettings.__dataclass_fields__)
    settings = FitSettings(**{k: v for k, v in head.settings.items() if k in known})
    s = journal.samples
    samples = Samples.of(s[:, 0], s[:, 1], s[:, 2], s[:, 3], s[:, 4], s[:, 5].astype(np.int64))
    keys = fit_keys(samples, rig, settings)
    result = add_recorded_take(take, head.track, head.rig, keys, head.start, head.punch_out,
                               head.new_track, source="recovered")
    return result, Recovered(result, head.track, len(keys), len(s),
                             float(s[-1, 0] - s[0, 0]), journal.truncated)


def recover_recording(take_path: str | Path) -> Recovered:
    """Turn the unfinished recording journaled beside ``take_path`` into a new take
    ("recovered"), save the take atomically and remove the journal."""
    from realtime.model.take import load_take, save_take

    take_path = Path(take_path)
    take, recovered = recovered_take(take_path, load_take(take_path))
    save_take(take, take_path)
    journal_path(take_path).unlink(missing_ok=True)
    return recovered
