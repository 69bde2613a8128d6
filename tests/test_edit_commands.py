"""Edit commands over the take and rigs: exact undo and redo, history, save and autosave."""

from __future__ import annotations

import math
import random
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from realtime.app import edit
from realtime.app.rigpanel import set_field
from realtime.app.solving import solve_tracks
from realtime.errors import RealtimeError
from realtime.model.rig import Limits, Rig, load_rig
from realtime.model.take import DriverKey, Take, Track, load_take

KEYS = (DriverKey(0.0, 0.0, 0.0, 0.0), DriverKey(2.0, 0.0, 20.0, 0.0, tan_in=5.0),
        DriverKey(4.0, 10.0, 35.0, -45.0), DriverKey(6.0, 25.0, 40.0, -90.0))


def make_doc(shared_rig: bool = False) -> edit.Document:
    tracks = (Track("a", "a.rig.toml", KEYS),
              Track("b", "b.rig.toml", tuple(replace(k, x=k.x + 30) for k in KEYS)))
    files = ("/r/a.rig.toml", "/r/a.rig.toml" if shared_rig else "/r/b.rig.toml")
    return edit.Document(Take(24.0, tracks), (Rig("a"), Rig("a" if shared_rig else "b")),
                         files)


def commands(doc: edit.Document) -> list[edit.Command]:
    rig = doc.rigs[0]
    return [
        edit.move_keys(doc, 0, [1, 2], 1.5, -2.0),
        edit.rotate_keys(doc, 1, [2], 30.0),
        edit.rotate_keys(doc, 0, [1, 2, 3], -20.0),
        edit.retime_keys(doc, 0, [1], 0.7),
        edit.retime_keys(doc, 0, [1, 2], -5.0),
        edit.insert_key(doc, 1, 3.0, 32.0, 28.0, -20.0),
        edit.delete_keys(doc, 0, [0, 3]),
        edit.toggle_reverse(doc, 0, [2]),
        edit.reset_handles(doc, 0, [1]),
        edit.edit_key(doc, 0, 2, speed_kmh=40.0),
        edit.ease_key(doc, 0, 2, "in", 0.7),
        edit.drag_handle(doc, 0, 1, "out", 3.0, 27.0),
        edit.drag_handle(doc, 0, 2, "in", 5.0, 30.0, keep_heading=True),
        edit.bend_segment(doc, 0, 1, 0.5, 8.0, 26.0),
        edit.change_rig(doc, doc.rig_files[0], set_field(rig, "limits", "max_speed_kmh", 30.0)),
        edit.Batch((edit.move_keys(doc, 0, [0], 1, 1), edit.move_keys(doc, 1, [0], 2, 2))),
    ]


@pytest.mark.parametrize("index", range(16))
def test_each_command_applies_undoes_and_redoes_exactly(index):
    doc = make_doc()
    cmd = commands(doc)[index]
    after = cmd.apply(doc)
    assert after != doc, f"{cmd.label} changed nothing"
    assert cmd.undo(after) == doc
    assert cmd.apply(cmd.undo(after)) == after
    history = edit.History(doc)
    history.do(cmd)
    assert history.doc == after and history.dirty
    history.undo()
    assert history.doc == doc and not history.dirty
    history.redo()
    assert history.doc == after


def test_a_command_refuses_a_document_it_was_not_built_for():
    doc = make_doc()
    cmd = edit.move_keys(doc, 0, [1], 1.0, 0.0)
    moved = cmd.apply(doc)
    with pytest.raises(edit.StaleEdit):
        cmd.apply(moved)
    with pytest.raises(edit.StaleEdit):
        cmd.undo(doc)


def test_moving_a_key_carries_its_handles_and_keeps_other_keys():
    doc = make_doc()
    moved = edit.move_keys(doc, 0, [1], 3.0, 4.0).apply(doc).tracks[0].keys
    assert (moved[1].x, moved[1].y) == (3.0, 24.0)
    assert moved[1].heading_deg == KEYS[1].heading_deg
    assert moved[0] == KEYS[0] and moved[2] == KEYS[2]


