"""Key fitting: a sampled trajectory becomes the fewest driver keys that reproduce it.

The trajectory (time, x, y, heading, signed speed) is cut into runs where the vehicle
moves in one direction; standing still becomes a hold (two keys at one place), a change
of direction a cusp (the keys of a reverse run drive backwards into themselves). Inside a
run, keys are placed greedily: from the last key, the segment is stretched over ever
later samples (candidates every ``candidate_interval`` seconds) while one Bezier segment
with fitted handle lengths and the samples' speeds pinned at both ends reproduces every
sample within ``tolerance`` metres at the same time (synchronized distance, so timing is
kept, not just shape) and ``heading_tolerance_deg`` while moving, and stays feasible for
the rig; after ``patience`` seconds of candidates that all fail, the last good one
becomes a key. Segments are checked with the solver's own kernels
(:mod:`realtime.capture.fitkernel`), so the solve of the keys reproduces the fit.

:class:`KeyFitter` does this incrementally while recording (``push`` samples, ``advance``
with a bounded number of segment tests per call; keys behind the driver are final), and
:func:`fit_keys` runs the same fitter over a whole trajectory, so batch and incremental
fits give the same keys.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from realtime.capture.fitkernel import (
    FAIL_HANDLES,
    FAIL_PINNED,
    R_HEADING,
    R_OK,
    R_POSITION,
    R_RATE_END,
    R_REASON,
    R_STEER_END,
    R_TAN_IN,
    R_TAN_OUT,
    RESULT_SLOTS,
    fit_segment,
)
from realtime.model.conventions import KMH
from realtime.model.rig import Rig
from realtime.model.take import DriverKey
from realtime.solver.layout import L_WHEELBASE, LIMIT_COLUMNS
from realtime.solver.rigarrays import RigArrays

AT_LIMIT_WIDEN = 0.25  # s: a limit the drive was at counts this long before and after


@dataclass(frozen=True)
class FitSettings:
    """Tolerances and pacing of key fitting (SI units; degrees where named)."""

    tolerance: float = 0.05  # m, position error at matched time
    heading_tolerance_deg: float = 1.0  # while moving
    moving_speed: float = 0.1  # m/s: headings are checked above this speed
    stop_speed: float = 0.02  # m/s: at or below this the vehicle stands
    candidate_interval: float = 1.0 / 30.0  # s between candidate key times, at least
    candidate_growth: float = 0.08  # and this fraction of the segment tried so far
    patience: float = 0.6  # s of failing candidates before the last good one is taken
    max_segment: float = 10.0  # s: longest segment tried (bounds the work per test)
    fps: float = 24.0  # the take's frame rate: steering steps at keys stay within a frame

    def __post_init__(self) -> None:
        for name in ("tolerance", "heading_tolerance_deg", "candidate_interval", "patience",
                     "max_segment", "fps"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"FitSettings.{name} must be a finite number > 0, "
                                 f"got {value!r}")


@dataclass(frozen=True)
class Samples:
    """A sampled trajectory, shapes (N,): time (s, increasing), rear-axle x, y (m),
    heading psi (rad, unwrapped, 0 faces +Y), signed speed (m/s, negative in reverse)."""

    time: np.ndarray
    x: np.ndarray
    y: np.ndarray
    psi: np.ndarray
    speed: np.ndarray
    limit_flags: np.ndarray | None = None  # (N,) LIMIT_* bits the drive was at, if known
    steer: np.ndarray | None = None  # (N,) bicycle steering angle (rad), NaN if unknown

    def __post_init__(self) -> None:
        n = len(self.time)
        if self.limit_flags is None:
            object.__setattr__(self, "limit_flags", np.zeros(n, dtype=np.int64))
        if self.steer is None:
            object.__setattr__(self, "steer", np.full(n, np.nan))
        if n and np.any(np.diff(self.time) <= 0):
            raise ValueError("Samples.time must be strictly increasing")
        for name in ("time", "x", "y", "psi", "speed", "limit_flags"):
            a = getattr(self, name)
            if a.shape != (n,):
                raise ValueError(f"Samples.{name} must have shape ({n},), got {a.shape}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"Samples.{name} holds NaN or infinite values")

    def __len__(self) -> int:
        return len(self.time)

    @staticmethod
    def of(time, x, y, psi, speed=None, limit_flags=None, steer=None) -> Samples:
        """Samples from arrays; without ``speed`` it is taken from the positions along
        the heading (forwards positive)."""
        time, x, y, psi = (np.asarray(a, dtype=float) for a in (time, x, y, psi))
        if len(time) > 1 and not np.all(np.diff(time) > 0):
            raise ValueError("Samples.time must be strictly increasing")
        if speed is None:
            speed = path_speed(time, x, y, psi)
        flags = None if limit_flags is None else np.asarray(limit_flags, dtype=np.int64)
        steer = None if steer is None else np.asarray(steer, dtype=float)
        return Samples(time, x, y, np.unwrap(psi), np.asarray(speed, dtype=float), flags,
                       steer)

    @staticmethod
    def from_trajectory(traj) -> Samples:
        """From a recorded :class:`realtime.capture.drive.Trajectory`."""
        return Samples.of(traj.time, traj.x, traj.y, traj.psi, traj.speed, traj.limit_flags,
                          traj.steer)


def path_speed(time: np.ndarray, x: np.ndarray, y: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """Signed speed along the heading from positions (central differences)."""
    if len(time) < 2:
        return np.zeros(len(time))
    vx, vy = np.gradient(x, time), np.gradient(y, time)
    return -np.sin(psi) * vx + np.cos(psi) * vy


def rig_limits(rig: Rig) -> np.ndarray:
    """The rig's limits as the kernel reads them (inf where the rig sets none)."""
    arrays = RigArrays.from_rigs([rig])
    limits = np.empty(LIMIT_COLUMNS)
    limits[:] = [arrays.wheelbase[0], arrays.max_speed[0], arrays.max_steer[0],
                 arrays.max_steer_rate[0], arrays.max_accel[0], arrays.max_brake[0]]
    return limits


