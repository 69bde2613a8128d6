"""``.chan`` export: one text file per node, ``frame tx ty tz rx ry rz``, for Nuke and Houdini.

Files go into the ``--out`` folder, one sub-folder per vehicle::

    OUT/export.json                     fps, frame range, axes, rotation order, hierarchy
    OUT/<vehicle>/<vehicle>.chan        the vehicle root (chassis on the ground)
    OUT/<vehicle>/body.chan             the body, relative to the root
    OUT/<vehicle>/wheel_FL.chan         steer pivot, relative to the root
    OUT/<vehicle>/wheel_FL_spin.chan    spin, relative to its pivot

Translations in metres, rotations in degrees, rotation order XYZ (``R = Rz Ry Rx``: rotate
about X first, then Y, then Z), angles continuous over frames. Values are local to the
parent node (``space="local"``) or world transforms (``space="world"``, for a package
where parenting the nodes is awkward). ``up="y"`` (default) re-expresses everything in a
Y-up world, as Nuke, Houdini and Maya use; ``up="z"`` keeps ours, for Blender. Each file
starts with ``#`` comment lines stating all of this (``header=False`` leaves them out).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from realtime.errors import FileFormatError, RealtimeError
from realtime.export.bake import ExportScene
from realtime.export.nodes import NodeTrack, vehicle_nodes, world_transforms
from realtime.model.atomic import atomic_folder, check_target, safe_file_name

UPS = ("y", "z")
SPACES = ("local", "world")
ROTATION_ORDER = "XYZ"


def chan_file(vehicle: str, node: NodeTrack) -> str:
    """The file of ``node`` relative to the export folder."""
    rest = node.name[len(vehicle):].strip("/")
    leaf = _safe(rest.replace("/", "_")) if rest else _safe(vehicle)
    return f"{_safe(vehicle)}/{leaf}.chan"


def _safe(name: str) -> str:
    return safe_file_name(name, "vehicle")


def check_chan_folder(folder: Path) -> None:
    """Refuse an existing folder that is not empty and holds no earlier export: the export
    swaps the whole folder, which must never take a user's other files with it."""
    check_target(folder, folder=True)
    if folder.is_dir() and any(folder.iterdir()) and not (folder / "export.json").is_file():
        raise RealtimeError(f"{folder}: folder holds other files and no export.json of an "
                            "earlier .chan export; give a new or empty folder")


def write_chan(scene: ExportScene, folder: str | Path, *, up: str = "y",
               space: str = "local", header: bool = True) -> list[Path]:
    """Write one ``.chan`` per node into ``folder`` (created if missing); return the files.

    ``header=False`` leaves out the ``#`` comment lines, for readers that take only numbers
    (``export.json`` still states the columns, axes and rotation order).
    """
    if up not in UPS:
        raise RealtimeError(f"--up: expected one of {', '.join(UPS)}, got {up!r}")
    if space not in SPACES:
        raise RealtimeError(f"--space: expected one of {', '.join(SPACES)}, got {space!r}")
    folder = Path(folder)
    if folder.suffix.lower() == ".chan":
        raise RealtimeError(f"{folder}: .chan export writes a folder of files; give a folder")
    check_chan_folder(folder)
    frames = scene.frames
    manifest: dict = {
        **scene.metadata(),
        "format": 1,
        "columns": ["frame", "tx", "ty", "tz", "rx", "ry", "rz"],
        "rotation_order": ROTATION_ORDER,
        "angles": "degrees",
        "up_axis": up.upper(),
        "space": space,
        "nodes": [],
    }
    texts: dict[str, str] = {}
    for vehicle in scene.vehicles:
        nodes = vehicle_nodes(vehicle.motion)
        if space == "world":
            world = world_transforms(nodes)
            nodes = [NodeTrack(n.name, None, n.part, world[n.name], n.wheel, n.spin)
                     for n in nodes]
        parents = {n.name: n.parent for n in vehicle_nodes(vehicle.motion)}
        for node in nodes:
            name = chan_file(vehicle.name, node)
            if name in texts:
                raise RealtimeError(f"two nodes would write {name}; rename a vehicle")
            texts[name] = _chan_text(scene, node, frames, up, space, parents[node.name], header)
            manifest["nodes"].append({
                "node": node.name, "file": name,
                "parent": parents[node.name] if space == "local" else None,
            })
    with atomic_folder(folder) as tmp:
        for name, text in texts.items():
            target = tmp / name
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(text, encoding="utf-8")
        (tmp / "export.json").write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
    return [folder / name for name in texts] + [folder / "export.json"]


def _chan_text(scene: ExportScene, node: NodeTrack, frames: np.ndarray, up: str, space: str,
               parent: str | None, header: bool) -> str:
    relative = f"relative to {parent}" if space == "local" and parent else "world"
    lines = [
        f"# {node.name}: {relative}; scene {scene.name}, {scene.fps:g} fps, "
        f"frames {scene.first_frame}-{scene.last_frame}",
        f"# columns: frame tx ty tz rx ry rz; metres and degrees; {up.upper()} up",
        "# rotation order XYZ: R = Rz(rz) * Ry(ry) * Rx(rx) (X first, then Y, then Z)",
    ]
    table = np.column_stack([frames, node.translation(up), node.euler_deg(up)])
    rows = [
        f"{int(r[0])} {r[1]:.6f} {r[2]:.6f} {r[3]:.6f} {r[4]:.6f} {r[5]:.6f} {r[6]:.6f}"
        for r in table.tolist()
    ]
    return "\n".join((lines if header else []) + rows) + "\n"


def read_chan(path: str | Path) -> np.ndarray:
    """Rows ``frame tx ty tz rx ry rz`` of a ``.chan`` file, comments skipped; (F, 7)."""
    path = Path(path)
    rows = []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        values = line.split()
        if len(values) != 7:
            raise FileFormatError(path, f"line {number}", f"expected 7 numbers, got {len(values)}")
        rows.append([float(v) for v in values])
    return np.array(rows).reshape(-1, 7)
