"""CSV export of an :class:`ExportScene`: the channel table of ``run.py solve``, same columns.

The table itself lives in :mod:`realtime.export.csv` (one implementation for ``solve`` and
``export``); this module feeds it the exported vehicles and frame range and writes the file
all-or-nothing like every other format.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from realtime.errors import RealtimeError
from realtime.export.bake import ExportScene
from realtime.export.csv import csv_text
from realtime.model.atomic import atomic_files


def write_table_csv(scene: ExportScene, path: str | Path) -> list[Path]:
    """Write every exported vehicle's per-frame channels to one CSV; return the file."""
    path = Path(path)
    if path.suffix.lower() != ".csv":
        raise RealtimeError(f"{path}: --out for CSV must end in .csv")
    if scene.full_motions:
        text = csv_text(scene.full_motions, np.arange(scene.first_frame, scene.last_frame + 1))
    elif scene.first_frame == 0:
        text = csv_text([v.motion for v in scene.vehicles])
    else:
        raise RealtimeError("CSV export of a frame range needs the whole solved motion")
    with atomic_files(path) as (tmp,):
        tmp.write_text(text, encoding="utf-8")
    return [path]
