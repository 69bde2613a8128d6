"""Car meshes built from primitives: the placeholder car, and the parts of generated models.

A :class:`CarSpec` holds a car's true dimensions (wheelbase, tracks, wheel radii and
widths) and its styling (body profile, paint); :func:`build_parts` returns named parts in
the vehicle frame (metres, +Y forward, +X right, +Z up, origin at the rear-axle centre at
wheel-centre height), each a trimesh with per-face colours baked into unshared vertices.
:func:`spec_for_rig` sizes a clean car from a rig's dimensions: the placeholder that
:mod:`realtime.carmodel` draws when a rig has no model. The shipped test models
(:mod:`realtime.fit.synth`) are built from the same parts.

Parts per wheel: ``tire`` (a revolved tyre with tread blocks, so spin is visible), ``rim``
(barrel, hub and spokes). The body is a loft of convex cross-sections along the length:
wheel arches, bonnet, greenhouse with tumblehome, plus lights, mirrors and a steering wheel
inside the cabin (a tilted disc that a wheel detector must not take for a wheel).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import trimesh

from realtime.model.geometry import WHEEL_NAMES

PAINT_DEFAULT = (0.78, 0.12, 0.10)
GLASS = (0.16, 0.22, 0.28)
TYRE = (0.07, 0.07, 0.08)
RIM = (0.72, 0.74, 0.76)
TRIM = (0.12, 0.12, 0.13)
LAMP = (1.0, 0.96, 0.82)
TAIL = (0.75, 0.05, 0.05)


@dataclass(frozen=True)
class CarSpec:
    """True dimensions (m) and body styling of one generated car.

    ``profile`` is the body's top line as ``(fraction of length from the rear, height above
    the ground)`` points; ``belt`` is the height where the glass starts.
    """

    name: str
    wheelbase: float
    track_front: float
    track_rear: float
    wheel_radius_front: float
    wheel_radius_rear: float
    wheel_width_front: float
    wheel_width_rear: float
    front_overhang: float
    rear_overhang: float
    width: float
    ground_clearance: float
    belt: float
    profile: tuple[tuple[float, float], ...]
    paint: tuple[float, float, float] = PAINT_DEFAULT
    tumblehome: float = 0.35
    spokes: int = 5
    segments: int = 48
    body_stations: int = 48
    spare_wheel: bool = False

    @property
    def length(self) -> float:
        return self.front_overhang + self.wheelbase + self.rear_overhang

    def wheel_centers(self) -> np.ndarray:
        """(4, 3) true wheel centres in the vehicle frame, order FL FR RL RR."""
        dz = self.wheel_radius_front - self.wheel_radius_rear
        return np.array([
            [-self.track_front / 2, self.wheelbase, dz],
            [self.track_front / 2, self.wheelbase, dz],
            [-self.track_rear / 2, 0.0, 0.0],
            [self.track_rear / 2, 0.0, 0.0],
        ])

    def wheel_radius(self, index: int) -> float:
        return self.wheel_radius_front if index < 2 else self.wheel_radius_rear

    def wheel_width(self, index: int) -> float:
        return self.wheel_width_front if index < 2 else self.wheel_width_rear


@dataclass
class Part:
    """A named piece of a generated car: mesh in the vehicle frame and its role."""

    name: str
    mesh: trimesh.Trimesh
    role: str  # "body" or a wheel name FL/FR/RL/RR
    kind: str = "body"  # body, glass, tire, rim, lamp, trim, ...
    children: list[Part] = field(default_factory=list)



# --- the placeholder's two body shapes (also two of the shipped test cars) ------------

SEDAN = CarSpec(
    "sedan", wheelbase=2.85, track_front=1.59, track_rear=1.58,
    wheel_radius_front=0.33, wheel_radius_rear=0.33, wheel_width_front=0.225,
    wheel_width_rear=0.225, front_overhang=0.95, rear_overhang=1.05, width=1.84,
    ground_clearance=0.14, belt=0.98,
    profile=((0.0, 0.72), (0.03, 1.02), (0.22, 1.05), (0.33, 1.43), (0.58, 1.46),
             (0.70, 1.05), (0.97, 0.90), (1.0, 0.60)),
    paint=(0.20, 0.33, 0.62),
)

BUS = CarSpec(
    "bus", wheelbase=5.90, track_front=2.10, track_rear=1.85,
    wheel_radius_front=0.50, wheel_radius_rear=0.50, wheel_width_front=0.29,
    wheel_width_rear=0.29, front_overhang=2.70, rear_overhang=3.40, width=2.55,
    ground_clearance=0.30, belt=1.25,
    profile=((0.0, 2.95), (0.015, 3.05), (0.96, 3.05), (0.99, 2.80), (1.0, 2.40)),
    paint=(0.92, 0.74, 0.12), tumblehome=0.04, spokes=8, body_stations=64,
)


def spec_for_rig(dims, name: str = "placeholder", paint=(0.70, 0.72, 0.75)) -> CarSpec:
    """A clean sedan-like body sized from a rig's dimensions (used by the placeholder)."""
    r = max(dims.wheel_radius_front, dims.wheel_radius_rear)
    track = max(dims.track_front, dims.track_rear)
    width = track + max(dims.wheel_width_front, dims.wheel_width_rear) + 0.08
    big = r > 0.45 or dims.wheelbase > 4.5
    base = BUS if big else SEDAN
    scale_h = r / base.wheel_radius_front
    profile = tuple((f, h * scale_h) for f, h in base.profile)
    return replace(
        base, name=name, wheelbase=dims.wheelbase, track_front=dims.track_front,
        track_rear=dims.track_rear, wheel_radius_front=dims.wheel_radius_front,
        wheel_radius_rear=dims.wheel_radius_rear, wheel_width_front=dims.wheel_width_front,
        wheel_width_rear=dims.wheel_width_rear, front_overhang=max(0.55, 2.4 * r),
        rear_overhang=max(0.5, 2.6 * r) if not big else 1.15 * base.rear_overhang * scale_h,
        width=width, ground_clearance=base.ground_clearance * scale_h,
        belt=base.belt * scale_h, profile=profile, paint=paint, spare_wheel=False,
    )


