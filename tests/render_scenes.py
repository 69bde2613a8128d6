"""Small known scenes for the render and app tests, written into a temporary folder."""

from __future__ import annotations

import json
import os
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RIGS = REPO / "scenes" / "default" / "rigs"


def write_scene(folder: Path, tracks: list[dict], cameras: str = "", terrain: str = "flat",
                rig: str = "sedan") -> Path:
    """A scene folder with flat terrain and the given tracks (keys as take-file dicts)."""
    folder.mkdir(parents=True, exist_ok=True)
    # Use the shipped rig in place (its model binding is relative to the rig file).
    rig_ref = Path(os.path.relpath(RIGS / f"{rig}.rig.toml", folder)).as_posix()
    take = {"format": 1, "fps": 24.0,
            "tracks": [{"name": t["name"], "rig": rig_ref, "keys": t["keys"]}
                       for t in tracks]}
    (folder / "take.take.json").write_text(json.dumps(take), encoding="utf-8")
    vehicles = "".join(
        f'\n[vehicles.{t["name"]}]\ncolor = {list(t.get("color", (0.9, 0.1, 0.1)))}\n'
        for t in tracks)
    (folder / "scene.toml").write_text(
        f'format = 1\nname = "test"\nterrain = "{terrain}"\ntake = "take.take.json"\n'
        f"{vehicles}{cameras}", encoding="utf-8")
    return folder


STRAIGHT = [{"t": 0.0, "x": 0.0, "y": 0.0, "heading_deg": 0.0},
            {"t": 4.0, "x": 0.0, "y": 24.0, "heading_deg": 0.0}]
TOP_CAMERA = """
[[cameras]]
name = "above"
position = [0.0, 12.0, 40.0]
target = [0.0, 12.001, 0.0]
fov_deg = 50.0
"""


def straight_scene(folder: Path) -> Path:
    """One red sedan driving 24 m along +Y in 4 s, with a camera looking down on it."""
    return write_scene(folder, [{"name": "car", "keys": STRAIGHT, "color": (0.9, 0.1, 0.1)}],
                       TOP_CAMERA)
