"""Per-frame channels of baked motion, and the CSV file ``run.py solve --out`` writes.

:func:`motion_channels` is the one place that turns a :class:`Motion` into named columns
in file units (degrees, metres, m/s): ``run.py solve --out`` and the export's channel
table (:mod:`realtime.export.table`) both write these columns.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from realtime.model.atomic import write_atomic
from realtime.model.conventions import WHEEL_NAMES
from realtime.model.motion import Motion
from realtime.model.transforms import body_angles

WHEELS = tuple(name.lower() for name in WHEEL_NAMES)  # column suffixes: fl, fr, rl, rr
COLUMNS = (
    "vehicle", "frame", "time", "x", "y", "z", "heading_deg", "pitch_deg", "roll_deg", "speed",
    "steer_deg", *(f"steer_{w}_deg" for w in WHEELS[:2]), *(f"spin_{w}_deg" for w in WHEELS),
    *(f"susp_{w}" for w in WHEELS), "limit",
)


def motion_channels(motion: Motion, frames: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Named per-frame channels (F,) of one vehicle, in file units.

    x, y, z: the rear-axle centre in world space; heading, pitch and roll: the body's
    (ground plus secondary motion); speed along the heading, negative in reverse.
    """
    idx = np.arange(motion.frame_count) if frames is None else np.asarray(frames)
    heading, pitch, roll = body_angles(motion.body[idx, :3, :3])
    pos = motion.position[idx]
    ch: dict[str, np.ndarray] = {
        "frame": idx,
        "time": motion.time[idx],
        "x": pos[:, 0], "y": pos[:, 1], "z": pos[:, 2],
        "heading_deg": np.degrees(np.unwrap(heading)),
        "pitch_deg": np.degrees(pitch),
        "roll_deg": np.degrees(roll),
        "speed": motion.speed[idx],
        "steer_deg": np.degrees(motion.steer[idx]),
    }
    for i, w in enumerate(WHEELS[:2]):
        ch[f"steer_{w}_deg"] = np.degrees(motion.wheel_steer[idx, i])
    for i, w in enumerate(WHEELS):
        ch[f"spin_{w}_deg"] = np.degrees(motion.wheel_spin[idx, i])
    for i, w in enumerate(WHEELS):
        ch[f"susp_{w}"] = motion.suspension[idx, i]
    return ch


def csv_text(motions: Sequence[Motion], frames: np.ndarray | None = None) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(COLUMNS)
    for m in motions:
        ch = motion_channels(m, frames)
        labels = m.limit_labels()
        idx = ch["frame"]
        columns = [ch[c] for c in COLUMNS[2:-1]]
        for row, f in enumerate(idx.tolist()):
            writer.writerow([m.name, f, *(f"{col[row]:.6f}" for col in columns), labels[f]])
    return out.getvalue()


def write_csv(motions: Sequence[Motion], path: str | Path,
              frames: np.ndarray | None = None) -> None:
    """Write every vehicle's channels to one CSV, atomically."""
    write_atomic(path, csv_text(motions, frames))
