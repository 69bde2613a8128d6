"""Each track's checked keys and intent, remembered between solves.

An editor solves the whole document after every edit (each vehicle's zero rig sets how
long the timeline runs), but an edit changes one track's keys: every other track hands the
solver the very same tuple of keys as before. Keys are frozen (a tuple of frozen
:class:`~realtime.model.take.DriverKey`), so what is computed from that tuple alone stays
true while the tuple lives: its check, and its intent on a given time grid, at a given
coast deceleration and array width. Those are kept per tuple (held, so its identity
cannot pass to another), the last ``CAPACITY`` tracks; a list of keys, which its owner may
change, is computed afresh each time. On the edit benchmark's 21 vehicles this takes the
intent of the 20 unchanged tracks (about 3 ms a solve) off every edit.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from collections.abc import Sequence

import numpy as np

from realtime.model.take import DriverKey
from realtime.solver.intent import IntentBlock, check_keys, intent_block, key_rows

CAPACITY = 512  # tracks' intents kept (each a view into the block it was computed in)
# IntentBlock's per-vehicle arrays, in the order a kept answer holds their rows.
FIELDS = ("keys", "key_input_count", "frames", "table", "table_count", "key_distance",
          "run_start", "run_direction", "run_rests")

_checked: OrderedDict[int, Sequence[DriverKey]] = OrderedDict()
_intents: OrderedDict[tuple, tuple] = OrderedDict()  # key -> (keys, rows)
_lock = threading.Lock()


def checked(keys: Sequence[DriverKey], track: int | str) -> None:
    """:func:`~realtime.solver.intent.check_keys`, once per tuple of keys."""
    frozen = type(keys) is tuple
    with _lock:
        if frozen and _checked.get(id(keys)) is keys:
            _checked.move_to_end(id(keys))
            return
    check_keys(keys, track)
    if frozen:
        with _lock:
            _checked[id(keys)] = keys
            while len(_checked) > CAPACITY:
                _checked.popitem(last=False)


def intent(keys_list: Sequence[Sequence[DriverKey]], time: np.ndarray,
           coast_decel: np.ndarray, names: Sequence[str] | None = None) -> IntentBlock:
    """:func:`~realtime.solver.intent.intent_block`, computing only the tracks whose
    answer (on this time grid, coast and width) is not kept: equal to it bit for bit."""
    time = np.asarray(time, dtype=float)
    coast = np.asarray(coast_decel, dtype=float)
    rows = key_rows(keys_list)
    grid = hashlib.blake2b(time.tobytes(), digest_size=16).digest()
    wanted = [(id(keys), rows, float(coast[v]), grid) if type(keys) is tuple else None
              for v, keys in enumerate(keys_list)]
    kept: dict[int, tuple] = {}
    with _lock:
        for v, key in enumerate(wanted):
            found = _intents.get(key) if key is not None else None
            if found is not None and found[0] is keys_list[v]:
                _intents.move_to_end(key)
                kept[v] = found[1]
    missing = [v for v in range(len(keys_list)) if v not in kept]
    fresh = None
    if missing:
        fresh = intent_block([keys_list[v] for v in missing], time, coast[missing],
                             None if names is None else [names[v] for v in missing], rows)
        with _lock:
            for j, v in enumerate(missing):
                if wanted[v] is not None:
                    _intents[wanted[v]] = (keys_list[v],
                                           tuple(getattr(fresh, f)[j] for f in FIELDS))
            while len(_intents) > CAPACITY:
                _intents.popitem(last=False)
    if not kept:
        return fresh
    arrays = []
    for f, name in enumerate(FIELDS):
        sample = kept[next(iter(kept))][f]
        whole = np.empty((len(keys_list), *np.shape(sample)), dtype=np.asarray(sample).dtype)
        for v, held in kept.items():
            whole[v] = held[f]
        if fresh is not None:
            whole[missing] = getattr(fresh, name)
        arrays.append(whole)
    return IntentBlock(**dict(zip(FIELDS, arrays, strict=True)))


def forget() -> None:
    """Drop every kept check and intent (for benchmarks that time the work itself)."""
    with _lock:
        _checked.clear()
        _intents.clear()