# --- meshing helpers ------------------------------------------------------------------------


def _colored(vertices: np.ndarray, faces: np.ndarray, colors: np.ndarray) -> trimesh.Trimesh:
    """A mesh with one colour per face, vertices unshared so colours stay crisp."""
    tri = vertices[faces].reshape(-1, 3)
    new_faces = np.arange(len(tri)).reshape(-1, 3)
    rgba = np.ones((len(faces), 4))
    rgba[:, :3] = colors
    vcol = np.repeat((rgba * 255).round().astype(np.uint8), 3, axis=0)
    return trimesh.Trimesh(tri, new_faces, vertex_colors=vcol, process=False)


def _grid_faces(rows: int, cols: int, wrap_cols: bool) -> np.ndarray:
    """Quads (as two triangles) between consecutive rows of a (rows, cols) vertex grid."""
    i, j = np.meshgrid(np.arange(rows - 1), np.arange(cols if wrap_cols else cols - 1),
                       indexing="ij")
    a = i * cols + j
    b = i * cols + (j + 1) % cols
    c = (i + 1) * cols + (j + 1) % cols
    d = (i + 1) * cols + j
    return np.concatenate([np.stack([a, b, c], -1), np.stack([a, c, d], -1)], -1).reshape(-1, 3)


def revolve(profile: np.ndarray, segments: int, radial_scale=None) -> tuple[np.ndarray, np.ndarray]:
    """Revolve a closed profile of (axial x, radius) points about +X.

    ``radial_scale(segment_index) -> (P,) factors`` modulates radii per angular segment.
    Returns vertices (segments * P, 3) and faces.
    """
    angles = np.arange(segments) * (2 * math.pi / segments)
    x = np.broadcast_to(profile[:, 0], (segments, len(profile)))
    rad = np.broadcast_to(profile[:, 1], (segments, len(profile))).copy()
    if radial_scale is not None:
        rad *= np.stack([radial_scale(k) for k in range(segments)])
    verts = np.stack([x, rad * np.cos(angles)[:, None], rad * np.sin(angles)[:, None]], -1)
    # Rows are angular segments (wrapping), columns profile points (closed loop).
    faces = _grid_faces(segments + 1, len(profile), wrap_cols=True)
    faces = np.where(faces >= segments * len(profile), faces - segments * len(profile), faces)
    return verts.reshape(-1, 3), faces


