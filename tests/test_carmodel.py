"""Car models for drawing: placeholder, bound models, geometry swap, fitted rigs in the solver."""

from __future__ import annotations

import argparse
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import realtime
from realtime.carmodel import load_car_model, placeholder_car_model
from realtime.commands import fit as fit_command
from realtime.errors import FileFormatError, RealtimeError
from realtime.fit import fit_model
from realtime.fit.synth import SPECS
from realtime.model.geometry import WHEEL_NAMES
from realtime.model.rig import Rig, load_rig, save_rig
from realtime.model.take import DriverKey
from realtime.solver.rigarrays import RigArrays

MODELS = Path(__file__).resolve().parent.parent / "scenes" / "models"


def hub_extent(mesh) -> tuple[float, float, float]:
    """(max radius about +X, min x, max x) of a wheel mesh in its hub frame."""
    v = mesh.vertices
    return float(np.hypot(v[:, 1], v[:, 2]).max()), float(v[:, 0].min()), float(v[:, 0].max())


def check_wheels_in_hub_frames(model, rig: Rig) -> None:
    d = rig.dimensions
    for i, wheel in enumerate(model.wheels):
        radius = d.wheel_radius_front if i < 2 else d.wheel_radius_rear
        width = d.wheel_width_front if i < 2 else d.wheel_width_rear
        r, x0, x1 = hub_extent(wheel)
        assert r == pytest.approx(radius, rel=0.01)
        # Centred on its axle: the tyre spans +-width/2 about the hub origin.
        assert x1 - x0 == pytest.approx(width, rel=0.05)
        assert (x0 + x1) / 2 == pytest.approx(0.0, abs=0.02 * width)
        assert wheel.visual.vertex_colors.shape == (len(wheel.vertices), 4)


def test_placeholder_is_sized_from_the_rig():
    rig = Rig().with_dimensions(wheelbase=3.1, track_front=1.62, track_rear=1.6)
    model = placeholder_car_model(rig)
    check_wheels_in_hub_frames(model, rig)
    lo, hi = model.body.bounds
    assert lo[1] < 0 < rig.dimensions.wheelbase < hi[1]  # overhangs past both axles
    assert hi[0] - lo[0] > rig.dimensions.track_front  # wider than the track
    assert lo[2] > -rig.dimensions.wheel_radius_rear  # ground clearance: above the ground
    colors = np.unique(model.body.visual.vertex_colors[:, :3], axis=0)
    assert len(colors) >= 3  # paint, glass, lamps
    # Wheels show their spin: the mesh is not rotationally symmetric (spokes, tread).
    v = model.wheels[0].vertices
    turned = v @ np.array([[1, 0, 0], [0, 0.94, -0.34], [0, 0.34, 0.94]]).T
    assert not np.allclose(np.sort(turned[:, 1]), np.sort(v[:, 1]), atol=1e-3)


@pytest.mark.parametrize("name", list(SPECS))
def test_fitted_rig_round_trips_and_loads_its_model(tmp_path, name):
    shutil.copy(MODELS / f"{name}_merged.glb", tmp_path / "car.glb")
    args = argparse.Namespace(model=tmp_path / "car.glb", out=tmp_path / "rigs" / "car.rig.toml",
                              up=None, forward=None, units=None, name=name, template=None,
                              dry_run=False)
    (tmp_path / "rigs").mkdir()
    assert fit_command.run(args) == 0
    rig = load_rig(args.out)
    assert rig.geometry.model == "../car.glb"
    save_rig(rig, tmp_path / "again.rig.toml")
    again = load_rig(tmp_path / "again.rig.toml")
    assert again == rig
    model = load_car_model(rig)
    check_wheels_in_hub_frames(model, rig)
    # The model's own colours come through: paint on the body, dark tyres.
    spec = SPECS[name]
    paint = np.round(np.array(spec.paint) * 255)
    assert np.any(np.all(np.abs(model.body.visual.vertex_colors[:, :3] - paint) <= 1, axis=1))
    assert model.wheels[0].visual.vertex_colors[:, :3].min() < 40
    lo, hi = model.body.bounds
    assert hi[1] == pytest.approx(spec.wheelbase + spec.front_overhang, abs=0.04)  # lamps
    # The tail ends at the rear overhang (the off-roader's spare wheel hangs past it).
    assert -spec.rear_overhang - 0.4 < lo[1] < -spec.rear_overhang + 0.03


