"""Auto-rig fit on the shipped models, on rotated/rescaled copies and on broken models."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from realtime.carparts import build_parts
from realtime.errors import FileFormatError, RealtimeError
from realtime.fit import fit_model
from realtime.fit.names import classify, wheel_position
from realtime.fit.synth import SPECS
from realtime.model.geometry import WHEEL_NAMES

MODELS = Path(__file__).resolve().parent.parent / "scenes" / "models"
VARIANTS = [(name, suffix) for name in SPECS for suffix in ("", "_merged")]


def check_dimensions(result, spec, width_tol=0.05) -> None:
    d = result.rig.dimensions
    for key in ("wheelbase", "track_front", "track_rear", "wheel_radius_front",
                "wheel_radius_rear"):
        assert getattr(d, key) == pytest.approx(getattr(spec, key), rel=0.01), key
    for key in ("wheel_width_front", "wheel_width_rear"):
        assert getattr(d, key) == pytest.approx(getattr(spec, key), rel=width_tol), key


def check_labels(result, spec) -> None:
    """Each fitted wheel sits where the true wheel of the same name sits."""
    truth = spec.wheel_centers()
    for i, wheel in enumerate(result.wheels):
        assert wheel.name == WHEEL_NAMES[i]
        assert np.allclose(wheel.center, truth[i], atol=0.01 * spec.wheelbase), wheel.name


@pytest.mark.parametrize(("name", "suffix"), VARIANTS)
def test_shipped_models_fit_their_true_dimensions(name, suffix):
    spec = SPECS[name]
    result = fit_model(MODELS / f"{name}{suffix}.glb")
    check_dimensions(result, spec)
    check_labels(result, spec)
    assert result.method == ("geometry" if suffix else "names")
    assert (result.geometry.up, result.geometry.forward, result.units) == ("+Y", "+Z", "m")
    # The binding covers every wheel piece and nothing of the body.
    assert all(w.parts for w in result.wheels)
    if not suffix:
        assert all(all(n.split("_")[0].lower() in ("rim", "tire") or "heel" in n
                       or "yre" in n or "rim" in n.lower() or "tire" in n.lower()
                       for n in w.parts) for w in result.wheels)
        assert not any("tire" in b or "rim" in b for b in result.geometry.body
                       if not b.startswith("spare"))


def _export(parts, transform, path: Path, merged: bool) -> Path:
    if merged:
        mesh = trimesh.util.concatenate([p.mesh for p in parts])
        mesh.apply_transform(transform)
        mesh.export(path)
        return path
    scene = trimesh.Scene()
    for p in parts:
        mesh = p.mesh.copy()
        mesh.apply_transform(transform)
        scene.add_geometry(mesh, node_name=p.name, geom_name=p.name)
    scene.export(path)
    return path


# Vehicle frame -> Y up, facing -X, centimetres: x (right) -> -Z, y (forward) -> -X, z -> +Y.
Y_UP_MINUS_X_CM = np.array([[0, -100, 0, 0], [0, 0, 100, 0], [-100, 0, 0, 0], [0, 0, 0, 1.0]])
# Vehicle frame -> Z up, facing +Y (the tool's own frame) in millimetres, moved off origin.
Z_UP_MM = np.array([[1000, 0, 0, 5000], [0, 1000, 0, -2000], [0, 0, 1000, 700], [0, 0, 0, 1.0]])


@pytest.mark.parametrize("name", ["city_car", "offroader", "bus"])
@pytest.mark.parametrize(("ext", "merged"), [("glb", False), ("glb", True), ("stl", True),
                                             ("ply", True), ("obj", False)])
def test_rotated_rescaled_model_fits_the_same_rig(tmp_path, name, ext, merged):
    spec = SPECS[name]
    parts = build_parts(spec)
    base = fit_model(MODELS / f"{name}_merged.glb")
    path = _export(parts, Y_UP_MINUS_X_CM, tmp_path / f"{name}.{ext}", merged)
    result = fit_model(path)
    assert (result.geometry.up, result.geometry.forward, result.units) == ("+Y", "-X", "cm")
    assert result.geometry.scale == pytest.approx(0.01)
    check_dimensions(result, spec)
    check_labels(result, spec)
    for key, value in vars(base.rig.dimensions).items():
        assert getattr(result.rig.dimensions, key) == pytest.approx(value, rel=0.01, abs=1e-6)


def test_millimetre_z_up_model_off_origin(tmp_path):
    spec = SPECS["muscle_car"]
    path = _export(build_parts(spec), Z_UP_MM, tmp_path / "muscle.glb", merged=True)
    result = fit_model(path)
    assert (result.geometry.up, result.geometry.forward, result.units) == ("+Z", "+Y", "mm")
    check_dimensions(result, spec)
    check_labels(result, spec)
    # The origin maps the model's rear-axle centre to the vehicle origin.
    assert np.allclose(result.geometry.origin, [5.0, -2.0, 0.7], atol=1e-3)


def test_given_axes_and_units_override_detection(tmp_path):
    spec = SPECS["sedan"]
    path = _export(build_parts(spec), Y_UP_MINUS_X_CM, tmp_path / "sedan.glb", merged=True)
    result = fit_model(path, up="+Y", forward="-X", units="cm")
    assert result.confidence["units"] == 1.0 and result.confidence["forward"] == 1.0
    check_dimensions(result, spec)
    # Telling it the car faces the other way swaps front and rear, consistently.
    flipped = fit_model(path, forward="+X", units="cm")
    assert flipped.rig.dimensions.wheelbase == pytest.approx(spec.wheelbase, rel=0.01)
    # Its front-left wheel is the original rear-right one: same pieces.
    assert flipped.wheels[0].parts == result.wheels[3].parts
    assert flipped.rig.dimensions.track_front == pytest.approx(spec.track_rear, rel=0.01)
    with pytest.raises(RealtimeError, match="axles run along"):
        fit_model(path, up="+Z")


def test_model_without_wheels_fails_saying_what_it_found(tmp_path):
    parts = [p for p in build_parts(SPECS["sedan"]) if p.role == "body"
             and not p.name.startswith("spare")]
    path = _export(parts, np.eye(4), tmp_path / "shell.glb", merged=True)
    with pytest.raises(RealtimeError, match="found no wheels") as info:
        fit_model(path)
    assert "shell.glb" in str(info.value) and "pieces" in str(info.value)


@pytest.mark.parametrize("merged", [False, True])
def test_three_wheels_fail_saying_what_was_found(tmp_path, merged):
    parts = [p for p in build_parts(SPECS["sedan"]) if p.role != "RR"]
    path = _export(parts, np.eye(4), tmp_path / "three.glb", merged=merged)
    with pytest.raises(RealtimeError) as info:
        fit_model(path)
    message = str(info.value)
    assert "found 3 wheel-like part(s)" in message
    assert "1 left/right pair" in message and "need four wheels on two axles" in message


def test_missing_and_broken_model_files(tmp_path):
    with pytest.raises(FileFormatError, match="model file not found"):
        fit_model(tmp_path / "nope.glb")
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"not a gltf at all")
    with pytest.raises(FileFormatError, match="bad.glb"):
        fit_model(bad)


def test_spare_wheel_and_round_lamps_are_ignored():
    result = fit_model(MODELS / "offroader_merged.glb")
    assert any("ignored 1 other round part" in n for n in result.notes)
    # Wheels are the four at the bottom corners, not the spare on the tailgate.
    assert max(abs(w.center[2]) for w in result.wheels) < 0.01


@pytest.mark.parametrize(("name", "position"), [
    ("wheel_FL", "FL"), ("Tire.RR.001", "RR"), ("WheelLF", "FL"), ("rim_front_left", "FL"),
    ("wheel_f_r", "FR"), ("wheel_r_l", "RL"), ("tyre-back-left", "RL"), ("WHEEL_RF", "FR"),
    ("Wheel_Rear_Right", "RR"), ("wheel_0", None),
])
def test_wheel_positions_from_names(name, position):
    assert wheel_position(name) == position
    assert classify((name,)) == (True, position)


@pytest.mark.parametrize("name", ["steering_wheel", "spare_tire", "wheelarch_FL", "radiator",
                                  "trim_strip", "brake_disc_FL", "body"])
def test_names_that_are_not_wheels(name):
    assert classify((name,))[0] is False


def test_position_from_a_parent_group_name():
    assert classify(("wheel_front_left", "tire_mesh")) == (True, "FL")
