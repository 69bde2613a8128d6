"""Small known scenes for the render and app tests, written into a temporary folder."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RIGS = REPO / "scenes" / "default" / "rigs"


def write_scene(folder: Path, tracks: list[dict], cameras: str = "", terrain: str = "flat",
                rig: str = "sedan", own_rig: bool = False) -> Path:
    """A scene folder with flat terrain and the given tracks (keys as take-file dicts).

    The tracks use the shipped rig file in place, read-only; ``own_rig`` gives the scene
    its own copy instead (bound to the shipped model), for tests that save rigs."""
    folder.mkdir(parents=True, exist_ok=True)
    rig_file = RIGS / f"{rig}.rig.toml"
    if own_rig:
        rig_file = copy_rig(rig, folder)
    rig_ref = Path(os.path.relpath(rig_file, folder)).as_posix()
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


def copy_rig(rig: str, folder: Path) -> Path:
    """A copy of the shipped rig ``rig`` in ``folder``, its model path bound to the shipped
    model (the path in the file is relative to the rig file)."""
    shipped = RIGS / f"{rig}.rig.toml"
    text = shipped.read_text(encoding="utf-8")
    match = re.search(r'^model = "([^"]+)"$', text, flags=re.MULTILINE)
    if match:
        model = (RIGS / match.group(1)).resolve()
        moved = Path(os.path.relpath(model, folder)).as_posix()
        text = text[:match.start(1)] + moved + text[match.end(1):]
    copy = folder / shipped.name
    copy.write_text(text, encoding="utf-8")
    return copy


STRAIGHT = [{"t": 0.0, "x": 0.0, "y": 0.0, "heading_deg": 0.0},
            {"t": 4.0, "x": 0.0, "y": 24.0, "heading_deg": 0.0}]
TOP_CAMERA = """
[[cameras]]
name = "above"
position = [0.0, 12.0, 40.0]
target = [0.0, 12.001, 0.0]
fov_deg = 50.0
"""


def straight_scene(folder: Path, own_rig: bool = False) -> Path:
    """One red sedan driving 24 m along +Y in 4 s, with a camera looking down on it."""
    return write_scene(folder, [{"name": "car", "keys": STRAIGHT, "color": (0.9, 0.1, 0.1)}],
                       TOP_CAMERA, own_rig=own_rig)
