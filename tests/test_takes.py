"""Numbered takes: recording adds a take and keeps every earlier one; files round-trip."""

from __future__ import annotations

import json

import pytest

from realtime.errors import FileFormatError
from realtime.model.take import DriverKey, Take, Track, load_take, save_take, take_from_dict

HAND = (DriverKey(0, 0, 0), DriverKey(2, 0, 20))
DRIVE = (DriverKey(0, 0, 0), DriverKey(1, 1, 10, 10.0), DriverKey(3, 2, 30, 0.0))


def test_first_recording_keeps_the_hand_keys_as_take_one():
    track = Track("car", "car.rig.toml", HAND).add_take(DRIVE, "drive")
    assert track.take_numbers == [1, 2]
    assert track.active_take == 2 and track.keys == DRIVE
    assert track.takes[0].keys == HAND and track.takes[0].source == "hand"
    again = track.add_take(HAND[:1], "drive")
    assert again.take_numbers == [1, 2, 3]
    assert again.use_take(2).keys == DRIVE  # earlier takes are never overwritten


def test_editing_keys_edits_the_active_take_only():
    track = Track("car", "car.rig.toml", HAND).add_take(DRIVE, "drive")
    edited = track.edit_key(1, x=5.0)
    assert edited.takes[1].keys == edited.keys and edited.keys[1].x == 5.0
    assert edited.takes[0].keys == HAND
    assert edited.use_take(1).use_take(2).keys == edited.keys


def test_takes_round_trip_through_the_file(tmp_path):
    track = Track("car", "car.rig.toml", HAND).add_take(DRIVE, "drive", note="first drive")
    path = tmp_path / "shot.take.json"
    save_take(Take(24.0, (track,), georeference={"projection": "+proj=tmerc"}), path)
    back = load_take(path)
    assert back.tracks[0] == track
    assert back.georeference == {"projection": "+proj=tmerc"}


def test_a_file_without_takes_still_loads():
    data = {"format": 1, "fps": 24, "tracks": [
        {"name": "car", "rig": "r.rig.toml", "keys": [k.to_dict() for k in HAND]}]}
    take = take_from_dict(data)
    assert take.tracks[0].takes == () and take.tracks[0].active_take is None


@pytest.mark.parametrize(("change", "field"), [
    (lambda d: d.update(active_take=7), "tracks[0].active_take"),
    (lambda d: d["takes"][0].update(source="dream"), "tracks[0].takes[0].source"),
    (lambda d: d["takes"][1].update(take=1), "tracks[0].takes[1].take"),
    (lambda d: d.update(keys=d["takes"][0]["keys"]), "tracks[0].keys"),
])
def test_bad_takes_name_the_field(change, field):
    track = Track("car", "car.rig.toml", HAND).add_take(DRIVE, "drive")
    from realtime.model.take import track_to_dict

    raw = json.loads(json.dumps(track_to_dict(track)))
    change(raw)
    with pytest.raises(FileFormatError, match=field.replace("[", r"\[").replace("]", r"\]")):
        take_from_dict({"format": 1, "fps": 24, "tracks": [raw]}, "shot.take.json")
