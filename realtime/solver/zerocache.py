"""The zero rig, remembered per vehicle.

The zero rig is a pure function of a vehicle's intent, reference, runs and limits, and
where the keys ask more than the rig can do its refinement is the solver's costliest
stage (:mod:`realtime.solver.refine`). An editor solves the same vehicle again and again
with the same keys (every step of a budgeted ground re-solve, a rig change that leaves
the limits alone, an undo), so the answers of the last ``CAPACITY`` vehicles are kept,
keyed by a digest of everything the kernel reads; only the vehicles not among them go
through :func:`realtime.solver.limits.integrate_zero_rig`, shared out over the machine's
cores (the kernel releases the GIL, and every vehicle is independent).

The digest is of the kernel's arrays (about 88 KB a vehicle at 300 frames) unless the
caller gives one per vehicle of what those arrays are computed from (:func:`key_digests`:
its packed keys, coast deceleration, frame rate, frame count and limits row, a few hundred
bytes), as :func:`realtime.solver.solve_many` does.
"""

from __future__ import annotations

import hashlib
import os
import struct
import threading
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from realtime.solver import intentcache
from realtime.solver.layout import ZERO_ROWS
from realtime.solver.limits import ITERATIONS, integrate_zero_rig

CAPACITY = 256  # vehicles' answers kept (about 20 KB each at 300 frames)
WORKERS = max(1, min(8, len(os.sched_getaffinity(0))))  # threads sharing out the vehicles
CHUNKS = 4  # parts per thread

_answers: OrderedDict[bytes, tuple[np.ndarray, np.ndarray, int]] = OrderedDict()
_lock = threading.Lock()
_pool: ThreadPoolExecutor | None = None


def _workers() -> ThreadPoolExecutor:
    global _pool
    with _lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(WORKERS, thread_name_prefix="zero-rig")
        return _pool


def _integrate(dt: float, pick: np.ndarray, intent: np.ndarray, reference: np.ndarray,
               table_n: np.ndarray, stops: np.ndarray, run_dir: np.ndarray,
               run_rests: np.ndarray, limits: np.ndarray,
               iterations: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The kernel on the vehicles ``pick``."""
    frames = intent.shape[2]
    out = np.zeros((len(pick), ZERO_ROWS, frames))
    flags = np.zeros((len(pick), frames), dtype=np.int64)
    settled = np.zeros(len(pick), dtype=np.int64)
    integrate_zero_rig(dt, np.ascontiguousarray(intent[pick]),
                       np.ascontiguousarray(reference[pick]), table_n[pick], stops[pick],
                       run_dir[pick], run_rests[pick], limits[pick], out, flags, settled,
                       iterations)
    return out, flags, settled


def key_digests(keys: np.ndarray, key_input_count: np.ndarray, coast: np.ndarray, fps: float,
                frames: int, limits: np.ndarray) -> list[bytes]:
    """Per vehicle, a digest of what its zero rig (less the iteration count) is computed
    from: its packed keys (V, K, C) as the intent kernel leaves them (every row, the spare
    and the run-out key included), the keys given, its coast deceleration, the frame rate
    and frame count of the time grid ``arange(frames) / fps``, and its limits row. The
    shapes are in it too, so two different inputs never give the same bytes to hash."""
    keys = np.ascontiguousarray(keys, dtype=np.float64)
    limits = np.ascontiguousarray(limits, dtype=np.float64)
    counts = np.asarray(key_input_count, dtype=np.int64)
    coast = np.asarray(coast, dtype=np.float64)
    head = struct.pack("<d4q", float(fps), int(frames), keys.shape[1], keys.shape[2],
                       limits.shape[1])
    digests = []
    for i in range(keys.shape[0]):
        h = hashlib.blake2b(head, digest_size=20, person=b"zero-rig keys")
        h.update(struct.pack("<qd", int(counts[i]), float(coast[i])))
        h.update(keys[i].tobytes())
        h.update(limits[i].tobytes())
        digests.append(h.digest())
    return digests


def _digest(dt: float, i: int, intent: np.ndarray, reference: np.ndarray, table_n: np.ndarray,
            stops: np.ndarray, run_dir: np.ndarray, run_rests: np.ndarray,
            limits: np.ndarray, iterations: int) -> bytes:
    h = hashlib.blake2b(digest_size=20, person=b"zero-rig arrays")
    h.update(np.array([dt, iterations, intent.shape[2], table_n[i]], dtype=np.float64).tobytes())
    for part in (intent[i], reference[i, :, : int(table_n[i])], stops[i], run_dir[i],
                 run_rests[i], limits[i]):
        h.update(np.ascontiguousarray(part, dtype=np.float64).tobytes())
    return h.digest()


def zero_rig(dt: float, intent: np.ndarray, reference: np.ndarray, table_n: np.ndarray,
             stops: np.ndarray, run_dir: np.ndarray, run_rests: np.ndarray, limits: np.ndarray,
             iterations: int = ITERATIONS, digests: list[bytes] | None = None,
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(out, flags, settled)`` of :func:`~realtime.solver.limits.integrate_zero_rig` for
    every vehicle, computing only those not solved before with the same inputs.

    ``digests`` (per vehicle, from :func:`key_digests`): what the arrays were computed
    from, in place of a digest of the arrays themselves; the caller vouches that equal
    digests mean equal arrays."""
    v, frames = intent.shape[0], intent.shape[2]
    out = np.zeros((v, ZERO_ROWS, frames))
    flags = np.zeros((v, frames), dtype=np.int64)
    settled = np.zeros(v, dtype=np.int64)
    if digests is None:
        keys = [_digest(dt, i, intent, reference, table_n, stops, run_dir, run_rests, limits,
                        iterations) for i in range(v)]
    else:
        if len(digests) != v:
            raise ValueError(f"{len(digests)} digests for {v} vehicles")
        tail = struct.pack("<dq", dt, int(iterations))
        keys = [d + tail for d in digests]
    missing = []
    with _lock:
        for i, key in enumerate(keys):
            found = _answers.get(key)
            if found is None:
                missing.append(i)
                continue
            _answers.move_to_end(key)
            out[i], flags[i], settled[i] = found
    if missing:
        # small parts, taken by whichever thread is free (vehicles differ in cost widely)
        parts = np.array_split(np.array(missing), min(len(missing), CHUNKS * WORKERS))
        args = (intent, reference, table_n, stops, run_dir, run_rests, limits, iterations)
        if len(parts) == 1:
            answers = [_integrate(dt, parts[0], *args)]
        else:
            answers = list(_workers().map(lambda pick: _integrate(dt, pick, *args), parts))
        for pick, (sub_out, sub_flags, sub_settled) in zip(parts, answers, strict=True):
            out[pick], flags[pick], settled[pick] = sub_out, sub_flags, sub_settled
        with _lock:
            for i in missing:
                _answers[keys[i]] = (out[i].copy(), flags[i].copy(), int(settled[i]))
                _answers.move_to_end(keys[i])
            while len(_answers) > CAPACITY:
                _answers.popitem(last=False)
    return out, flags, settled


def forget() -> None:
    """Drop every kept answer, and the kept intents and key checks
    (:mod:`realtime.solver.intentcache`): for benchmarks that time the work itself."""
    intentcache.forget()
    with _lock:
        _answers.clear()
