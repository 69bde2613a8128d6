"""Car models ready to draw or export: a body mesh and four wheel meshes in rig frames.

``CarModel.body`` is in the vehicle frame (metres, +Y forward, +X right, +Z up, origin at
the rear-axle centre at wheel-centre height); ``CarModel.wheels[i]`` (FL, FR, RL, RR) is in
its own hub frame (origin at the wheel centre, axle along +X), so a renderer draws the body
with ``Motion.body`` and wheel ``i`` with ``Motion.wheels[:, i]``. Meshes carry RGBA vertex
colours (body paint, glass, dark tyres, bright rims).

- :func:`placeholder_car_model` builds a clean car sized from the rig alone.
- :func:`load_car_model` uses the rig's ``[geometry]`` binding, or fits any model given as
  ``model_path`` (geometry swap: any rig drives any model). By default the model is fitted
  to the rig: body stretched to the rig's wheelbase and track, wheels scaled to the rig's
  radii and widths, so every wheel sits at the rig's hub and touches the ground.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from realtime.carparts import build_parts, spec_for_rig, wheel_parts
from realtime.errors import FileFormatError
from realtime.fit.axes import model_to_vehicle
from realtime.fit.loading import ModelGeometry, load_geometry
from realtime.model.geometry import WHEEL_NAMES, RigGeometry
from realtime.model.rig import Rig

GREY = np.array([180, 182, 186, 255], dtype=np.uint8)


@dataclass
class CarModel:
    """Meshes of one car: ``body`` in the vehicle frame, ``wheels`` (4) in hub frames."""

    name: str
    body: trimesh.Trimesh
    wheels: list[trimesh.Trimesh]
    source: Path | None = None
    geometry: RigGeometry | None = None

    @property
    def triangle_count(self) -> int:
        return len(self.body.faces) + sum(len(w.faces) for w in self.wheels)


def placeholder_car_model(rig: Rig) -> CarModel:
    """A clean car body and spoked, treaded wheels sized from the rig's dimensions."""
    spec = spec_for_rig(rig.dimensions, rig.name)
    body = [p.mesh for p in build_parts(spec) if p.role == "body"]
    wheels = [trimesh.util.concatenate([p.mesh for p in wheel_parts(spec, i, True)])
              for i in range(4)]
    return CarModel(rig.name, trimesh.util.concatenate(body), wheels)


def load_car_model(rig: Rig, model_path: str | Path | None = None, *,
                   fit_to_rig: bool = True) -> CarModel:
    """The rig's car model, ready to draw with the rig's Motion.

    With no ``model_path`` the rig's ``[geometry]`` binding names the model (relative to
    the rig file); without a binding the placeholder is returned. A ``model_path`` is
    fitted (wheels and body found automatically) and bound to this rig. ``fit_to_rig``
    scales the model to the rig's wheelbase, tracks and wheel sizes; without it the model
    keeps its own proportions and only its wheels are placed at the rig's hubs.
    """
    if model_path is None:
        if rig.geometry is None:
            return placeholder_car_model(rig)
        path = resolve_model_path(rig)
        geometry = load_geometry(path)
        binding = rig.geometry
    else:
        from realtime.fit import fit_geometry

        path = Path(model_path)
        geometry = load_geometry(path)
        binding = fit_geometry(geometry).geometry
    return model_from_binding(rig, geometry, binding, fit_to_rig=fit_to_rig)


BUNDLED_MODELS = Path(__file__).resolve().parent.parent / "scenes" / "models"


def resolve_model_path(rig: Rig) -> Path:
    """The model file of the rig's ``[geometry]`` binding.

    The path is relative to the rig file. A scene copied elsewhere loses what lay beside
    it (the bundled rigs name ``../../models/...``), so a missing file is looked up by its
    name in a ``models`` folder of the rig's folder or any folder above it, then among the
    bundled models; only then is it an error naming the rig, the field and the places tried.
    """
    assert rig.geometry is not None
    base = Path(rig.source).parent if rig.source else Path(".")
    path = base / rig.geometry.model
    if path.is_file():
        return path
    name = Path(rig.geometry.model).name
    places = [base, *(folder / "models" for folder in [base, *base.resolve().parents]),
              BUNDLED_MODELS]
    for folder in places:
        if (folder / name).is_file():
            return folder / name
    where = rig.source or rig.name
    raise FileFormatError(where, "geometry.model", f"model file {path} not found (nor "
                          f"{name} in a models folder above the rig or among the bundled models)")


