"""Rig: a vehicle's dimensions, driving limits and secondary-motion settings.

The thesis's rig template (``.arg``) as a TOML file (``*.rig.toml``)::

    format = 1
    name = "sedan"
    [dimensions]   wheelbase, track_front, track_rear, wheel_radius_front, ... (m)
    [limits]       max_speed_kmh, max_steer_deg or turning_circle, max_steer_rate_deg,
                   max_accel, max_brake, ackermann
    [secondary]    pitch_limit_deg, roll_limit_deg, yaw_limit_deg, frequency, damping,
                   mode = "reference" | "timeline", reference_accel, reference_lateral_accel
    [geometry]     optional model binding, see :mod:`realtime.model.geometry`

Omitted dimensions take the template's defaults (a mid-size sedan); omitted limits mean
"no limit" (infinity), except the steering angle, which defaults to
``DEFAULT_MAX_STEER_DEG``. Internally everything is SI and radians.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import tomli_w

from realtime.model.atomic import write_atomic
from realtime.model.bounds import MAX_RIG_SIZE, MAX_SPEED_KMH
from realtime.model.conventions import KMH
from realtime.model.fields import FORMAT_VERSION, FieldReader, parse_document, read_text
from realtime.model.geometry import RigGeometry

SECONDARY_MODES = ("reference", "timeline")


@dataclass(frozen=True)
class Dimensions:
    """Measured sizes in metres. The vehicle origin is the rear-axle centre at wheel height."""

    wheelbase: float = 2.8
    track_front: float = 1.58
    track_rear: float = 1.58
    wheel_radius_front: float = 0.33
    wheel_radius_rear: float = 0.33
    wheel_width_front: float = 0.225
    wheel_width_rear: float = 0.225
    ride_height: float = 0.25
    suspension_travel: float = 0.12


# The one steering limit of a rig that sets neither max_steer_deg nor turning_circle, for
# the solver and the live car alike: a typical car's full lock. (A steering angle cannot
# be unlimited: at 90 degrees the bicycle turns on the spot, and a driver's full lock has
# to mean some angle.)
DEFAULT_MAX_STEER_DEG = 35.0


@dataclass(frozen=True)
class Limits:
    """Driving limits as written in the file; ``None`` means no limit."""

    max_speed_kmh: float | None = None
    max_steer_deg: float | None = None
    turning_circle: float | None = None
    max_steer_rate_deg: float | None = None
    max_accel: float | None = None
    max_brake: float | None = None
    ackermann: float = 1.0


@dataclass(frozen=True)
class Secondary:
    """Body pitch, roll and secondary yaw: limit angles and the spring that carries them.

    In ``reference`` mode an acceleration of ``reference_accel`` (longitudinal) or
    ``reference_lateral_accel`` maps to the limit angle, so each frame depends only on
    its own neighbourhood. ``timeline`` is the thesis's normalisation by the largest
    acceleration of the whole take.
    """

    pitch_limit_deg: float = 2.0
    roll_limit_deg: float = 3.0
    yaw_limit_deg: float = 1.0
    frequency: float = 1.5
    damping: float = 0.6
    mode: str = "reference"
    reference_accel: float = 6.0
    reference_lateral_accel: float = 7.0


@dataclass(frozen=True)
class Rig:
    name: str = "template"
    dimensions: Dimensions = field(default_factory=Dimensions)
    limits: Limits = field(default_factory=Limits)
    secondary: Secondary = field(default_factory=Secondary)
    geometry: RigGeometry | None = None
    source: str | None = field(default=None, compare=False)

    # Derived limits in SI units; infinity where the file sets no limit.

    @property
    def max_speed(self) -> float:
        v = self.limits.max_speed_kmh
        return math.inf if v is None else v * KMH

    @property
    def max_steer(self) -> float:
        """Largest bicycle steering angle (rad) at the rear-axle reference."""
        if self.limits.max_steer_deg is not None:
            return math.radians(self.limits.max_steer_deg)
        if self.limits.turning_circle is not None:
            return steer_from_turning_circle(self.dimensions, self.limits.turning_circle)
        return math.radians(DEFAULT_MAX_STEER_DEG)

    @property
    def max_steer_rate(self) -> float:
        r = self.limits.max_steer_rate_deg
        return math.inf if r is None else math.radians(r)

    @property
    def max_accel(self) -> float:
        return math.inf if self.limits.max_accel is None else self.limits.max_accel

    @property
    def max_brake(self) -> float:
        return math.inf if self.limits.max_brake is None else self.limits.max_brake

    @property
    def turning_circle(self) -> float:
        """Kerb-to-kerb turning-circle diameter (m) implied by the steering limit."""
        d = self.dimensions
        radius = d.wheelbase / math.tan(self.max_steer)
        outer_front = math.hypot(radius + d.track_front / 2, d.wheelbase)
        return 2 * outer_front + d.wheel_width_front

    def with_dimensions(self, **changes: float) -> Rig:
        return replace(self, dimensions=replace(self.dimensions, **changes))


def steer_from_turning_circle(dims: Dimensions, diameter: float) -> float:
    """Bicycle steering angle for a kerb-to-kerb turning circle.

    The kerb circle is drawn by the outer edge of the outer front tyre; its centre lies
    on the rear axle line (Darwin's criterion), so the rear-axle-centre radius follows
    from the outer front wheel's radius by Pythagoras.
    """
    outer_front = diameter / 2 - dims.wheel_width_front / 2
    if outer_front <= dims.wheelbase:
        raise ValueError(
            f"turning circle {diameter:g} m is impossible for wheelbase {dims.wheelbase:g} m"
        )
    radius = math.sqrt(outer_front**2 - dims.wheelbase**2) - dims.track_front / 2
    if radius <= 0:
        raise ValueError(f"turning circle {diameter:g} m is tighter than the track allows")
    return math.atan(dims.wheelbase / radius)


def _read_section(reader: FieldReader, cls: type, checks: dict[str, dict]) -> object:
    defaults = cls()
    values = {}
    for f in fields(cls):
        kw = checks.get(f.name, {})
        if f.type in ("str",) or isinstance(getattr(defaults, f.name), str):
            values[f.name] = reader.string(f.name, getattr(defaults, f.name), **kw)
        else:
            values[f.name] = reader.number(f.name, getattr(defaults, f.name), **kw)
    reader.reject_unknown({f.name for f in fields(cls)})
    return cls(**values)


def rig_from_dict(data: dict, path: str | Path = "<rig>") -> Rig:
    """Build a validated rig from parsed TOML; errors name ``path`` and the field."""
    top = FieldReader(path, data)
    top.format_version()
    top.reject_unknown({"format", "name", "dimensions", "limits", "secondary", "geometry"})
    size = {"positive": True, "high": MAX_RIG_SIZE}
    dims_reader = top.table("dimensions") or FieldReader(path, {}, "dimensions")
    dims = _read_section(
        dims_reader, Dimensions,
        {f.name: size for f in fields(Dimensions)}
        | {"ride_height": {"non_negative": True, "high": MAX_RIG_SIZE}},
    )
    lim_reader = top.table("limits") or FieldReader(path, {}, "limits")
    limits = _read_section(
        lim_reader, Limits,
        {
            "max_speed_kmh": {"positive": True, "high": MAX_SPEED_KMH},
            "max_steer_deg": {"positive": True, "high": 89.0, "low": 0.0},
            "turning_circle": {"positive": True, "high": 1e4},
            "max_steer_rate_deg": {"positive": True, "high": 1e5},
            "max_accel": {"positive": True, "high": 1e3},
            "max_brake": {"positive": True, "high": 1e3},
            "ackermann": {"low": 0.0, "high": 1.0},
        },
    )
    if limits.max_steer_deg is not None and limits.turning_circle is not None:
        raise lim_reader.fail("turning_circle", "give max_steer_deg or turning_circle, not both")
    if limits.turning_circle is not None:
        try:
            steer_from_turning_circle(dims, limits.turning_circle)
        except ValueError as exc:
            raise lim_reader.fail("turning_circle", str(exc)) from None
    sec_reader = top.table("secondary") or FieldReader(path, {}, "secondary")
    secondary = _read_section(
        sec_reader, Secondary,
        {
            "pitch_limit_deg": {"non_negative": True, "high": 45.0},
            "roll_limit_deg": {"non_negative": True, "high": 45.0},
            "yaw_limit_deg": {"non_negative": True, "high": 45.0},
            "frequency": {"positive": True, "high": 100.0},
            "damping": {"positive": True, "high": 10.0},
            "mode": {"choices": SECONDARY_MODES},
            "reference_accel": {"positive": True, "high": 1e3},
            "reference_lateral_accel": {"positive": True, "high": 1e3},
        },
    )
    geo_reader = top.table("geometry")
    geometry = RigGeometry.from_reader(geo_reader) if geo_reader is not None else None
    return Rig(
        name=top.string("name", Path(str(path)).name.split(".")[0] or "rig"),
        dimensions=dims,
        limits=limits,
        secondary=secondary,
        geometry=geometry,
        source=str(path),
    )


def rig_to_dict(rig: Rig) -> dict:
    data: dict = {"format": FORMAT_VERSION, "name": rig.name}
    for key in ("dimensions", "limits", "secondary"):
        section = {k: v for k, v in asdict(getattr(rig, key)).items() if v is not None}
        data[key] = section
    if rig.geometry is not None:
        data["geometry"] = rig.geometry.to_dict()
    return data


def load_rig(path: str | Path) -> Rig:
    path = Path(path)
    data = parse_document(path, read_text(path), "toml")
    return rig_from_dict(data, path)


def save_rig(rig: Rig, path: str | Path) -> None:
    write_atomic(path, tomli_w.dumps(rig_to_dict(rig)))