def _box(center, size, color) -> trimesh.Trimesh:
    box = trimesh.creation.box(extents=size)
    box.apply_translation(center)
    return _colored(box.vertices, box.faces, np.tile(color, (len(box.faces), 1)))


def _disc(radius: float, depth: float, segments: int, color, transform) -> trimesh.Trimesh:
    cyl = trimesh.creation.cylinder(radius=radius, height=depth, sections=segments)
    cyl.apply_transform(transform)
    return _colored(cyl.vertices, cyl.faces, np.tile(color, (len(cyl.faces), 1)))


# --- wheels ---------------------------------------------------------------------------------


def tire_mesh(radius: float, width: float, side: float, segments: int = 48) -> trimesh.Trimesh:
    """Tyre in its hub frame (axle +X): outer radius ``radius`` exactly, width ``width``.

    Tread blocks alternate with shallow grooves so a spinning wheel reads as spinning.
    ``side`` is -1 for a left wheel (outer face towards -X), +1 for a right wheel.
    """
    h = width / 2
    rim_r = radius * 0.64
    prof = np.array([
        (-h, rim_r), (-h, radius * 0.93), (-h * 0.9, radius * 0.985), (-h * 0.72, radius),
        (h * 0.72, radius), (h * 0.9, radius * 0.985), (h, radius * 0.93), (h, rim_r),
        (h * 0.9, rim_r * 0.985), (-h * 0.9, rim_r * 0.985),
    ])
    prof[:, 0] *= side
    tread = np.array([False, False, False, True, True, False, False, False, False, False])
    if side < 0:  # mirrored profile: reverse it so the faces keep pointing outwards
        prof, tread = prof[::-1], tread[::-1]

    def groove(k: int) -> np.ndarray:
        return np.where(tread & (k % 2 == 1), 0.972, 1.0)

    verts, faces = revolve(prof, segments, groove)
    colors = np.tile(TYRE, (len(faces), 1))
    # Light sidewall lettering band on the outer face makes spin visible from the side.
    ring = np.arange(len(faces)) // 2 % len(prof)
    seg = np.arange(len(faces)) // (2 * len(prof))
    colors[(ring == (1 if side > 0 else len(prof) - 2)) & (seg % 8 == 0)] = (0.55, 0.55, 0.55)
    return _colored(verts, faces, colors)


def rim_mesh(radius: float, width: float, side: float, spokes: int = 5,
             segments: int = 48) -> trimesh.Trimesh:
    """Rim with barrel, hub and ``spokes`` spokes on the outer face, in its hub frame."""
    h = width / 2
    rim_r = radius * 0.64 * 0.985
    face_x = side * h * 0.55
    prof = np.array([(-h * 0.9, rim_r), (h * 0.9, rim_r), (h * 0.9, rim_r * 0.93),
                     (-h * 0.9, rim_r * 0.93)])
    verts, faces = revolve(prof, segments)
    parts = [_colored(verts, faces, np.tile(RIM, (len(faces), 1)))]
    axle = trimesh.transformations.rotation_matrix(math.pi / 2, [0, 1, 0])
    hub = axle.copy()
    hub[0, 3] = face_x
    parts.append(_disc(rim_r * 0.28, h * 0.5, 24, RIM, hub))
    cap = axle.copy()
    cap[0, 3] = face_x + side * h * 0.27
    parts.append(_disc(rim_r * 0.12, h * 0.06, 16, TRIM, cap))
    for k in range(spokes):
        a = 2 * math.pi * k / spokes
        length = rim_r * 0.72
        spoke = trimesh.creation.box(extents=(h * 0.25, length, rim_r * 0.16))
        mid = rim_r * 0.24 + length / 2 - rim_r * 0.02
        spoke.apply_translation((face_x, mid, 0.0))
        spoke.apply_transform(trimesh.transformations.rotation_matrix(a, [1, 0, 0]))
        parts.append(_colored(spoke.vertices, spoke.faces, np.tile(RIM, (len(spoke.faces), 1))))
    return trimesh.util.concatenate(parts)