def test_retiming_never_destroys_or_reorders_keys():
    doc = make_doc()
    for dt in (-100.0, -1.0, 0.3, 1.99, 2.5, 100.0):
        for chosen in ([1], [2], [1, 2], [0, 2], [3]):
            keys = edit.retime_keys(doc, 0, chosen, dt).apply(doc).tracks[0].keys
            assert len(keys) == len(KEYS)
            times = [k.t for k in keys]
            gaps = [b - a for a, b in zip(times, times[1:], strict=False)]
            assert min(gaps) >= edit.MIN_KEY_GAP - 1e-12
            assert times[0] >= 0.0
            # The same keys (positions) in the same order: moved in time, not replaced.
            assert [(k.x, k.y) for k in keys] == [(k.x, k.y) for k in KEYS]


def test_retime_snaps_to_frames():
    doc = make_doc()
    keys = edit.retime_keys(doc, 0, [1], 0.31, fps=24.0).apply(doc).tracks[0].keys
    assert keys[1].t * 24 == pytest.approx(round(keys[1].t * 24))


def test_drag_handle_turns_the_heading_and_sets_the_length():
    doc = make_doc()
    key = edit.drag_handle(doc, 0, 1, "out", -3.0, 23.0).apply(doc).tracks[0].keys[1]
    assert key.tan_out == pytest.approx(math.hypot(3.0, 3.0))
    assert key.heading_deg == pytest.approx(45.0)  # forward is now (-1, 1)/sqrt(2)


def test_bend_moves_the_curve_towards_the_cursor():
    from realtime.app.pick import bezier_samples

    doc = make_doc()
    # Where segment 1 passes at u = 0.5 with handles of 9 m and 4 m: a reachable target.
    wanted = edit.edit_key(doc, 0, 1, tan_out=9.0).apply(doc)
    wanted = edit.edit_key(wanted, 0, 2, tan_in=4.0).apply(wanted)
    xy, _, u = bezier_samples(wanted.tracks[0].keys, count=3)
    target = tuple(xy[1, 1])
    assert u[1] == 0.5
    bent = edit.bend_segment(doc, 0, 1, 0.5, *target).apply(doc)
    keys = bent.tracks[0].keys
    assert keys[1].tan_out == pytest.approx(9.0, abs=0.05)
    assert keys[2].tan_in == pytest.approx(4.0, abs=0.05)
    assert (keys[1].x, keys[1].y, keys[1].heading_deg) == (0.0, 20.0, 0.0)


def test_deleting_every_key_is_refused():
    with pytest.raises(RealtimeError, match="every key"):
        edit.delete_keys(make_doc(), 0, [0, 1, 2, 3])


def test_a_shared_rig_edit_touches_every_track_on_it():
    doc = make_doc(shared_rig=True)
    cmd = edit.change_rig(doc, doc.rig_files[0], replace(doc.rigs[0], name="z"))
    after = cmd.apply(doc)
    assert cmd.touched(after) == (0, 1)
    assert after.rigs[0].name == after.rigs[1].name == "z"


def build(kind: str, doc: edit.Document, track: int, k: int, pick: int,
          amount: float) -> edit.Command:
    if kind == "move":
        return edit.move_keys(doc, track, [k], amount, -amount)
    if kind == "rotate":
        return edit.rotate_keys(doc, track, [k], amount * 30)
    if kind == "retime":
        return edit.retime_keys(doc, track, [k], amount)
    if kind == "insert":
        return edit.insert_key(doc, track, pick * 0.37, amount, pick, amount * 10)
    if kind == "delete":
        return edit.delete_keys(doc, track, [k])
    if kind == "reverse":
        return edit.toggle_reverse(doc, track, [k])
    if kind == "ease":
        return edit.ease_key(doc, track, k, "in" if pick % 2 else "out", abs(amount) / 3)
    return edit.change_rig(doc, doc.rig_files[track],
                           replace(doc.rigs[track], limits=Limits(max_speed_kmh=50 + pick)))


EDIT_KINDS = ["move", "rotate", "retime", "insert", "delete", "reverse", "ease", "rig", "undo",
              "redo"]