def _select(geometry: ModelGeometry, refs: tuple[str, ...], where: str) -> np.ndarray:
    """Face mask of the nodes or ``component:N`` pieces named in a binding."""
    mask = np.zeros(len(geometry.faces), dtype=bool)
    for ref in refs:
        if ref.startswith("component:"):
            first, last = _component_range(ref, geometry, where)
            mask |= (geometry.face_component >= first) & (geometry.face_component <= last)
            continue
        hits = [i for i, p in enumerate(geometry.parts) if p.name == ref or ref in p.path]
        if not hits:
            names = ", ".join(p.name for p in geometry.parts[:12])
            raise FileFormatError(geometry.path, where,
                                  f"no node named {ref!r} (nodes: {names}); re-fit the model")
        mask |= np.isin(geometry.face_part, hits)
    return mask


def _component_range(ref: str, geometry: ModelGeometry, where: str) -> tuple[int, int]:
    """``component:N`` or ``component:A-B`` -> (first, last), checked against the model."""
    text = ref.split(":", 1)[1]
    try:
        first, _, last = text.partition("-")
        lo, hi = int(first), int(last or first)
    except ValueError:
        raise FileFormatError(geometry.path, where, f"bad part reference {ref!r}; expected "
                              "a node name, component:N or component:A-B") from None
    if not 0 <= lo <= hi < geometry.component_count:
        raise FileFormatError(geometry.path, where, f"{ref} does not exist (the model has "
                              f"{geometry.component_count} pieces); re-fit the model")
    return lo, hi


def _vertex_colors(geometry: ModelGeometry) -> np.ndarray:
    colors = []
    for part in geometry.parts:
        n = len(part.mesh.vertices)
        visual = part.mesh.visual
        try:
            if not isinstance(visual, trimesh.visual.ColorVisuals):
                visual = visual.to_color()  # textures and materials: their main colour
            c = np.asarray(visual.vertex_colors, dtype=np.uint8)
        except Exception:  # unusual visuals: fall back to a neutral grey
            c = np.empty((0, 4), np.uint8)
        colors.append(c if c.shape == (n, 4) else np.tile(GREY, (n, 1)))
    return np.concatenate(colors)


def _submesh(geometry: ModelGeometry, mask: np.ndarray, colors: np.ndarray,
             transform: np.ndarray) -> trimesh.Trimesh:
    faces = geometry.faces[mask]
    used, inverse = np.unique(faces, return_inverse=True)
    verts = trimesh.transform_points(geometry.vertices[used], transform)
    return trimesh.Trimesh(verts, inverse.reshape(-1, 3), vertex_colors=colors[used],
                           process=False)


def model_from_binding(rig: Rig, geometry: ModelGeometry, binding: RigGeometry, *,
                       fit_to_rig: bool = True) -> CarModel:
    """Cut a loaded model into body and wheels by a binding, in the rig's frames."""
    missing = [n for n in WHEEL_NAMES if n not in binding.wheels]
    if missing:
        raise FileFormatError(geometry.path, "geometry.wheels",
                              f"binding has no wheel {', '.join(missing)}; re-fit the model")
    to_vehicle = model_to_vehicle(binding.up, binding.forward, binding.scale, binding.origin)
    colors = _vertex_colors(geometry)
    wheel_masks = [_select(geometry, binding.wheels[n].parts, f"geometry.wheels.{n}.parts")
                   for n in WHEEL_NAMES]
    taken = np.logical_or.reduce(wheel_masks)
    if binding.body:
        body_mask = _select(geometry, binding.body, "geometry.body") & ~taken
    else:
        body_mask = ~taken
    stretch = np.ones(3)
    dims = rig.dimensions
    centers = np.array([binding.wheels[n].center for n in WHEEL_NAMES])
    if fit_to_rig:
        model_wb = centers[:2, 1].mean() - centers[2:, 1].mean()
        model_track = (centers[1, 0] - centers[0, 0] + centers[3, 0] - centers[2, 0]) / 2
        rear_r = binding.wheels["RL"].radius or dims.wheel_radius_rear
        stretch = np.array([
            (dims.track_front + dims.track_rear) / 2 / model_track,
            dims.wheelbase / model_wb,
            dims.wheel_radius_rear / rear_r,
        ])
    body_tf = np.diag([*stretch, 1.0]) @ to_vehicle
    body = _submesh(geometry, body_mask, colors, body_tf)
    wheels = []
    for i, name in enumerate(WHEEL_NAMES):
        w = binding.wheels[name]
        hub = np.eye(4)
        hub[:3, 3] = -np.asarray(w.center)
        tf = hub @ to_vehicle
        if fit_to_rig:
            radius = dims.wheel_radius_front if i < 2 else dims.wheel_radius_rear
            width = dims.wheel_width_front if i < 2 else dims.wheel_width_rear
            s_r = radius / w.radius if w.radius else 1.0
            s_w = width / w.width if w.width else s_r
            tf = np.diag([s_w, s_r, s_r, 1.0]) @ tf
        wheels.append(_submesh(geometry, wheel_masks[i], colors, tf))
    return CarModel(rig.name, body, wheels, source=geometry.path, geometry=binding)