# --- body -----------------------------------------------------------------------------------


def _top_height(spec: CarSpec, frac: np.ndarray) -> np.ndarray:
    pts = np.array(spec.profile)
    return np.interp(frac, pts[:, 0], pts[:, 1])


def body_mesh(spec: CarSpec) -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    """Body shell and glass as a loft of convex sections; returns (paint, glass) meshes."""
    rr = spec.wheel_radius_rear
    ys = np.linspace(-spec.rear_overhang, spec.wheelbase + spec.front_overhang,
                     spec.body_stations)
    frac = (ys + spec.rear_overhang) / spec.length
    top = _top_height(spec, frac) - rr
    bottom = np.full_like(ys, spec.ground_clearance - rr)
    for yc, r in ((0.0, spec.wheel_radius_rear), (spec.wheelbase, spec.wheel_radius_front)):
        zc = r - rr
        arch = 1.14 * r
        inside = np.abs(ys - yc) < arch
        bottom[inside] = np.maximum(bottom[inside], zc + np.sqrt(arch**2 - (ys[inside] - yc) ** 2))
    # Keep every section convex with some body above the arches.
    top = np.maximum(top, bottom + 0.12)
    belt = np.minimum(spec.belt - rr, top - 0.03)
    w = spec.width / 2
    c = min(0.08, 0.3 * (belt.min() - bottom.max() + 0.3))
    c = max(c, 0.02)
    inset = np.minimum(spec.tumblehome * (top - belt) + 0.04, 0.45 * w)
    # Section points (x, z) per station, counter-clockwise seen from the front.
    one = np.ones_like(ys)
    xs = np.stack([-w * one, (-w + c) * one, (w - c) * one, w * one, w * one, w - inset,
                   -(w - inset), -w * one], -1)
    zs = np.stack([bottom + c, bottom, bottom, bottom + c, belt, top, top, belt], -1)
    ys_grid = np.broadcast_to(ys[:, None], xs.shape)
    verts = np.stack([xs, ys_grid, zs], -1).reshape(-1, 3)
    faces = _grid_faces(len(ys), 8, wrap_cols=True)
    edge = np.tile(np.repeat(np.arange(8), 2), len(ys) - 1)[: len(faces)]
    station = np.repeat(np.arange(len(ys) - 1), 16)
    greenhouse = (top - belt)[station] > 0.12
    slope = np.abs(np.diff(top) / np.diff(ys))[station]
    glass = greenhouse & ((edge == 4) | (edge == 6) | ((edge == 5) & (slope > 0.9)))
    # Caps at both ends (fan over the convex section).
    n = 8
    cap_r = np.stack([np.zeros(n - 2, int), np.arange(2, n), np.arange(1, n - 1)], -1)
    last = (len(ys) - 1) * n
    cap_f = np.stack([last + np.zeros(n - 2, int), last + np.arange(1, n - 1),
                      last + np.arange(2, n)], -1)
    faces = np.concatenate([faces, cap_r, cap_f])
    glass = np.concatenate([glass, np.zeros(2 * (n - 2), bool)])
    shell = trimesh.Trimesh(verts, faces, process=False)
    if shell.volume < 0:
        faces = faces[:, ::-1]
    colors = np.where(glass[:, None], np.array(GLASS), np.array(spec.paint))
    keep = ~glass
    return (_colored(verts, faces[keep], colors[keep]),
            _colored(verts, faces[~keep], colors[~keep]))