@dataclass
class _Run:
    """The stretch being fitted: its key sample, direction and the candidate search."""

    start: int  # sample of the last key
    direction: float
    steer_before: float = math.nan  # steering at the end of the previous segment (NaN: none)
    rate_before: float = 0.0  # and its rate
    junction_time: float = 0.0  # time the steering has to change at the start key
    hold: bool = False  # the start key ends a stop
    next_time: float = -math.inf  # the next candidate is the first sample at this time
    tried: int = -1  # or later than the last candidate tried
    scanned: int = -1  # samples up to here are known to belong to the run
    end: int = -1  # the first sample after it (a stop), once found
    good: int = -1  # furthest candidate that fitted
    good_result: np.ndarray = field(default_factory=lambda: np.zeros(RESULT_SLOTS))
    fallback: int = -1  # furthest candidate within tolerance that only broke a limit
    fallback_result: np.ndarray = field(default_factory=lambda: np.zeros(RESULT_SLOTS))
    failing_since: int = -1  # first failing candidate after the last good one


class KeyFitter:
    """Fits keys while samples arrive. ``push`` samples, call ``advance`` once per frame.

    ``keys`` are final (they never change once made); ``preview_keys`` adds the current
    sample as a provisional last key, for drawing while recording; ``finish`` closes the
    fit at the last sample and returns every key.
    """

    def __init__(self, rig: Rig, settings: FitSettings | None = None) -> None:
        self.rig = rig
        self.settings = settings or FitSettings()
        self.limits = rig_limits(rig)
        s = self.settings
        self._heading_tol = math.radians(s.heading_tolerance_deg)
        self._frame = 1.0 / s.fps
        self._wheelbase = float(self.limits[L_WHEELBASE])
        self._last_steer, self._last_rate = math.nan, 0.0
        self._buf = np.empty((5, 1024))
        self._flags = np.zeros(1024, dtype=np.int64)  # limits the drive was at, widened
        self._curvature = np.full(1024, np.nan)  # the drive's curvature, NaN if unknown
        self._n = 0
        self.keys: list[DriverKey] = []
        self._key_samples: list[int] = []
        self._run: _Run | None = None
        self._stop_start = -1  # first standing sample of the current stop
        self._result = np.zeros(RESULT_SLOTS)
        self.tests = 0
        self.last_error = 0.0  # m: position error of the last good segment
        self._finished = False
        self._widen_until, self._widen_bits = -math.inf, 0

    # -- input --------------------------------------------------------------------------

    def push(self, t: float, x: float, y: float, psi: float, speed: float,
             limit_flags: int = 0, steer: float = math.nan) -> None:
        """Append one sample (time strictly after the last one) with the LIMIT_* bits
        the drive was at on it and its steering angle (NaN if unknown)."""
        if self._finished:
            raise RuntimeError("KeyFitter.push after finish")
        if self._n and not t > self._buf[0, self._n - 1]:
            raise ValueError(f"sample time {t!r} is not after {self._buf[0, self._n - 1]!r}")
        if not all(math.isfinite(v) for v in (t, x, y, psi, speed)):
            raise ValueError(f"sample at t={t!r} is not finite")
        if self._n == self._buf.shape[1]:
            grown = np.empty((5, 2 * self._n))
            grown[:, : self._n] = self._buf
            self._buf = grown
            self._flags = np.concatenate([self._flags, np.zeros(self._n, dtype=np.int64)])
            self._curvature = np.concatenate([self._curvature, np.full(self._n, np.nan)])
        if self._n:  # keep headings continuous
            prev = self._buf[3, self._n - 1]
            psi = prev + (psi - prev + math.pi) % (2.0 * math.pi) - math.pi
        self._buf[:, self._n] = (t, x, y, psi, speed)
        self._flags[self._n] = 0
        self._curvature[self._n] = math.tan(steer) / self._wheelbase
        self._n += 1
        if limit_flags:  # a limit binds a little before and after the step that clipped
            times = self._buf[0, : self._n]
            first = int(np.searchsorted(times, t - AT_LIMIT_WIDEN))
            self._flags[first : self._n] |= int(limit_flags)
            self._widen_until, self._widen_bits = t + AT_LIMIT_WIDEN, int(limit_flags)
        elif t <= self._widen_until:
            self._flags[self._n - 1] |= self._widen_bits

    def push_samples(self, samples: Samples) -> None:
        for t, x, y, psi, v, flags, steer in zip(
                samples.time, samples.x, samples.y, samples.psi, samples.speed,
                samples.limit_flags, samples.steer, strict=True):
            self.push(float(t), float(x), float(y), float(psi), float(v), int(flags),
                      float(steer))

    @property
    def sample_count(self) -> int:
        return self._n

    # -- fitting ------------------------------------------------------------------------

    def advance(self, budget: int | None = None) -> int:
        """Work through the samples pushed so far, testing segments until about
        ``budget`` samples have been evaluated (``None``: no bound). Returns that count.

        Only samples whose limit flags are settled (``AT_LIMIT_WIDEN`` old) are used, so
        the keys come out the same as a batch fit of the whole drive."""
        made = 0
        while budget is None or made < budget:
            step = self._step(final=False)
            if step < 0:
                break
            made += step
        return made

    def finish(self) -> list[DriverKey]:
        """Fit up to the last sample and return every key.

        A drive that ends moving ends its last key on the take's last whole frame (the
        last sample at or before it, when one lies within a frame of the end): the take
        is solved to that frame, so a key after it would never be reached by the frames
        shown; the vehicle runs on (the solver's run-out coast) from there."""
        if not self._finished:
            self._end_on_frame()
            while self._step(final=True) >= 0:
                pass
            self._close()
            self._finished = True
        return list(self.keys)

    def _end_on_frame(self) -> None:
        """Drop the samples after the last whole frame when the drive ends moving (and
        no fitting work has looked at them yet)."""
        n = self._n
        if n < 2 or abs(self._buf[4, n - 1]) <= self.settings.stop_speed:
            return
        t = self._buf[0, :n]
        frame_time = math.floor(t[-1] * self.settings.fps + 1e-9) / self.settings.fps
        last = int(np.searchsorted(t, frame_time + 1e-9, side="right")) - 1
        run = self._run
        used = max([self._key_samples[-1] if self._key_samples else 0,
                    *((run.tried, run.good, run.fallback, run.end) if run else ())])
        if used < last < n - 1 and t[-1] - t[last] <= self._frame + 1e-9:
            self._n = last + 1
            if run is not None:
                run.scanned = min(run.scanned, last)

    def preview_keys(self) -> list[DriverKey]:
        """The final keys plus the newest sample as a provisional key (for drawing)."""
        keys = list(self.keys)
        if self._n and (not keys or self._buf[0, self._n - 1] > keys[-1].t):
            t, x, y, psi, v = self._buf[:, self._n - 1]
            keys.append(self._key(self._n - 1, v < 0 if self._run is None
                                  else self._run.direction < 0))
        return keys

    def _step(self, final: bool) -> int:
        """One unit of work: returns the samples a segment test evaluated (0 when it
        made none), or -1 when it has to wait for more samples."""
        n = self._n
        if n == 0:
            return -1
        s = self.settings
        speed = self._buf[4]
        if not self.keys:
            self._start_track()
            return 0
        run = self._run
        if run is not None and run.start >= n - 1 and final:
            return -1
        if run is None:
            # Standing: wait for the vehicle to move off.
            i = self._stop_start
            j = i + 1
            while j < n and abs(speed[j]) <= s.stop_speed:
                j += 1
            if j >= n:
                return -1
            self._move_off(j)
            return 0
        # Moving: where does this run end (a stop or a change of direction)?
        if not final:  # a later sample may still widen the limit flags of recent ones
            t_last = self._buf[0, n - 1]
            n = int(np.searchsorted(self._buf[0, :n], t_last - AT_LIMIT_WIDEN, side="right"))
            if n <= run.start + 1:
                return -1
        end = self._run_end(run, n)
        limit_end = end if end >= 0 else n - 1
        c = max(int(np.searchsorted(self._buf[0, : self._n], run.next_time - 1e-9)),
                run.tried + 1, run.start + 1)
        if c > limit_end:
            if end >= 0:
                return self._close_run(run, end)
            if final:
                return self._close_run(run, n - 1)
            return -1
        self._test(run, c)
        ok = self._result[R_OK] > 0
        t = self._buf[0]
        if ok:
            run.good, run.failing_since = c, -1
            run.good_result[:] = self._result
            self.last_error = float(self._result[R_POSITION])
        else:
            if run.failing_since < 0:
                run.failing_since = c
            if self._within_tolerance():
                run.fallback = c
                run.fallback_result[:] = self._result
        too_long = t[c] - t[run.start] > s.max_segment
        gave_up = run.failing_since >= 0 and t[c] - t[run.failing_since] >= s.patience
        if (gave_up or too_long) and run.good > run.start:
            self._commit(run, run.good, run.good_result)
        elif (gave_up or too_long) and run.fallback > run.start:
            # Nothing fits inside the limits (the drive was at one): keep the closest.
            self._commit(run, run.fallback, run.fallback_result)
        elif gave_up or too_long:
            self._commit_forced(run, run.start + 1)
        else:
            run.tried, run.next_time = c, self._candidate_after(run.start, c)
        return c - run.start + 1 if self._run is run else 1

    def _within_tolerance(self) -> bool:
        """The last test reproduced the samples (whatever limit it broke)."""
        r = self._result
        return (r[R_REASON] not in (FAIL_HANDLES, FAIL_PINNED)
                and r[R_POSITION] <= self.settings.tolerance
                and r[R_HEADING] <= self._heading_tol)

    def _candidate_after(self, start: int, c: int) -> float:
        """When the next candidate after c is: ``candidate_interval`` on, or a fraction
        of the segment so far (so a long segment costs few tests)."""
        t = self._buf[0]
        s = self.settings
        return float(t[c] + max(s.candidate_interval, s.candidate_growth * (t[c] - t[start])))

    def _run_end(self, run: _Run, n: int) -> int:
        """First sample after the run's start (below n) that stands or moves the other
        way, or -1; found once per run (samples are scanned once)."""
        if run.end >= 0:
            return run.end if run.end < n else -1
        first = max(run.start + 1, run.scanned + 1)
        if first < n:
            v = self._buf[4, first:n]
            hit = np.flatnonzero((np.abs(v) <= self.settings.stop_speed) | (v * run.direction < 0))
            if hit.size:
                i = first + int(hit[0])
                self._buf[4, i] = 0.0  # standing, or turning back through a standstill
                run.end = i
                return i
            run.scanned = n - 1
        return -1

    def _test(self, run: _Run, b: int) -> None:
        t, x, y, psi, v = self._buf[:, : self._n]
        s = self.settings
        fit_segment(t, x, y, psi, v, self._curvature, self._flags, run.start, b,
                    run.direction, self.limits,
                    s.tolerance, self._heading_tol, s.moving_speed, run.steer_before,
                    run.rate_before, run.junction_time, run.hold, self._result)
        self.tests += 1

    def _close_run(self, run: _Run, end: int) -> int:
        """The run ends at ``end``: that sample must become a key. Returns the samples
        the test evaluated."""
        cost = end - run.start + 1
        self._test(run, end)
        if self._result[R_OK] > 0:
            self._commit(run, end, self._result.copy())
            self._end_run(end)
        elif run.good > run.start:
            self._commit(run, run.good, run.good_result)
        elif self._within_tolerance():
            self._commit(run, end, self._result.copy())
            self._end_run(end)
        elif run.fallback > run.start:
            self._commit(run, run.fallback, run.fallback_result)
        else:
            self._commit_forced(run, end if end == run.start + 1 else run.start + 1)
            if self._key_samples[-1] == end:
                self._end_run(end)
        return cost

    def _end_run(self, end: int) -> None:
        """After the key at ``end`` the vehicle stands (maybe only for that sample, at a
        change of direction) until it moves off, either way."""
        self._run = None
        self._stop_start = end

    # -- keys ---------------------------------------------------------------------------

    def _key(self, i: int, reverse: bool, *, tan_in: float | None = None,
             tan_out: float | None = None, pinned: bool = True) -> DriverKey:
        t, x, y, psi, v = (float(a) for a in self._buf[:, i])
        moving = abs(v) > self.settings.stop_speed
        return DriverKey(t=t, x=x, y=y, heading_deg=math.degrees(psi), tan_in=tan_in,
                         tan_out=tan_out, reverse=bool(reverse),
                         speed_kmh=abs(v) / KMH if pinned and moving else None)

    def _start_track(self) -> None:
        speed = self._buf[4]
        s = self.settings
        if abs(speed[0]) <= s.stop_speed:
            speed[0] = 0.0
            self.keys.append(self._key(0, False))
            self._key_samples.append(0)
            self._run = None
            self._stop_start = 0
        else:
            self.keys.append(self._key(0, speed[0] < 0))
            self._key_samples.append(0)
            self._run = _Run(0, math.copysign(1.0, speed[0]))

    def _move_off(self, first_moving: int) -> None:
        """The vehicle stood from ``_stop_start`` and moves again at ``first_moving``."""
        start = self._stop_start
        last_standing = first_moving - 1
        buf = self._buf
        # Standing is standing: every standing sample takes the stop's pose.
        buf[1:4, start:first_moving] = buf[1:4, start:start + 1]
        buf[4, start:first_moving] = 0.0
        reverse = self.keys[-1].reverse
        hold = last_standing > start
        junction = self._frame
        if hold:  # the wheels may turn while it stands
            self.keys.append(self._key(last_standing, reverse))
            self._key_samples.append(last_standing)
            junction = float(buf[0, last_standing] - buf[0, start])
        direction = math.copysign(1.0, buf[4, first_moving])
        self._run = _Run(last_standing, direction, self._last_steer, self._last_rate,
                         junction, hold)

    def _commit(self, run: _Run, b: int, result: np.ndarray) -> None:
        """Make sample b a key, ending a segment from the run's start with ``result``."""
        previous = self.keys[-1]
        tan_out = float(result[R_TAN_OUT])
        self.keys[-1] = DriverKey(previous.t, previous.x, previous.y, previous.heading_deg,
                                  previous.tan_in, tan_out, previous.reverse,
                                  previous.speed_kmh)
        self.keys.append(self._key(b, run.direction < 0, tan_in=float(result[R_TAN_IN])))
        self._key_samples.append(b)
        self._last_steer, self._last_rate = float(result[R_STEER_END]), float(result[R_RATE_END])
        self._run = _Run(b, run.direction, self._last_steer, self._last_rate, self._frame,
                         next_time=self._candidate_after(b, b))

    def _commit_forced(self, run: _Run, b: int) -> None:
        """No candidate fitted: take the next sample as a key (automatic handles)."""
        self.keys.append(self._key(b, run.direction < 0))
        self._key_samples.append(b)
        self._last_steer, self._last_rate = math.nan, 0.0
        self._run = _Run(b, run.direction, next_time=self._candidate_after(b, b))

    def _close(self) -> None:
        """At the end of the samples: a vehicle that stands holds until the last one."""
        last = self._n - 1
        if last < 0:
            return
        if self._run is None and self._key_samples[-1] < last:
            buf = self._buf
            start = self._stop_start
            buf[1:4, start:last + 1] = buf[1:4, start:start + 1]
            self.keys.append(self._key(last, self.keys[-1].reverse))
            self._key_samples.append(last)


def fit_keys(samples: Samples, rig: Rig, settings: FitSettings | None = None) -> list[DriverKey]:
    """The fewest keys that reproduce ``samples`` with ``rig`` (the batch fit)."""
    fitter = KeyFitter(rig, settings)
    fitter.push_samples(samples)
    return fitter.finish()


def warm_up() -> None:
    """Compile the fit's kernels, or load them from numba's cache: a short straight drive,
    fitted as a recording fits one. A program calls it at start (in a thread), so that
    the first recording does not stop the window while they compile (about a minute on
    a first run)."""
    from realtime.model.rig import Dimensions, Limits

    rig = Rig(name="warm-up", dimensions=Dimensions(wheelbase=2.6, track_front=1.5,
                                                     track_rear=1.5),
              limits=Limits(max_speed_kmh=150, turning_circle=11.0, max_steer_rate_deg=40,
                            max_accel=3.0, max_brake=8.0))
    fitter = KeyFitter(rig)
    for i in range(72):
        t = i / 24.0
        fitter.push(t, 0.0, 10.0 * t, 0.0, 10.0)
        fitter.advance()
    fitter.finish()
