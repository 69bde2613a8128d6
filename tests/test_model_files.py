"""Rig, take and scene files: exact round trips and one clear message for each bad input."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from realtime.errors import FileFormatError
from realtime.model.rig import Limits, Rig, load_rig, save_rig, steer_from_turning_circle
from realtime.model.scene import load_scene
from realtime.model.take import DriverKey, Take, Track, load_take, save_take

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ROOT / "scenes" / "default"


def test_rig_round_trip_is_exact(tmp_path: Path) -> None:
    for path in sorted((DEFAULT / "rigs").glob("*.rig.toml")):
        rig = load_rig(path)
        out = tmp_path / path.name
        save_rig(rig, out)
        again = load_rig(out)
        assert again == rig
        save_rig(again, tmp_path / "second.rig.toml")
        assert (tmp_path / "second.rig.toml").read_text() == out.read_text()


def test_take_round_trip_is_exact(tmp_path: Path) -> None:
    take = load_take(DEFAULT / "demo.take.json")
    out = tmp_path / "copy.take.json"
    save_take(take, out)
    again = load_take(out)
    assert again.tracks == take.tracks and again.fps == take.fps
    save_take(again, tmp_path / "second.take.json")
    assert (tmp_path / "second.take.json").read_text() == out.read_text()


def test_save_is_atomic_and_leaves_no_temporary_files(tmp_path: Path) -> None:
    path = tmp_path / "a.rig.toml"
    save_rig(Rig(name="a"), path)
    save_rig(Rig(name="b"), path)
    assert load_rig(path).name == "b"
    assert [p.name for p in tmp_path.iterdir()] == ["a.rig.toml"]
    with pytest.raises(FileFormatError, match="does not exist"):
        save_rig(Rig(), tmp_path / "missing" / "x.rig.toml")


def test_turning_circle_converts_through_the_outer_front_wheel() -> None:
    rig = Rig(limits=Limits(turning_circle=11.0))
    assert math.isclose(rig.turning_circle, 11.0, rel_tol=1e-12)
    d = rig.dimensions
    radius = d.wheelbase / math.tan(rig.max_steer)
    outer = math.hypot(radius + d.track_front / 2, d.wheelbase) + d.wheel_width_front / 2
    assert math.isclose(2 * outer, 11.0, rel_tol=1e-12)
    with pytest.raises(ValueError, match="impossible"):
        steer_from_turning_circle(d, 2 * d.wheelbase)


RIG_TEXT = """format = 1
name = "t"
[dimensions]
wheelbase = 2.7
[limits]
max_speed_kmh = 120
"""


@pytest.mark.parametrize(
    ("old", "new", "field", "problem"),
    [
        ("format = 1", "format = 7", "format", "unknown format 7"),
        ("format = 1\n", "", "format", "missing field"),
        ("wheelbase = 2.7", 'wheelbase = "long"', "dimensions.wheelbase", "expected a number"),
        ("wheelbase = 2.7", "wheelbase = -2.7", "dimensions.wheelbase", "greater than zero"),
        ("wheelbase = 2.7", "wheelbase = 0", "dimensions.wheelbase", "greater than zero"),
        ("wheelbase = 2.7", "wheelbase = nan", "dimensions.wheelbase", "finite"),
        ("max_speed_kmh = 120", "max_speed_kmh = inf", "limits.max_speed_kmh", "finite"),
        ("max_speed_kmh = 120", "max_sped_kmh = 120", "limits.max_sped_kmh", "unknown field"),
        ("max_speed_kmh = 120", "turning_circle = 3.0", "limits.turning_circle", "impossible"),
    ],
)
def test_bad_rig_names_file_field_and_problem(tmp_path: Path, old: str, new: str, field: str,
                                               problem: str) -> None:
    path = tmp_path / "bad.rig.toml"
    path.write_text(RIG_TEXT.replace(old, new))
    with pytest.raises(FileFormatError) as err:
        load_rig(path)
    message = str(err.value)
    assert message.startswith(str(path)) and field in message and problem in message


def _take_dict() -> dict:
    return {
        "format": 1, "fps": 24,
        "tracks": [{"name": "a", "rig": "a.rig.toml", "keys": [
            {"t": 0, "x": 0, "y": 0, "heading_deg": 0},
            {"t": 2, "x": 0, "y": 20, "heading_deg": 0},
        ]}],
    }


@pytest.mark.parametrize(
    ("edit", "field", "problem"),
    [
        (lambda d: d.update(format=2), "format", "unknown format"),
        (lambda d: d["tracks"][0]["keys"][1].update(t=0), "tracks[0].keys[1].t", "duplicate"),
        (lambda d: d["tracks"][0]["keys"][1].update(t=-1), "tracks[0].keys[1].t", "negative"),
        (lambda d: d["tracks"][0]["keys"].reverse(), "tracks[0].keys[1].t", "unsorted"),
        (lambda d: d["tracks"][0]["keys"][0].pop("x"), "tracks[0].keys[0].x", "missing field"),
        (lambda d: d["tracks"][0]["keys"][0].update(y="up"), "tracks[0].keys[0].y",
         "expected a number"),
        (lambda d: d["tracks"][0]["keys"][0].update(x=float("nan")), "tracks[0].keys[0].x",
         "finite"),
        (lambda d: d["tracks"][0]["keys"][0].update(tan_out=0), "tracks[0].keys[0].tan_out",
         "greater than zero"),
        (lambda d: d["tracks"][0].update(keys=[]), "tracks[0].keys", "non-empty"),
        (lambda d: d["tracks"][0].pop("rig"), "tracks[0].rig", "missing field"),
    ],
)
def test_bad_take_names_file_field_and_problem(tmp_path: Path, edit, field: str,
                                                problem: str) -> None:
    data = _take_dict()
    edit(data)
    path = tmp_path / "bad.take.json"
    path.write_text(json.dumps(data))
    with pytest.raises(FileFormatError) as err:
        load_take(path)
    message = str(err.value)
    assert message.startswith(str(path)) and field in message and problem in message


def test_take_edits_keep_keys_sorted_and_valid() -> None:
    track = Track("a", "a.rig.toml", (DriverKey(0, 0, 0), DriverKey(2, 0, 20)))
    track = track.insert_key(DriverKey(1, 0, 10))
    assert [k.t for k in track.keys] == [0, 1, 2]
    moved = track.edit_key(1, x=3.0, heading_deg=10.0)
    assert moved.keys[1].x == 3.0 and track.keys[1].x == 0  # edits never mutate
    with pytest.raises(FileFormatError, match="duplicate"):
        track.edit_key(1, t=2)
    assert len(track.delete_key(0).keys) == 2
    take = Take(24.0, (track,))
    assert take.with_track(moved).track("a").keys[1].x == 3.0


def _scene_copy(tmp_path: Path) -> Path:
    folder = tmp_path / "scene"
    shutil.copytree(DEFAULT, folder)
    return folder


def test_default_scene_loads_with_rigs_and_keys() -> None:
    scene = load_scene(DEFAULT)
    assert len(scene.tracks) >= 3
    wheelbases = sorted(t.rig.dimensions.wheelbase for t in scene.tracks)
    assert wheelbases[0] < 2.5 and wheelbases[-1] > 5.0  # city car to bus
    assert all(t.keys for t in scene.tracks)


@pytest.mark.parametrize(
    ("old", "new", "field", "problem"),
    [
        ('take = "demo.take.json"', 'take = "nope.take.json"', "take", "not found"),
        ('format = 1', 'format = "one"', "format", "unknown format"),
        ('take = "demo.take.json"', 'take = 5', "take", "expected a non-empty string"),
        ('name = "default"', 'name = "default"\nwheather = 1', "wheather", "unknown field"),
    ],
)
def test_bad_scene_names_file_field_and_problem(tmp_path: Path, old: str, new: str, field: str,
                                                 problem: str) -> None:
    folder = _scene_copy(tmp_path)
    toml = folder / "scene.toml"
    text = toml.read_text()
    assert old in text
    toml.write_text(text.replace(old, new))
    with pytest.raises(FileFormatError) as err:
        load_scene(folder)
    message = str(err.value)
    assert message.startswith(str(toml)) and field in message and problem in message


def test_scene_with_missing_rig_names_the_take_field(tmp_path: Path) -> None:
    folder = _scene_copy(tmp_path)
    (folder / "rigs" / "bus.rig.toml").unlink()
    with pytest.raises(FileFormatError, match=r"demo\.take\.json: tracks\[\d\]\.rig: rig file"):
        load_scene(folder)


@pytest.mark.parametrize("breakage", ["rig", "take", "scene"])
def test_cli_reports_bad_files_in_one_line_without_traceback(tmp_path: Path,
                                                             breakage: str) -> None:
    folder = _scene_copy(tmp_path)
    if breakage == "rig":
        path = folder / "rigs" / "sedan.rig.toml"
        path.write_text(path.read_text().replace("wheelbase = 3.05", "wheelbase = -1"))
    elif breakage == "take":
        (folder / "demo.take.json").write_text("{not json")
    else:
        (folder / "scene.toml").write_text("format = 1\n")
    result = subprocess.run([sys.executable, str(ROOT / "run.py"), "solve", str(folder)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")


def test_save_keeps_permissions_and_refuses_read_only_files(tmp_path: Path) -> None:
    path = tmp_path / "a.rig.toml"
    save_rig(Rig(name="a"), path)
    assert path.stat().st_mode & 0o644 == 0o644  # readable by others, like any new file
    path.chmod(0o444)
    with pytest.raises(FileFormatError, match="read-only"):
        save_rig(Rig(name="b"), path)
    assert load_rig(path).name == "a"
    assert [p.name for p in tmp_path.iterdir()] == ["a.rig.toml"]
