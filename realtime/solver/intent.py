"""The intent (Bezier rig) per frame, for every vehicle in one compiled call.

For each vehicle: Bezier segments and arc-length tables from its keys, timing slopes,
then per frame the travel distance s(t), the pose on the path at s, its speed and its
vehicle curvature. Also the path sampled at its table points (for the limit integrator
to look up while off the intent) and the path's runs: stretches between stops (keys
where the timing slope is zero, so holds and changes of gear), each in one direction.

A track whose last key is still moving (a pinned ``speed_kmh``) runs on straight and
brakes to rest at ``coast_decel`` rather than stopping dead; that extra key is virtual
(not reported).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from realtime.errors import InputError as KeyInputError
from realtime.model.bounds import (
    KEY_GAP_ROUNDING,
    MAX_COORD,
    MAX_EASE,
    MAX_HANDLE,
    MAX_KEY_TIME,
    MAX_KEYS,
    MAX_SPEED_KMH,
    MIN_EASE,
    MIN_KEY_GAP,
    MIN_MOVING_SPEED,
)
from realtime.model.take import DriverKey
from realtime.solver.angles import wrap_angle
from realtime.solver.layout import (
    FRAME_ROWS,
    I_CURVATURE,
    I_DIRECTION,
    I_DISTANCE,
    I_HEADING,
    I_RUN,
    I_SPEED,
    I_X,
    I_Y,
    K_EASE_IN,
    K_EASE_OUT,
    K_HEADING,
    K_REVERSE,
    K_SPEED,
    K_T,
    K_X,
    K_Y,
    KEY_COLUMNS,
    T_CURVATURE,
    T_DIRECTION,
    T_DISTANCE,
    T_HEADING,
    T_X,
    T_Y,
    TABLE_ROWS,
)
from realtime.solver.path import TABLE_SAMPLES, build_segments, param_at, pose_on_segment
from realtime.solver.timing import build_slopes, eased


@dataclass(frozen=True)
class IntentBlock:
    """Every vehicle's intent. V vehicles, F frames, K = most keys (+1 virtual)."""

    keys: np.ndarray  # (V, K, KEY_COLUMNS) packed keys, SI units
    key_input_count: np.ndarray  # (V,) keys given (a lone key counts as two: it holds)
    frames: np.ndarray  # (V, FRAME_ROWS, F): rows I_* (solver/layout.py)
    table: np.ndarray  # (V, TABLE_ROWS, N): rows T_* distance, x, y, heading, curvature, dir
    table_count: np.ndarray  # (V,)
    key_distance: np.ndarray  # (V, K)
    run_start: np.ndarray  # (V, R + 1) distance where each run starts (last: where it ends)
    run_direction: np.ndarray  # (V, R)
    run_rests: np.ndarray  # (V, R) 1 where the run ends at rest


def check_keys(keys: Sequence[DriverKey], track: int | str) -> None:
    """Refuse keys the solver cannot honour (callers of the Python API are not checked by a
    loader): non-finite or out-of-range values, unsorted, duplicate or too close times."""
    if len(keys) > MAX_KEYS:
        raise KeyInputError(f"track {track}: {len(keys)} keys; at most {MAX_KEYS}")
    previous = None
    for k in keys:
        if not _plainly_valid(k, previous):
            # names the fault, or passes what the quick test cannot vouch for (a bool, a
            # NumPy scalar)
            _check_each_key(keys, track)
            return
        previous = k.t


_PLAIN = (float, int)  # exactly these types take the quick test (a bool, NumPy scalars: not)
_GAP = MIN_KEY_GAP - KEY_GAP_ROUNDING


