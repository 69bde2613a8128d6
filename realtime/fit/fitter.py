"""The auto-rig fit: from a loaded model to a rig, its geometry binding and a report.

Steps: find wheel pieces (named nodes first, else geometry), pair them into two axles,
read the model's axes from them (axle axis = right/left, axle separation = forward/back,
wheels at the bottom = down), tell front from back (names, else the body's shape: the
cabin sits behind the middle and the longer overhang is at the back), pick units that
make the car car-sized, then measure in the vehicle frame.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from realtime.errors import RealtimeError
from realtime.fit import axes as ax
from realtime.fit.loading import ModelGeometry, load_geometry
from realtime.fit.names import classify
from realtime.fit.wheels import Axle, WheelGroup, find_cylinders, group_wheels, pair_axles
from realtime.model.geometry import WHEEL_NAMES, RigGeometry, WheelBinding
from realtime.model.rig import Dimensions, Rig


@dataclass(frozen=True)
class FittedWheel:
    """One found wheel in the vehicle frame (metres)."""

    name: str
    center: tuple[float, float, float]
    radius: float
    width: float
    parts: tuple[str, ...]
    roundness: float


@dataclass
class FitResult:
    """What the fit found: the rig, its binding, per-wheel detail and how sure it is."""

    rig: Rig
    geometry: RigGeometry
    wheels: list[FittedWheel]
    confidence: dict[str, float]
    method: str  # "names" or "geometry"
    units: str
    notes: list[str] = field(default_factory=list)
    triangles: int = 0
    seconds: float = 0.0

    @property
    def overall(self) -> float:
        return min(self.confidence.values())

    def report(self) -> str:
        d = self.rig.dimensions
        g = self.geometry
        lines = [
            f"model {g.model}: {self.triangles} triangles, fitted in {self.seconds * 1e3:.0f} ms",
            f"  wheels found by {self.method}; axes up {g.up} forward {g.forward}; "
            f"units {self.units} (scale {g.scale:g})",
            f"  wheelbase {d.wheelbase:.3f} m, track front {d.track_front:.3f} m, "
            f"rear {d.track_rear:.3f} m, ride height {d.ride_height:.3f} m",
        ]
        for w in self.wheels:
            x, y, z = w.center
            lines.append(f"  {w.name}: centre ({x:+.3f}, {y:+.3f}, {z:+.3f}) radius "
                         f"{w.radius:.3f} width {w.width:.3f}  parts {', '.join(w.parts)}")
        conf = ", ".join(f"{k} {v:.0%}" for k, v in self.confidence.items())
        lines.append(f"  confidence: {conf} (overall {self.overall:.0%})")
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def fit_model(path: str | Path, *, up: str | None = None, forward: str | None = None,
              units: str | float | None = None, name: str | None = None,
              template: Rig | None = None) -> FitResult:
    """Load a model file (glTF/GLB, OBJ, PLY, STL, ...) and fit a rig to it."""
    start = time.perf_counter()
    geometry = load_geometry(path)
    result = fit_geometry(geometry, up=up, forward=forward, units=units, name=name,
                          template=template)
    result.seconds = time.perf_counter() - start
    return result


def fit_geometry(geometry: ModelGeometry, *, up: str | None = None,
                 forward: str | None = None, units: str | float | None = None,
                 name: str | None = None, template: Rig | None = None) -> FitResult:
    """Fit a rig to already loaded geometry (see :func:`fit_model`)."""
    start = time.perf_counter()
    notes: list[str] = []
    roles = [classify(p.path) for p in geometry.parts]
    named = [i for i, (is_wheel, _) in enumerate(roles) if is_wheel]
    pool = geometry.components_of_parts(named) if named else None
    cylinders = find_cylinders(geometry, pool)
    wheels = group_wheels(geometry, cylinders, pool)
    method = "names" if named else "geometry"
    if named and len(wheels) < 4:
        notes.append(f"nodes named as wheels held {len(wheels)} wheel(s); searched all geometry")
        cylinders = find_cylinders(geometry)
        wheels = group_wheels(geometry, cylinders)
        method = "geometry"
    _label_from_names(geometry, wheels, roles)
    axle_axis, axles, unpaired = pair_axles(wheels)
    if len(axles) < 2:
        raise RealtimeError(_not_enough(geometry, wheels, axles))
    if len(axles) > 2:
        notes.append(f"found {len(axles)} axles; the rig uses the front- and rear-most")
    if unpaired:
        notes.append(f"ignored {len(unpaired)} other round part(s) "
                     f"(spare wheel, lamps, ...): {_refs_of(geometry, unpaired)}")
    up_axis, fwd_axis, conf, axle_pair = _orient(geometry, axle_axis, axles, up, forward, notes)
    rot = ax.rotation(up_axis, fwd_axis)
    a_front, a_rear = axle_pair
    wb_model = abs(float((a_front.center - a_rear.center) @ ax.axis_vector(fwd_axis)))
    if units is None:
        unit, scale, conf["units"] = ax.guess_units(wb_model, a_rear.radius)
    else:
        scale = ax.parse_units(units) if isinstance(units, str) else float(units)
        unit = units if isinstance(units, str) else f"{scale:g} m"
        conf["units"] = 1.0
    fitted, origin = _measure(geometry, rot, scale, (a_front, a_rear))
    conf["wheels"] = float(min(w.roundness for w in fitted))
    body_z = _body_center_height(geometry, wheels, rot, scale, origin)
    dims = _dimensions(fitted, body_z, template or Rig())
    body_refs = _body_refs(geometry, [w for a in axles for w in a.wheels])
    binding = RigGeometry(
        model=geometry.path.name, body=body_refs,
        wheels={w.name: WheelBinding(w.parts, w.center, w.radius, w.width) for w in fitted},
        up=up_axis, forward=fwd_axis, scale=float(scale),
        origin=tuple(round(float(v), 6) + 0.0 for v in origin),
    )
    rig_name = name or geometry.path.name.split(".")[0]
    rig = replace(template or Rig(), name=rig_name, dimensions=dims, geometry=binding,
                  source=None)
    return FitResult(rig, binding, fitted, conf, method, unit, notes,
                     triangles=len(geometry.faces), seconds=time.perf_counter() - start)


def _label_from_names(geometry: ModelGeometry, wheels: list[WheelGroup], roles) -> None:
    for w in wheels:
        labels = [roles[int(geometry.component_part[c])][1] for c in sorted(w.components)]
        labels = [lab for lab in labels if lab]
        w.label = max(set(labels), key=labels.count) if labels else None


def _not_enough(geometry: ModelGeometry, wheels: list[WheelGroup], axles: list[Axle]) -> str:
    where = f"{geometry.path}: "
    if not wheels:
        return (where + "found no wheels: no node is named wheel/tire/rim and no separate "
                f"round piece looks like a tyre (the model has {geometry.component_count} "
                f"pieces in {len(geometry.parts)} nodes); separate the wheels from the body "
                "or name them wheel_FL, wheel_FR, wheel_RL, wheel_RR")
    desc = "; ".join(
        f"radius {w.radius:.3g} at ({', '.join(f'{v:.3g}' for v in w.center)})" for w in wheels)
    return (where + f"found {len(wheels)} wheel-like part(s) ({desc}) forming {len(axles)} "
            "left/right pair(s); need four wheels on two axles")


def _refs_of(geometry: ModelGeometry, wheels: list[WheelGroup]) -> str:
    return ", ".join(_component_refs(geometry, w.components)[0] for w in wheels)


def _orient(geometry: ModelGeometry, axle_axis: int, axles: list[Axle], up: str | None,
            forward: str | None, notes: list[str]):
    """Up and forward axis names, confidences and the (front, rear) axles used."""
    centers = np.array([a.center for a in axles])
    others = [i for i in range(3) if i != axle_axis]
    spread = np.ptp(centers[:, others], axis=0)
    f_idx = others[int(np.argmax(spread))]
    u_idx = others[int(np.argmin(spread))]
    conf: dict[str, float] = {}
    for given, what in ((up, "up"), (forward, "forward")):
        if given is not None and "XYZ".index(given[1]) == axle_axis:
            raise RealtimeError(f"--{what} {given}: the wheels' axles run along the model's "
                                f"{'XYZ'[axle_axis]} axis, so {what} must be another axis")
    if up is not None:
        u_idx = "XYZ".index(up[1])
        f_idx = 3 - u_idx - axle_axis
    if forward is not None:
        f_idx = "XYZ".index(forward[1])
        u_idx = 3 - f_idx - axle_axis
    ordered = sorted(axles, key=lambda a: a.center[f_idx])
    low_axle, high_axle = ordered[0], ordered[-1]
    lo, hi = geometry.extent
    wheel_u = float(np.mean([low_axle.center[u_idx], high_axle.center[u_idx]]))
    above, below = hi[u_idx] - wheel_u, wheel_u - lo[u_idx]
    if up is not None:
        up_name, conf["up"] = up, 1.0
    else:
        up_name = ax.axis_name(u_idx, 1.0 if above >= below else -1.0)
        conf["up"] = float(min(1.0, abs(above - below) / max(above + below, 1e-12) * 2))
    up_sign = 1.0 if up_name[0] == "+" else -1.0
    if forward is not None:
        fwd_name, conf["forward"] = forward, 1.0
    else:
        sign, conf["forward"], how = _forward_sign(geometry, axles, low_axle, high_axle,
                                                   f_idx, u_idx, up_sign)
        fwd_name = ax.axis_name(f_idx, sign)
        notes.append(f"front told from {how}")
    if fwd_name[0] == "+":
        return up_name, fwd_name, conf, (high_axle, low_axle)
    return up_name, fwd_name, conf, (low_axle, high_axle)


def _forward_sign(geometry, axles, low_axle, high_axle, f_idx, u_idx, up_sign):
    """+1 when the model faces +f: from wheel names, else from the body's shape."""
    votes = []
    for axle in (low_axle, high_axle):
        for w in axle.wheels:
            if w.label:
                votes.append(1.0 if (w.label[0] == "F") == (axle is high_axle) else -1.0)
    if votes and abs(sum(votes)) == len(votes):
        return float(np.sign(sum(votes))), 1.0, "wheel names"
    wheel_comps = {c for a in axles for w in a.wheels for c in w.components}
    keep = ~geometry.component_mask(wheel_comps)[geometry.vertex_component]
    pts = geometry.vertices[keep]
    if len(pts) == 0:
        return 1.0, 0.0, "nothing (no body found; give --forward)"
    f, u = pts[:, f_idx], pts[:, u_idx] * up_sign
    f0, f1 = float(f.min()), float(f.max())
    bins = 48
    idx = np.clip(((f - f0) / max(f1 - f0, 1e-12) * bins).astype(int), 0, bins - 1)
    top = np.full(bins, -np.inf)
    np.maximum.at(top, idx, u)
    valid = np.isfinite(top)
    t_lo, t_hi = top[valid].min(), top[valid].max()
    tall = valid & (top >= t_hi - 0.25 * (t_hi - t_lo))
    centres = (np.arange(bins) + 0.5) / bins * 2 - 1  # -1 .. 1 along f
    cabin = float(centres[tall].mean()) if tall.any() else 0.0
    oh_low = low_axle.center[f_idx] - f0
    oh_high = f1 - high_axle.center[f_idx]
    overhang = float((oh_high - oh_low) / max(oh_high + oh_low, 1e-12))
    # Cabin behind the middle and the longer overhang at the back both point away from +f.
    score = -(2.0 * cabin + overhang)
    sign = 1.0 if score >= 0 else -1.0
    conf, doubts = _shape_confidence(score, cabin, overhang, top, valid, tall, sign)
    doubt = f"; doubtful: {', '.join(doubts)}" if doubts else ""
    return sign, conf, (
        f"the body's shape (cabin {'behind' if cabin * sign <= 0 else 'ahead of'} the "
        f"middle, overhangs {oh_low:.3g}/{oh_high:.3g} model units{doubt}); the shape cannot "
        "tell a forward-cab vehicle (pickup, van, truck, bus) facing the other way: if the "
        f"front is the other end, give --forward {ax.axis_name(f_idx, -sign)}")


