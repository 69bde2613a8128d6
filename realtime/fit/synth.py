"""The shipped test cars: five car models with known true dimensions.

:data:`SPECS` holds each car's truth and styling; :func:`realtime.carparts.build_parts`
meshes one. They feed the shipped test models (``scripts/make_car_models.py``), the fit
tests and the fit benchmark. Nothing at run time reads this module: the placeholder car
comes from :mod:`realtime.carparts`.
"""

from __future__ import annotations

from realtime.carparts import BUS, SEDAN, CarSpec

# --- the five shipped cars (true dimensions close to real vehicles of each kind) ---------

SPECS: dict[str, CarSpec] = {
    "city_car": CarSpec(
        "city_car", wheelbase=2.30, track_front=1.41, track_rear=1.40,
        wheel_radius_front=0.29, wheel_radius_rear=0.29, wheel_width_front=0.175,
        wheel_width_rear=0.175, front_overhang=0.70, rear_overhang=0.55, width=1.63,
        ground_clearance=0.14, belt=0.95,
        profile=((0.0, 0.80), (0.03, 0.98), (0.10, 1.45), (0.45, 1.50), (0.68, 1.30),
                 (0.78, 0.98), (0.97, 0.85), (1.0, 0.55)),
        paint=(0.25, 0.62, 0.72), spokes=4,
    ),
    "sedan": SEDAN,
    "muscle_car": CarSpec(
        "muscle_car", wheelbase=2.95, track_front=1.60, track_rear=1.62,
        wheel_radius_front=0.34, wheel_radius_rear=0.36, wheel_width_front=0.245,
        wheel_width_rear=0.275, front_overhang=1.05, rear_overhang=1.00, width=1.92,
        ground_clearance=0.12, belt=0.94,
        profile=((0.0, 0.75), (0.03, 0.98), (0.16, 1.00), (0.27, 1.36), (0.50, 1.39),
                 (0.60, 1.00), (0.97, 0.92), (1.0, 0.62)),
        paint=(0.85, 0.55, 0.08), spokes=6,
    ),
    "offroader": CarSpec(
        "offroader", wheelbase=2.69, track_front=1.61, track_rear=1.61,
        wheel_radius_front=0.41, wheel_radius_rear=0.41, wheel_width_front=0.285,
        wheel_width_rear=0.285, front_overhang=0.85, rear_overhang=0.95, width=1.96,
        ground_clearance=0.26, belt=1.30,
        profile=((0.0, 1.20), (0.02, 1.82), (0.62, 1.84), (0.72, 1.38), (0.97, 1.30),
                 (1.0, 1.00)),
        paint=(0.30, 0.42, 0.22), spokes=6, spare_wheel=True,
    ),
    "bus": BUS,
}
