"""Auto-rig honesty: front and back told from the body's shape say how sure they are.

A pickup (cab forward, bed behind) as one merged mesh was once rigged back to front with
"forward 100%": the shape cue ("cabin behind the middle") fails for forward-cab vehicles.
"""

from __future__ import annotations

import dataclasses

import trimesh

from realtime.carparts import build_parts
from realtime.cli import main
from realtime.fit import fit_model
from realtime.fit.synth import SPECS

# Top heights along the body, rear (0) to front (1): bed, cab, bonnet.
PICKUP = ((0.0, 1.0), (0.02, 1.25), (0.48, 1.25), (0.50, 1.85), (0.72, 1.85), (0.78, 1.25),
          (0.97, 1.15), (1.0, 0.9))
VAN = ((0.0, 1.0), (0.02, 2.0), (0.72, 2.0), (0.85, 1.3), (0.97, 1.15), (1.0, 0.9))


def merged_model(tmp_path, name, profile):
    spec = dataclasses.replace(SPECS["offroader"], name=name, profile=profile,
                               spare_wheel=False)
    path = tmp_path / f"{name}.glb"
    trimesh.util.concatenate([p.mesh for p in build_parts(spec)]).export(path)
    return path


def test_forward_cab_vehicles_are_not_certain(tmp_path):
    for name, profile in (("pickup", PICKUP), ("van", VAN)):
        result = fit_model(merged_model(tmp_path, name, profile))
        assert result.confidence["forward"] < 0.6, name
        assert "--forward" in result.report()


def test_shape_cue_is_never_certain_but_names_are():
    assert fit_model("scenes/models/sedan_merged.glb").confidence["forward"] <= 0.75
    assert fit_model("scenes/models/sedan.glb").confidence["forward"] == 1.0


def test_low_confidence_says_which_flag_turns_it_round(tmp_path, capsys):
    path = merged_model(tmp_path, "pickup", PICKUP)
    assert main(["fit", str(path), "--dry-run"]) == 0
    out = capsys.readouterr().out
    forward = fit_model(path).geometry.forward
    other = ("-" if forward[0] == "+" else "+") + forward[1]
    assert f"--forward {other}" in out
    assert main(["fit", str(path), "--dry-run", "--forward", other]) == 0  # as README writes it
    assert f"forward {other}" in capsys.readouterr().out