def _plainly_valid(k: DriverKey, previous: float | None) -> bool:
    """A quick test that passes only keys :func:`_check_each_key` accepts: plain numbers,
    within every range (a range with finite ends holds no NaN or inf)."""
    t, x, y, heading = k.t, k.x, k.y, k.heading_deg
    return (type(t) in _PLAIN and type(x) in _PLAIN and type(y) in _PLAIN
            and type(heading) in _PLAIN
            and 0.0 <= t <= MAX_KEY_TIME and -MAX_COORD <= x <= MAX_COORD
            and -MAX_COORD <= y <= MAX_COORD and -1e6 <= heading <= 1e6
            and (previous is None or t - previous >= _GAP)
            and _plain_handle(k.tan_in) and _plain_handle(k.tan_out)
            and _plain_within(k.speed_kmh, 0.0, MAX_SPEED_KMH)
            and _plain_within(k.ease_in, MIN_EASE, MAX_EASE)
            and _plain_within(k.ease_out, MIN_EASE, MAX_EASE))


def _plain_within(value: float | None, low: float, high: float) -> bool:
    """An optional field: None, or a plain number in [low, high]."""
    return value is None or (type(value) in _PLAIN and low <= value <= high)


def _plain_handle(value: float | None) -> bool:
    """An optional handle length: None, or a plain number in (0, MAX_HANDLE]."""
    return value is None or (type(value) in _PLAIN and 0.0 < value <= MAX_HANDLE)


def _check_each_key(keys: Sequence[DriverKey], track: int | str) -> None:
    """:func:`check_keys` field by field, saying which key and field fail."""
    previous = None
    for i, k in enumerate(keys):
        where = f"track {track}: key {i}"
        values = {"t": k.t, "x": k.x, "y": k.y, "heading_deg": k.heading_deg,
                  "tan_in": k.tan_in, "tan_out": k.tan_out, "speed_kmh": k.speed_kmh,
                  "ease_in": k.ease_in, "ease_out": k.ease_out}
        for name, value in values.items():
            if value is None and name in ("tan_in", "tan_out", "speed_kmh", "ease_in",
                                          "ease_out"):
                continue
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise KeyInputError(f"{where}: {name} must be a finite number, got {value!r}")
        if not 0.0 <= k.t <= MAX_KEY_TIME:
            raise KeyInputError(f"{where}: t must lie in [0, {MAX_KEY_TIME:g}] s, got {k.t:g}")
        if abs(k.x) > MAX_COORD or abs(k.y) > MAX_COORD:
            raise KeyInputError(f"{where}: x and y must lie within {MAX_COORD:g} m of the "
                                f"origin, got ({k.x:g}, {k.y:g})")
        if abs(k.heading_deg) > 1e6:
            raise KeyInputError(f"{where}: heading_deg {k.heading_deg:g} is out of range")
        for name in ("tan_in", "tan_out"):
            value = getattr(k, name)
            if value is not None and not 0.0 < value <= MAX_HANDLE:
                raise KeyInputError(f"{where}: {name} must lie in (0, {MAX_HANDLE:g}] m, "
                                    f"got {value:g}")
        for name in ("ease_in", "ease_out"):
            value = getattr(k, name)
            if value is not None and not MIN_EASE <= value <= MAX_EASE:
                raise KeyInputError(f"{where}: {name} must lie in [{MIN_EASE:g}, {MAX_EASE:g}] "
                                    f"(a share of the time to the next key), got {value:g}")
        if k.speed_kmh is not None and not 0.0 <= k.speed_kmh <= MAX_SPEED_KMH:
            raise KeyInputError(f"{where}: speed_kmh must lie in [0, {MAX_SPEED_KMH:g}], "
                                f"got {k.speed_kmh:g}")
        if previous is not None and not k.t - previous >= MIN_KEY_GAP - KEY_GAP_ROUNDING:
            problem = ("unsorted" if k.t < previous else "duplicate" if k.t == previous
                       else f"less than {MIN_KEY_GAP:g} s after the key before")
            raise KeyInputError(f"{where}: time {k.t!r} is {problem} ({previous!r}); keys "
                                f"need strictly increasing times, {MIN_KEY_GAP:g} s apart")
        previous = k.t


def _speed(k: DriverKey) -> float:
    """The pinned speed in m/s (NaN where free); a crawl below MIN_MOVING_SPEED is a stop."""
    if k.speed is None:
        return np.nan
    return 0.0 if k.speed < MIN_MOVING_SPEED else k.speed


def _or_nan(value: float | None) -> float:
    return np.nan if value is None else value


