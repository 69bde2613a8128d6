"""The geometry binding of a rig: which parts of a car model are the body and the wheels.

A rig drives any model; the binding says, for one model, which nodes (or connected
components of a merged mesh) move with the body and with each wheel, and where each
wheel's axle centre is, so that a wheel spins about its own axis.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from realtime.model.fields import FieldReader

WHEEL_NAMES = ("FL", "FR", "RL", "RR")


@dataclass(frozen=True)
class WheelBinding:
    """One wheel of a model: its parts and its axle centre in the model's rig frame (m)."""

    parts: tuple[str, ...]
    center: tuple[float, float, float]


@dataclass(frozen=True)
class RigGeometry:
    """A model file bound to a rig.

    ``model`` is relative to the rig file's folder. ``up``/``forward``/``scale`` say how
    the model's own axes and units map to the rig frame (+Y forward, +X right, +Z up,
    metres). ``body`` and the wheels name nodes, or ``component:N`` for the N-th
    connected piece of a merged mesh.
    """

    model: str
    body: tuple[str, ...] = ()
    wheels: dict[str, WheelBinding] = field(default_factory=dict)
    up: str = "+Z"
    forward: str = "+Y"
    scale: float = 1.0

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
                wheel.reject_unknown({"parts", "center"})
                wheels[name] = WheelBinding(
                    parts=tuple(_names(wheel, "parts")),
                    center=wheel.vector("center", 3, required=True),
                )
        axes = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")
        return RigGeometry(
            model=model,
            body=body,
            wheels=wheels,
            up=reader.string("up", "+Z", choices=axes),
            forward=reader.string("forward", "+Y", choices=axes),
            scale=reader.number("scale", 1.0, positive=True),
        )

    def to_dict(self) -> dict:
        data: dict = {"model": self.model, "up": self.up, "forward": self.forward,
                      "scale": self.scale, "body": list(self.body)}
        if self.wheels:
            data["wheels"] = {
                name: {"parts": list(w.parts), "center": list(w.center)}
                for name, w in self.wheels.items()
            }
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