@settings(max_examples=5, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_a_thousand_random_edits_undos_and_redos_end_where_they_should(seed):
    """The history against a model of it: a list of documents and a cursor."""
    rng = random.Random(seed)
    steps = [(rng.choice(EDIT_KINDS), rng.randint(0, 1), rng.randint(0, 20),
              rng.uniform(-3.0, 3.0)) for _ in range(1000)]
    doc = make_doc()
    history = edit.History(doc)
    states, cursor = [doc], 0
    for kind, track, pick, amount in steps:
        if kind == "undo":
            history.undo()
            cursor = max(cursor - 1, 0)
        elif kind == "redo":
            history.redo()
            cursor = min(cursor + 1, len(states) - 1)
        else:
            current = history.doc
            n = len(current.tracks[track].keys)
            k = pick % n
            try:
                cmd = build(kind, current, track, k, pick, amount)
            except RealtimeError:
                continue  # refused edits (a duplicate time, the last key) change nothing
            history.do(cmd)
            states = states[:cursor + 1] + [history.doc]
            cursor += 1
        assert history.doc == states[cursor]
    assert history.doc == states[cursor]
    while history.can_undo:
        history.undo()
    assert history.doc == doc and not history.dirty


def test_save_writes_the_take_and_changed_rigs_atomically_and_drops_the_autosave(tmp_path):
    take_path = tmp_path / "shot.take.json"
    rig_file = tmp_path / "a.rig.toml"
    doc = make_doc()
    doc = edit.Document(doc.take, doc.rigs, (str(rig_file), str(tmp_path / "b.rig.toml")))
    edit.save_document(doc, take_path)
    moved = edit.move_keys(doc, 0, [2], 1.0, 2.0).apply(doc)
    slower = edit.change_rig(moved, str(rig_file),
                             set_field(moved.rigs[0], "limits", "max_speed_kmh", 42.0)).apply(moved)
    edit.write_autosave(slower, take_path)
    assert edit.autosave_path(take_path).exists()
    written = edit.save_document(slower, take_path, saved=doc)
    assert [p.name for p in written] == ["a.rig.toml", "shot.take.json"]
    assert not edit.autosave_path(take_path).exists()
    assert load_take(take_path).tracks[0].keys[2] == slower.tracks[0].keys[2]
    assert load_rig(rig_file).limits.max_speed_kmh == 42.0
    assert not list(tmp_path.glob("*.tmp*"))


def test_an_autosave_newer_than_the_take_is_offered_back_and_recovers_in_one_undo(tmp_path):
    take_path = tmp_path / "shot.take.json"
    doc = make_doc()
    doc = edit.Document(doc.take, doc.rigs,
                        (str(tmp_path / "a.rig.toml"), str(tmp_path / "b.rig.toml")))
    edit.save_document(doc, take_path)
    edited = edit.move_keys(doc, 1, [1], 5.0, 0.0).apply(doc)
    edit.write_autosave(edited, take_path)
    found = edit.read_autosave(take_path, doc)
    assert found is not None
    history = edit.History(doc)
    history.do(edit.recover(doc, found))
    assert history.doc.take.tracks == edited.take.tracks
    history.undo()
    assert history.doc == doc
    # Saving the take afterwards makes the autosave stale: it is not offered again.
    edit.write_autosave(edited, take_path)
    edit.save_document(doc, take_path)
    assert edit.read_autosave(take_path, doc) is None


def test_a_damaged_autosave_names_the_file(tmp_path):
    take_path = tmp_path / "shot.take.json"
    edit.autosave_path(take_path).write_text("{nope", encoding="utf-8")
    with pytest.raises(RealtimeError, match="autosave"):
        edit.read_autosave(take_path, make_doc())


def test_lowering_max_speed_makes_the_vehicle_arrive_later():
    """The rig panel's max speed edit, solved: the key report shows the later arrival."""
    keys = (DriverKey(0.0, 0.0, 0.0, 0.0), DriverKey(4.0, 0.0, 80.0, 0.0),
            DriverKey(8.0, 0.0, 160.0, 0.0))
    doc = edit.Document(Take(24.0, (Track("car", "car.rig.toml", keys),)), (Rig("car"),),
                        ("/r/car.rig.toml",))
    before = solve_tracks(doc, None)[0]
    slow = set_field(doc.rigs[0], "limits", "max_speed_kmh", 50.0)
    after_doc = edit.change_rig(doc, "/r/car.rig.toml", slow).apply(doc)
    after = solve_tracks(after_doc, None)[0]
    assert before.key_report[1].lateness < 0.05
    assert after.key_report[1].lateness > before.key_report[1].lateness + 1.0
    assert after.key_report[2].lateness > 1.0
    # At most 50 km/h: 80 m take at least 5.76 s, so the 4 s key is at least 1.7 s late.
    assert after.key_report[1].lateness >= 80.0 / (50 / 3.6) - 4.0 - 0.1