def key_rows(keys_list: Sequence[Sequence[DriverKey]]) -> int:
    """Rows per vehicle of :func:`pack_keys`'s array: the most keys (a lone key counts as
    two: it holds), plus the spare."""
    return max((max(2, len(k)) for k in keys_list), default=2) + 1


def pack_keys(keys_list: Sequence[Sequence[DriverKey]],
              names: Sequence[str] | None = None,
              rows: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Keys as (V, K + 1, KEY_COLUMNS) (one spare row per vehicle; ``rows``: K + 1 at
    least this, as for a larger batch these vehicles belong to) and counts (V,).

    Raises ValueError naming the track (``names[v]``, else its number) and the key when a
    track has no keys, a key's time, position or heading is not a finite number, or the
    times do not increase."""
    def track(v: int) -> str:
        return f"track {names[v]!r}" if names is not None else f"track {v}"

    counts = np.array([max(2, len(k)) for k in keys_list], dtype=np.int64)
    packed = np.full((len(keys_list), max(key_rows(keys_list), rows or 0), KEY_COLUMNS), np.nan)
    for v, keys in enumerate(keys_list):
        if not keys:
            check_track_keys(keys, track(v))
        rows = [(k.t, k.x, k.y, k.heading, _or_nan(k.tan_in), _or_nan(k.tan_out),
                 float(k.reverse), _speed(k), _or_nan(k.ease_in), _or_nan(k.ease_out))
                for k in keys]
        if len(rows) == 1:  # a parked vehicle: hold its one key
            rows.append((rows[0][0] + 1.0, *rows[0][1:4], np.nan, np.nan, 0.0, np.nan, np.nan,
                         np.nan))
        previous = -math.inf
        for row in rows[: len(keys)]:
            # One test per key on good input (a NaN or inf anywhere makes the sum one).
            if not (row[0] > previous and math.isfinite(row[0] + row[1] + row[2] + row[3])):
                check_track_keys(keys, track(v))  # says which key, and why
            previous = row[0]
        packed[v, : len(rows)] = rows
    return packed, counts


def check_track_keys(keys: Sequence[DriverKey], track: str) -> None:
    """What the solver needs of one track's keys, or a ValueError saying which key fails."""
    if not keys:
        raise ValueError(f"{track} has no keys; a track needs at least one key")
    for k, key in enumerate(keys):
        for field in ("t", "x", "y", "heading_deg"):
            value = getattr(key, field)
            if not isinstance(value, numbers.Real) or not math.isfinite(value):
                raise ValueError(f"{track}, key {k}: {field} must be a finite number, got "
                                 f"{value!r}")
        if k > 0 and key.t <= keys[k - 1].t:
            raise ValueError(f"{track}, key {k}: time {key.t:g} s is not after key {k - 1}'s "
                             f"{keys[k - 1].t:g} s; key times must increase")


@njit(cache=True)
def _prepare(keys: np.ndarray, count: int, coast: float, control: np.ndarray,
             direction: np.ndarray, length: np.ndarray, table_s: np.ndarray,
             start: np.ndarray, slope: np.ndarray) -> int:
    """Segments and slopes; appends the virtual run-out key when the track ends moving."""
    for attempt in range(2):
        # the second time round only the run-out's segment is new (the gears of holds
        # are set again from the moving segments, as the first time)
        build_segments(keys, count, control, direction, length, table_s, attempt * (count - 2))
        start[0] = 0.0
        for i in range(count - 1):
            start[i + 1] = start[i] + length[i]
        build_slopes(keys[:, K_T], start, direction, keys[:, K_SPEED], count, slope)
        end_speed = slope[count - 1]
        # A run-out shorter than a millisecond would be a key on top of the last: a stop.
        if attempt == 1 or end_speed <= 0.0 or end_speed / coast < 1e-3:
            return count
        last = keys[count - 1]
        run_out = end_speed * end_speed / (2.0 * coast)
        d = -1.0 if last[K_REVERSE] > 0.5 else 1.0
        new = keys[count]
        new[:] = np.nan
        new[K_T] = last[K_T] + 2.0 * run_out / end_speed
        new[K_X] = last[K_X] - math.sin(last[K_HEADING]) * run_out * d
        new[K_Y] = last[K_Y] + math.cos(last[K_HEADING]) * run_out * d
        new[K_HEADING] = last[K_HEADING]
        new[K_REVERSE] = last[K_REVERSE]
        count += 1
    return count


@njit(cache=True, inline="always")
def _unwrap(previous: float, angle: float) -> float:
    """``angle`` moved by whole turns to within half a turn of ``previous``."""
    return previous + wrap_angle(angle - previous)


@njit(cache=True)
def _hold_curvature(seg: int, t: float, times: np.ndarray, control: np.ndarray,
                    direction: np.ndarray, length: np.ndarray, count: int) -> float:
    """Curvature while standing: from where the last move ended to where the next one
    starts, linearly in time over the whole stop, so the wheels turn while the vehicle
    stands instead of jumping when it stops and when it moves off."""
    before, after = seg - 1, seg + 1
    while before >= 0 and length[before] <= 0.0:
        before -= 1
    while after < count - 1 and length[after] <= 0.0:
        after += 1
    if after >= count - 1:
        after = -1
    k0 = k1 = 0.0
    if before >= 0:
        k0 = pose_on_segment(control[before], direction[before], False, 0.0, 1.0)[3]
    if after >= 0:
        k1 = pose_on_segment(control[after], direction[after], False, 0.0, 0.0)[3]
    if before < 0:
        return k1
    if after < 0:
        return k0
    t0, t1 = times[before + 1], times[after]
    w = min(max((t - t0) / (t1 - t0), 0.0), 1.0) if t1 > t0 else 1.0
    return k0 + (k1 - k0) * w


@njit(cache=True, inline="always")
def _same_frame(out: np.ndarray, f: int) -> bool:
    """Frame f of (FRAME_ROWS, F) is frame f - 1's, bit for bit (a zero's sign too)."""
    for row in range(FRAME_ROWS):
        a, b = out[row, f], out[row, f - 1]
        if a != b or math.copysign(1.0, a) != math.copysign(1.0, b):
            return False
    return True


@njit(cache=True)
def intent_kernel(keys: np.ndarray, counts: np.ndarray, coast: np.ndarray, time: np.ndarray,
                  frames: np.ndarray, table: np.ndarray, table_count: np.ndarray,
                  key_distance: np.ndarray, run_start: np.ndarray, run_direction: np.ndarray,
                  run_rests: np.ndarray) -> None:
    n_v, k_max = keys.shape[0], keys.shape[1]
    n = TABLE_SAMPLES
    control = np.empty((k_max, 4, 2))
    direction = np.empty(k_max)
    length = np.empty(k_max)
    table_s = np.empty((k_max, n))
    start = np.empty(k_max)
    slope = np.empty(k_max)
    stop_keys = np.empty(k_max, dtype=np.int64)
    for v in range(n_v):
        kv = keys[v]
        count = _prepare(kv, counts[v], coast[v], control, direction, length, table_s, start,
                         slope)
        key_distance[v, :count] = start[:count]
        times, ease_in, ease_out = kv[:, K_T], kv[:, K_EASE_IN], kv[:, K_EASE_OUT]
        # Runs between stops.
        n_stops = 0
        for i in range(count):
            if i == 0 or i == count - 1 or slope[i] <= 0.0:
                stop_keys[n_stops] = i
                n_stops += 1
        for r in range(n_stops - 1):
            run_start[v, r] = start[stop_keys[r]]
            run_direction[v, r] = direction[min(stop_keys[r], count - 2)]
            run_rests[v, r] = 1.0 if slope[stop_keys[r + 1]] <= 0.0 else 0.0
        run_start[v, n_stops - 1:] = start[stop_keys[n_stops - 1]]
        run_direction[v, n_stops - 1:] = run_direction[v, n_stops - 2]
        run_rests[v, n_stops - 1:] = run_rests[v, n_stops - 2]
        # Frames. Past the last key each frame is computed from the same inputs and the
        # heading before it, so once two such frames are the same, so is every later one:
        # those are copied.
        run = 0
        prev_heading = kv[0, K_HEADING]
        out = frames[v]
        t_end = times[count - 1]
        fixed = False
        for f in range(time.shape[0]):
            if fixed and time[f] > t_end:
                for row in range(FRAME_ROWS):
                    out[row, f] = out[row, f - 1]
                continue
            s, ds, _, seg_t = eased(time[f], times, start, slope, ease_in, ease_out, count)
            while run < n_stops - 2 and time[f] >= times[stop_keys[run + 1]]:
                run += 1
            # the segment holding distance s (the last one starting at or before s); a hold
            # keeps its own segment, so its wheels turn over the stop (_hold_curvature)
            seg = seg_t
            while (length[seg_t] > 0 and seg < count - 2 and s >= start[seg + 1]
                   and length[seg + 1] > 0):
                seg += 1
            while seg > 0 and s < start[seg]:
                seg -= 1
            hold = length[seg] <= 0.0
            u = 0.0 if hold else param_at(table_s[seg], s - start[seg])
            x, y, heading, curvature = pose_on_segment(control[seg], direction[seg], hold,
                                                       kv[seg, K_HEADING], u)
            if hold:
                curvature = _hold_curvature(seg, time[f], times, control, direction, length,
                                            count)
            heading = _unwrap(prev_heading, heading)
            prev_heading = heading
            out[I_X, f], out[I_Y, f], out[I_HEADING, f] = x, y, heading
            out[I_CURVATURE, f] = curvature
            out[I_SPEED, f] = ds * direction[seg_t]
            out[I_DISTANCE, f], out[I_DIRECTION, f], out[I_RUN, f] = s, direction[seg_t], run
            fixed = f > 0 and time[f] > t_end and time[f - 1] > t_end and _same_frame(out, f)
        # The path at its table points, for lookups off the intent.
        m = 0
        prev_heading = kv[0, K_HEADING]
        for seg in range(count - 1):
            hold = length[seg] <= 0.0
            for j in range(n):
                x, y, heading, curvature = pose_on_segment(
                    control[seg], direction[seg], hold, kv[seg, K_HEADING], j / (n - 1))
                heading = _unwrap(prev_heading, heading)
                prev_heading = heading
                tv = table[v]
                tv[T_DISTANCE, m] = start[seg] + (0.0 if hold else table_s[seg, j])
                tv[T_X, m], tv[T_Y, m], tv[T_HEADING, m] = x, y, heading
                tv[T_CURVATURE, m] = curvature
                tv[T_DIRECTION, m] = direction[seg]
                m += 1
        table_count[v] = m
        for row in range(TABLE_ROWS):
            table[v, row, m:] = table[v, row, m - 1]


def intent_block(keys_list: Sequence[Sequence[DriverKey]], time: np.ndarray,
                 coast_decel: np.ndarray, names: Sequence[str] | None = None,
                 rows: int | None = None) -> IntentBlock:
    """Every vehicle's intent at ``time`` (F,); ``names`` name the tracks in errors;
    ``rows``: as in :func:`pack_keys` (each vehicle's answer is the same in any batch
    whose arrays are as wide)."""
    packed, counts = pack_keys(keys_list, names, rows)
    n_v, k_max = packed.shape[:2]
    frames = np.empty((n_v, FRAME_ROWS, len(time)))  # (the kernel writes every frame)
    table = np.zeros((n_v, TABLE_ROWS, (k_max - 1) * TABLE_SAMPLES))
    table_count = np.zeros(n_v, dtype=np.int64)
    key_distance = np.zeros((n_v, k_max))
    run_start = np.zeros((n_v, k_max))
    run_direction = np.ones((n_v, k_max - 1))
    run_rests = np.ones((n_v, k_max - 1))
    intent_kernel(packed, counts, np.asarray(coast_decel, dtype=float),
                  np.asarray(time, dtype=float), frames, table, table_count, key_distance,
                  run_start, run_direction, run_rests)
    return IntentBlock(packed, counts, frames, table, table_count, key_distance, run_start,
                       run_direction, run_rests)