SHAPE_CONFIDENCE = 0.75  # the body's shape alone never says more than this


def _shape_confidence(score, cabin, overhang, top, valid, tall, sign) -> tuple[float, list[str]]:
    """How far the body-shape cue can be trusted, and why not more.

    The cue is "the cabin sits behind the middle, the longer overhang is at the back": true
    of most cars, false of forward-cab vehicles. So it is capped at SHAPE_CONFIDENCE and
    lowered below the fit's warning level when the signs of a forward-cab vehicle show: a
    roof reaching an end of the body (van, truck, bus), the low part at the chosen front
    standing higher than the one at the back (a pickup's bed taken for a bonnet), or the
    cabin and overhang cues disagreeing.
    """
    conf = min(SHAPE_CONFIDENCE, 0.3 + abs(score))
    doubts = []
    if cabin * overhang < 0 and abs(overhang) > 0.03 and abs(cabin) > 0.03:
        doubts.append("cabin and overhangs disagree")
    bins = len(top)
    ends = np.flatnonzero(tall)
    if ends.size and (ends[0] <= bins // 10 or ends[-1] >= bins - 1 - bins // 10):
        doubts.append("the roof reaches an end of the body")
    else:
        lo = top[valid].min()
        span = max(top[valid].max() - lo, 1e-12)
        below = valid & ~tall
        idx = np.arange(bins)
        behind = below & (idx < ends[0]) if ends.size else below
        ahead = below & (idx > ends[-1]) if ends.size else below
        if sign < 0:
            behind, ahead = ahead, behind
        if behind.any() and ahead.any():
            front_deck = (np.median(top[ahead]) - lo) / span
            rear_deck = (np.median(top[behind]) - lo) / span
            if front_deck > rear_deck + 0.02:
                doubts.append("the low part in front stands higher than the one behind")
    if doubts:
        conf = min(conf, 0.5)
    return float(conf), doubts


def _measure(geometry: ModelGeometry, rot: np.ndarray, scale: float,
             axle_pair: tuple[Axle, Axle]) -> tuple[list[FittedWheel], np.ndarray]:
    found = []
    for axle in axle_pair:
        for w in axle.wheels:
            found.append((w, rot @ w.center * scale))
    rear = [c for _, c in found[2:]]
    origin = (rear[0] + rear[1]) / 2
    wheels: list[FittedWheel | None] = [None] * 4
    for n, (w, c) in enumerate(found):
        front = n < 2
        partner = found[n ^ 1][1]
        left = c[0] < partner[0]
        name = ("F" if front else "R") + ("L" if left else "R")
        refs = _component_refs(geometry, w.components)
        # Micrometres are plenty; rounding keeps float32 noise out of rig files.
        wheels[WHEEL_NAMES.index(name)] = FittedWheel(
            name, tuple(round(float(v), 6) + 0.0 for v in c - origin),
            round(float(w.radius * scale), 6), round(float(w.width * scale), 6), refs,
            w.tyre.roundness)
    return wheels, origin  # type: ignore[return-value]


def _part_coverage(geometry: ModelGeometry, comps) -> tuple[np.ndarray, np.ndarray]:
    """Per part: how many of its faces lie in ``comps``, and how many faces it has."""
    inside = geometry.component_mask(comps)[geometry.face_component]
    n = len(geometry.parts)
    return (np.bincount(geometry.face_part[inside], minlength=n),
            np.bincount(geometry.face_part, minlength=n))


def _component_refs(geometry: ModelGeometry, components: set[int]) -> tuple[str, ...]:
    """Node names for nodes wholly in ``components``; ``component:A-B`` for the rest."""
    hit, total = _part_coverage(geometry, components)
    whole = np.flatnonzero((hit == total) & (total > 0))
    refs = [geometry.parts[i].name for i in whole]
    covered = set(geometry.components_of_parts(whole).tolist())
    rest = [int(c) for c in sorted(components) if c not in covered]
    runs: list[list[int]] = []
    for c in rest:
        if runs and c == runs[-1][-1] + 1:
            runs[-1].append(c)
        else:
            runs.append([c])
    refs += [f"component:{r[0]}" if len(r) == 1 else f"component:{r[0]}-{r[-1]}" for r in runs]
    return tuple(refs)


def _body_refs(geometry: ModelGeometry, wheels: list[WheelGroup]) -> tuple[str, ...]:
    hit, total = _part_coverage(geometry, {c for w in wheels for c in w.components})
    if np.any((hit > 0) & (hit < total)):
        return ()  # a merged mesh: the body is "everything that is not a wheel"
    return tuple(p.name for p, h, t in zip(geometry.parts, hit, total, strict=True)
                 if h == 0 and t > 0)


def _body_center_height(geometry: ModelGeometry, wheels: list[WheelGroup], rot: np.ndarray,
                        scale: float, origin: np.ndarray) -> float:
    comps = {c for w in wheels for c in w.components}
    keep = ~geometry.component_mask(comps)[geometry.vertex_component]
    if not keep.any():
        return 0.0
    z = geometry.vertices[keep] @ rot[2] * scale - origin[2]
    return float((z.min() + z.max()) / 2)


def _dimensions(w: list[FittedWheel], body_z: float, template: Rig) -> Dimensions:
    c = np.array([x.center for x in w])
    return replace(
        template.dimensions,
        wheelbase=float(c[:2, 1].mean() - c[2:, 1].mean()),
        track_front=float(c[1, 0] - c[0, 0]),
        track_rear=float(c[3, 0] - c[2, 0]),
        wheel_radius_front=float((w[0].radius + w[1].radius) / 2),
        wheel_radius_rear=float((w[2].radius + w[3].radius) / 2),
        wheel_width_front=float((w[0].width + w[1].width) / 2),
        wheel_width_rear=float((w[2].width + w[3].width) / 2),
        ride_height=max(0.0, body_z),
    )