def test_fitted_rig_drives_and_wheels_spin_about_their_own_centres():
    result = fit_model(MODELS / "sedan.glb")
    rig = result.rig
    keys = [DriverKey(0.0, 0.0, 0.0, 0.0), DriverKey(4.0, -10.0, 25.0, 40.0)]
    motion = realtime.solve(rig, keys, fps=24.0)
    assert np.all(np.isfinite(motion.wheels)) and motion.distance > 20
    # The solver puts the hubs where the fit found the wheels.
    rest = RigArrays.from_rigs([rig]).wheel_rest[0]
    assert np.allclose(rest, [w.center for w in result.wheels], atol=1e-6)
    model = load_car_model(rig, MODELS / "sedan.glb")
    frames = np.linspace(0, motion.frame_count - 1, 6).astype(int)
    for i in range(4):
        pts = np.c_[model.wheels[i].vertices, np.ones(len(model.wheels[i].vertices))]
        local = []
        for f in frames:
            to_chassis = np.linalg.inv(motion.chassis[f]) @ motion.wheels[f, i]
            local.append((to_chassis @ pts.T).T[:, :3])
        local = np.array(local)
        centre = np.array([np.linalg.inv(motion.chassis[f]) @ motion.wheels[f, i] @ [0, 0, 0, 1]
                           for f in frames])[:, :3]
        # The hub stays put in the body frame (flat ground: no suspension travel) ...
        assert np.allclose(centre, rest[i], atol=1e-6)
        # ... every vertex keeps its distance from it while the wheel turns ...
        dist = np.linalg.norm(local - rest[i], axis=2)
        assert np.allclose(dist, dist[0], atol=1e-6)
        # ... and the wheel really does turn (spokes move), about its own centre.
        assert np.ptp(motion.wheel_spin[frames, i]) > 1.0
        assert np.abs(local - local[0]).max() > 0.05


def test_geometry_swap_any_rig_drives_any_model(tmp_path):
    bus = Rig(name="bus").with_dimensions(
        wheelbase=5.9, track_front=2.1, track_rear=1.85, wheel_radius_front=0.5,
        wheel_radius_rear=0.5, wheel_width_front=0.29, wheel_width_rear=0.29)
    model = load_car_model(bus, MODELS / "city_car_merged.glb")
    check_wheels_in_hub_frames(model, bus)  # wheels re-bound and sized to the bus rig
    lo, hi = model.body.bounds
    city = SPECS["city_car"]
    assert hi[1] - lo[1] == pytest.approx(city.length * 5.9 / city.wheelbase, rel=0.03)
    own = load_car_model(bus, MODELS / "city_car.glb", fit_to_rig=False)
    r, _, _ = hub_extent(own.wheels[0])
    assert r == pytest.approx(city.wheel_radius_front, rel=0.01)  # the model's own wheels


def test_broken_bindings_say_what_to_fix(tmp_path):
    shutil.copy(MODELS / "sedan.glb", tmp_path / "sedan.glb")
    rig = replace(fit_model(tmp_path / "sedan.glb").rig, source=str(tmp_path / "x.rig.toml"))
    wheels = dict(rig.geometry.wheels)
    wheels["FL"] = replace(wheels["FL"], parts=("no_such_node",))
    with pytest.raises(FileFormatError, match="no node named 'no_such_node'"):
        load_car_model(replace(rig, geometry=replace(rig.geometry, wheels=wheels)))
    wheels["FL"] = replace(wheels["FL"], parts=("component:999",))
    with pytest.raises(FileFormatError, match="component:999 does not exist"):
        load_car_model(replace(rig, geometry=replace(rig.geometry, wheels=wheels)))
    with pytest.raises(FileFormatError, match="geometry.model"):
        load_car_model(replace(rig, geometry=replace(rig.geometry, model="gone.glb")))
    assert load_car_model(replace(rig, geometry=None)).source is None  # placeholder


def test_rig_file_geometry_validation(tmp_path):
    path = tmp_path / "bad.rig.toml"
    path.write_text('format = 1\n[geometry]\nmodel = "car.glb"\nup = "+Y"\nforward = "-Y"\n')
    with pytest.raises(FileFormatError, match="geometry.forward: must be perpendicular"):
        load_rig(path)
    path.write_text('format = 1\n[geometry]\nmodel = "car.glb"\n[geometry.wheels.FL]\n'
                    'parts = []\ncenter = [0, 0, 0]\n')
    with pytest.raises(FileFormatError, match="geometry.wheels.FL.parts"):
        load_rig(path)


def test_fit_command_reports_and_rejects_bad_arguments(tmp_path, capsys):
    args = argparse.Namespace(model=MODELS / "bus_merged.glb", out=None, up=None,
                              forward=None, units=None, name=None, template=None, dry_run=True)
    assert fit_command.run(args) == 0
    out = capsys.readouterr().out
    assert "wheels found by geometry" in out and "confidence" in out
    for name in WHEEL_NAMES:
        assert f"  {name}: centre" in out
    args.out, args.dry_run = tmp_path / "bus.toml", False
    with pytest.raises(RealtimeError, match=r"\.rig\.toml"):
        fit_command.run(args)
    args.up, args.forward = "+Y", "-Y"
    with pytest.raises(RealtimeError, match="perpendicular"):
        fit_command.run(args)
