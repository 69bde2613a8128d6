"""The zero rig, remembered per vehicle.

The zero rig is a pure function of a vehicle's intent, reference, runs and limits, and
where the keys ask more than the rig can do its refinement is the solver's costliest
stage (:mod:`realtime.solver.refine`). An editor solves the same vehicle again and again
with the same keys (every step of a budgeted ground re-solve, a rig change that leaves
the limits alone, an undo), so the answers of the last ``CAPACITY`` vehicles are kept,
keyed by a digest of everything the kernel reads; only the vehicles not among them go
through :func:`realtime.solver.limits.integrate_zero_rig`.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict

import numpy as np

from realtime.solver.layout import ZERO_ROWS
from realtime.solver.limits import ITERATIONS, integrate_zero_rig

CAPACITY = 256  # vehicles' answers kept (about 20 KB each at 300 frames)

_answers: OrderedDict[bytes, tuple[np.ndarray, np.ndarray, int]] = OrderedDict()
_lock = threading.Lock()


def _digest(dt: float, i: int, intent: np.ndarray, reference: np.ndarray, table_n: np.ndarray,
            stops: np.ndarray, run_dir: np.ndarray, run_rests: np.ndarray,
            limits: np.ndarray, iterations: int) -> bytes:
    h = hashlib.blake2b(digest_size=20)
    h.update(np.array([dt, iterations, intent.shape[2], table_n[i]], dtype=np.float64).tobytes())
    for part in (intent[i], reference[i, :, : int(table_n[i])], stops[i], run_dir[i],
                 run_rests[i], limits[i]):
        h.update(np.ascontiguousarray(part, dtype=np.float64).tobytes())
    return h.digest()


def zero_rig(dt: float, intent: np.ndarray, reference: np.ndarray, table_n: np.ndarray,
             stops: np.ndarray, run_dir: np.ndarray, run_rests: np.ndarray, limits: np.ndarray,
             iterations: int = ITERATIONS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(out, flags, settled)`` of :func:`~realtime.solver.limits.integrate_zero_rig` for
    every vehicle, computing only those not solved before with the same inputs."""
    v, frames = intent.shape[0], intent.shape[2]
    out = np.zeros((v, ZERO_ROWS, frames))
    flags = np.zeros((v, frames), dtype=np.int64)
    settled = np.zeros(v, dtype=np.int64)
    keys = [_digest(dt, i, intent, reference, table_n, stops, run_dir, run_rests, limits,
                    iterations) for i in range(v)]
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
        pick = np.array(missing)
        sub_out = np.zeros((len(pick), ZERO_ROWS, frames))
        sub_flags = np.zeros((len(pick), frames), dtype=np.int64)
        sub_settled = np.zeros(len(pick), dtype=np.int64)
        integrate_zero_rig(dt, np.ascontiguousarray(intent[pick]),
                           np.ascontiguousarray(reference[pick]), table_n[pick], stops[pick],
                           run_dir[pick], run_rests[pick], limits[pick], sub_out, sub_flags,
                           sub_settled, iterations)
        out[pick], flags[pick], settled[pick] = sub_out, sub_flags, sub_settled
        with _lock:
            for j, i in enumerate(missing):
                _answers[keys[i]] = (sub_out[j].copy(), sub_flags[j].copy(), int(sub_settled[j]))
                _answers.move_to_end(keys[i])
            while len(_answers) > CAPACITY:
                _answers.popitem(last=False)
    return out, flags, settled


def forget() -> None:
    """Drop every kept answer (for benchmarks that time the kernel itself)."""
    with _lock:
        _answers.clear()