def _details(spec: CarSpec) -> list[Part]:
    """Lamps, mirrors and a steering wheel: extra parts a wheel finder must ignore."""
    rr = spec.wheel_radius_rear
    front = spec.wheelbase + spec.front_overhang
    nose = _top_height(spec, np.array([0.985]))[0] - rr
    tail = _top_height(spec, np.array([0.015]))[0] - rr
    lamp_z = min(nose - 0.08, spec.belt - rr - 0.15)
    facing_y = trimesh.transformations.rotation_matrix(math.pi / 2, [1, 0, 0])
    parts: list[Part] = []
    for sx, tag in ((-1, "L"), (1, "R")):
        t = facing_y.copy()
        t[:3, 3] = (sx * (spec.width / 2 - 0.22), front + 0.005, lamp_z)
        parts.append(Part(f"headlight_{tag}", _disc(0.085, 0.05, 20, LAMP, t), "body", "lamp"))
        parts.append(Part(f"taillight_{tag}", _box(
            (sx * (spec.width / 2 - 0.18), -spec.rear_overhang - 0.01,
             min(tail - 0.1, spec.belt - rr - 0.1)), (0.22, 0.04, 0.10), TAIL), "body", "lamp"))
        mirror_y = spec.wheelbase * 0.72 if spec.wheelbase < 4 else front - 0.25
        parts.append(Part(f"mirror_{tag}", _box(
            (sx * (spec.width / 2 + 0.08), mirror_y, spec.belt - rr + 0.08),
            (0.16, 0.08, 0.11), spec.paint), "body", "trim"))
    # Steering wheel: a disc tilted 60 degrees from vertical inside the cabin.
    t = trimesh.transformations.rotation_matrix(math.radians(-60), [1, 0, 0]) @ facing_y
    cabin_front = spec.wheelbase * 0.62 if spec.wheelbase < 4 else front - 0.9
    t[:3, 3] = (-spec.width * 0.2, cabin_front, spec.belt - rr - 0.05)
    parts.append(Part("steering_wheel", _disc(0.19, 0.035, 24, TRIM, t), "body", "trim"))
    exhaust = trimesh.transformations.rotation_matrix(math.pi / 2, [1, 0, 0])
    exhaust[:3, 3] = (spec.width * 0.3, -spec.rear_overhang + 0.12,
                      spec.ground_clearance - rr + 0.06)
    parts.append(Part("exhaust", _disc(0.04, 0.3, 16, TRIM, exhaust), "body", "trim"))
    if spec.spare_wheel:
        r, wd = spec.wheel_radius_rear, spec.wheel_width_rear
        t = trimesh.transformations.rotation_matrix(math.pi / 2, [0, 0, 1])
        t[:3, 3] = (0.0, -spec.rear_overhang - wd / 2 - 0.02, tail * 0.5 + (1.0 - rr) * 0.2)
        for mesh, kind in ((tire_mesh(r, wd, 1.0, spec.segments), "tire"),
                           (rim_mesh(r, wd, 1.0, spec.spokes, spec.segments), "rim")):
            mesh.apply_transform(t)
            parts.append(Part(f"spare_{kind}", mesh, "body", kind))
    return parts


def wheel_parts(spec: CarSpec, index: int, in_hub_frame: bool = False) -> list[Part]:
    """Tyre and rim of wheel ``index`` (FL FR RL RR), in the vehicle or the hub frame."""
    name = WHEEL_NAMES[index]
    side = -1.0 if name.endswith("L") else 1.0
    r, w = spec.wheel_radius(index), spec.wheel_width(index)
    tire = tire_mesh(r, w, side, spec.segments)
    rim = rim_mesh(r, w, side, spec.spokes, spec.segments)
    if not in_hub_frame:
        for mesh in (tire, rim):
            mesh.apply_translation(spec.wheel_centers()[index])
    return [Part(f"tire_{name}", tire, name, "tire"), Part(f"rim_{name}", rim, name, "rim")]


def build_parts(spec: CarSpec) -> list[Part]:
    """Every part of the car in the vehicle frame: body pieces, then four wheels' parts."""
    paint, glass = body_mesh(spec)
    parts = [Part("body", paint, "body", "body"), Part("glass", glass, "body", "glass")]
    parts += _details(spec)
    for i in range(4):
        parts += wheel_parts(spec, i)
    return parts
