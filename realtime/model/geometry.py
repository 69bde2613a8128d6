"""The geometry binding of a rig: which parts of a car model are the body and the wheels.

A rig drives any model; the binding says, for one model, which nodes (or connected
components of a merged mesh) move with the body and with each wheel, and where each
wheel's axle centre is, so that a wheel spins about its own axis.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from realtime.model.conventions import WHEEL_NAMES
from realtime.model.fields import FieldReader

AXES = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")


@dataclass(frozen=True)
class WheelBinding:
    """One wheel of a model: its parts, axle centre, radius and width in the rig frame (m).

    ``center`` is where the wheel spins about its own axle: in the vehicle frame (+Y
    forward, +X right, +Z up, metres, origin at the model's rear-axle centre). ``radius``
    and ``width`` are the measured tyre size (``None`` when unknown).
    """

    parts: tuple[str, ...]
    center: tuple[float, float, float]
    radius: float | None = None
    width: float | None = None


@dataclass(frozen=True)
class RigGeometry:
    """A model file bound to a rig.

    ``model`` is relative to the rig file's folder. ``up``/``forward``/``scale`` say how
    the model's own axes and units map to the rig frame (+Y forward, +X right, +Z up,
    metres). ``origin`` is the model's rear-axle centre at wheel-centre height in those
    converted coordinates: ``p_vehicle = R(up, forward) @ p_model * scale - origin``.
    ``body`` and the wheels name nodes, or ``component:N`` for the N-th connected piece of
    the model (pieces numbered in file order); an empty ``body`` means "everything that is
    not a wheel".
    """

    model: str
    body: tuple[str, ...] = ()
    wheels: dict[str, WheelBinding] = field(default_factory=dict)
    up: str = "+Z"
    forward: str = "+Y"
    scale: float = 1.0
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @staticmethod
    def from_reader(reader: FieldReader) -> RigGeometry:
        model = reader.string("model", required=True)
        body = tuple(_names(reader, "body"))
        wheels: dict[str, WheelBinding] = {}
        table = reader.table("wheels")
        if table is not None:
            table.reject_unknown(set(WHEEL_NAMES))
            for name in WHEEL_NAMES:
                wheel = table.table(name)
                if wheel is None:
                    continue
                wheel.reject_unknown({"parts", "center", "radius", "width"})
                parts = tuple(_names(wheel, "parts"))
                if not parts:
                    raise wheel.fail("parts", "expected at least one node or component:N")
                wheels[name] = WheelBinding(
                    parts=parts,
                    center=wheel.vector("center", 3, required=True),
                    radius=wheel.number("radius", positive=True),
                    width=wheel.number("width", positive=True),
                )
        reader.reject_unknown({"model", "body", "wheels", "up", "forward", "scale", "origin"})
        up = reader.string("up", "+Z", choices=AXES)
        forward = reader.string("forward", "+Y", choices=AXES)
        if up[1] == forward[1]:
            raise reader.fail("forward", f"must be perpendicular to up ({up}), got {forward}")
        return RigGeometry(
            model=model,
            body=body,
            wheels=wheels,
            up=up,
            forward=forward,
            scale=reader.number("scale", 1.0, positive=True),
            origin=reader.vector("origin", 3, (0.0, 0.0, 0.0)),
        )

    def to_dict(self) -> dict:
        data: dict = {"model": self.model, "up": self.up, "forward": self.forward,
                      "scale": self.scale, "origin": list(self.origin), "body": list(self.body)}
        if self.wheels:
            data["wheels"] = {}
            for name, w in self.wheels.items():
                entry: dict = {"parts": list(w.parts), "center": list(w.center)}
                if w.radius is not None:
                    entry["radius"] = w.radius
                if w.width is not None:
                    entry["width"] = w.width
                data["wheels"][name] = entry
        return data


def _names(reader: FieldReader, key: str) -> list[str]:
    if not reader.has(key):
        return []
    value = reader.data[key]
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
        raise reader.fail(key, "expected a node name or a list of node names")
    return value
