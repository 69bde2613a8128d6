"""Re-solving after an edit: only the frames the edit moved go through the ground stage,
and the answer is the full solve's."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import realtime.solver as solver
from realtime.app import edit
from realtime.app.rigpanel import set_field
from realtime.app.solving import solve_tracks
from realtime.model.scene import load_scene
from realtime.solver.ground import ground_detect
from realtime.solver.rigarrays import RigArrays

REPO = __import__("pathlib").Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def rough():
    scene = load_scene(REPO / "scenes" / "rough")
    doc = edit.Document(scene.take, tuple(t.rig for t in scene.tracks),
                        tuple(str(t.rig_path) for t in scene.tracks))
    return doc, scene.terrain, solve_tracks(doc, scene.terrain)


def ground_frames_solved(monkeypatch) -> list[int]:
    """Record how many frames each ground stage solves."""
    counts = []
    original = solver.ground_stage

    def counting(*args, reuse=None, **kwargs):
        x = args[1]
        counts.append(x.size if reuse is None else int((~reuse[1]).sum()))
        return original(*args, reuse=reuse, **kwargs)

    monkeypatch.setattr(solver, "ground_stage", counting)
    return counts


def _moved_frames(after, before) -> np.ndarray:
    """The frames both have whose zero-rig position moved from ``before``'s."""
    n = min(after.frame_count, before.frame_count)
    shift = np.abs(after.zero_xy[:n] - before.zero_xy[:n]).max(axis=1)
    return np.flatnonzero(shift > 1e-9)


@pytest.mark.parametrize("kind", ["move", "retime", "speed limit", "wheelbase"])
def test_resolve_with_the_motion_before_equals_a_full_solve(rough, kind, monkeypatch) -> None:
    doc, terrain, motions = rough
    track, key = 0, 4
    if kind == "move":
        cmd = edit.move_keys(doc, track, [key], 0.8, -0.5)
    elif kind == "retime":
        cmd = edit.retime_keys(doc, track, [key], 0.5, doc.take.fps)
    elif kind == "speed limit":
        cmd = edit.change_rig(doc, doc.rig_files[track],
                              set_field(doc.rigs[track], "limits", "max_speed_kmh", 12.0))
    else:
        cmd = edit.change_rig(doc, doc.rig_files[track],
                              doc.rigs[track].with_dimensions(wheelbase=3.1))
    after = cmd.apply(doc)
    counts = ground_frames_solved(monkeypatch)
    again = solve_tracks(after, terrain, [track], previous=[(doc.rigs[track], motions[track])])[0]
    full = solve_tracks(after, terrain)[track]
    frames = full.frame_count  # 12 km/h: far late, the timeline runs on (696 frames, not 507)
    assert (frames > motions[track].frame_count) == (kind == "speed limit")
    assert counts[0] < frames if kind != "wheelbase" else counts[0] == frames
    # A zero-rig pose that moved by less than REUSE_TOLERANCE keeps its ground answer (a
    # refined window the edit reaches may move that little anywhere along it), where the
    # full solve settles it again from a start that close: equal to well within the ground
    # fixed point's own tolerance (0.1 mm).
    for name in solver.FINITE_FIELDS:
        np.testing.assert_allclose(getattr(again, name), getattr(full, name), rtol=0, atol=1e-5,
                                   err_msg=name)
    assert [r.lateness for r in again.key_report] == [r.lateness for r in full.key_report]
    # Before the first frame the edit reaches, nothing changed at all (new wheels change
    # every frame).
    moved = _moved_frames(full, motions[track])
    if len(moved) and kind != "wheelbase":  # (a refined window may move by < 1e-9 there)
        np.testing.assert_allclose(again.body[: moved[0]], motions[track].body[: moved[0]],
                                   rtol=0, atol=1e-5)
    if kind in ("move", "retime"):  # a key at 14 s leaves the first seconds alone
        assert moved[0] > 5 * doc.take.fps


def _same(a, b) -> bool:
    return all(np.array_equal(getattr(a, n), getattr(b, n)) for n in solver.FINITE_FIELDS) \
        and a.key_report == b.key_report


def test_a_track_solved_alone_is_the_whole_document_s_solve(rough) -> None:
    """Whichever tracks are asked for, each motion is the one a solve of every track gives,
    bit for bit, over the whole document's range: on until the latest vehicle rests at its
    last key (here one slowed to 12 km/h, late by seconds), as ``solve_many`` has it."""
    doc, terrain, motions = rough
    slow = set_field(doc.rigs[1], "limits", "max_speed_kmh", 12.0)
    late = edit.change_rig(doc, doc.rig_files[1], slow).apply(doc)
    for d in (doc, late):
        plain = solver.solve_many(list(d.rigs), [t.keys for t in d.tracks], terrain=terrain,
                                  fps=d.take.fps)
        alone = [solve_tracks(d, terrain, [i])[0] for i in range(len(d.tracks))]
        together = solve_tracks(d, terrain, [2, 0])
        for i, m in enumerate(plain):
            assert _same(alone[i], m), i
        assert _same(together[0], plain[2]) and _same(together[1], plain[0])
    assert alone[0].frame_count > motions[0].frame_count + 4 * doc.take.fps
    assert alone[0].frame_count == alone[1].frame_count == alone[2].frame_count


def test_an_edit_that_changes_the_timeline_s_length_moves_every_track_to_it(rough) -> None:
    """A vehicle slowed so that it is late lengthens the timeline: the other tracks run on,
    at rest at their last keys, their ground answers kept on every frame they had; back
    to its pace, every track is cut to the shorter timeline again. Either way each motion
    is the whole document's solve."""
    from realtime.app.solving import resolve_edit

    doc, terrain, motions = rough
    slow = set_field(doc.rigs[1], "limits", "max_speed_kmh", 12.0)
    late = edit.change_rig(doc, doc.rig_files[1], slow).apply(doc)
    changed = resolve_edit(late, terrain, motions, [1], [(doc.rigs[1], motions[1])],
                           budget=None)
    assert sorted(changed) == [0, 1, 2]
    full = solve_tracks(late, terrain)
    assert full[0].frame_count > motions[0].frame_count
    for i, m in changed.items():
        assert m.ground_pending is None
        for name in solver.FINITE_FIELDS:
            np.testing.assert_allclose(getattr(m, name), getattr(full[i], name), rtol=0,
                                       atol=1e-5 if i == 1 else 0.0, err_msg=f"{i} {name}")
    shown = [changed[i] for i in range(3)]
    back = resolve_edit(doc, terrain, shown, [1], [(late.rigs[1], shown[1])], budget=None)
    assert sorted(back) == [0, 1, 2]
    for i in (0, 2):
        assert _same(back[i], motions[i]), i
    assert back[1].frame_count == motions[1].frame_count
    # With the app's ground budget the new frames are finished over the next steps.
    from realtime.app.solving import GROUND_BUDGET, finish_pending

    shown = list(motions)
    for i, m in resolve_edit(late, terrain, shown, [1], [(doc.rigs[1], motions[1])],
                             playhead=0).items():
        shown[i] = m
    assert {m.frame_count for m in shown} == {full[0].frame_count}
    assert any(m.ground_pending is not None for m in shown)
    steps = 0
    while any(m.ground_pending is not None for m in shown):
        for i, m in finish_pending(late, terrain, shown, playhead=0).items():
            shown[i] = m
        steps += 1
    assert steps >= (full[1].frame_count - motions[1].frame_count) // GROUND_BUDGET
    for i in range(3):
        np.testing.assert_allclose(shown[i].body, full[i].body, rtol=0,
                                   atol=1e-5 if i == 1 else 0.0, err_msg=str(i))
    # Nothing else changes the length: a small drag re-solves the dragged vehicle alone.
    nudged = edit.move_keys(doc, 2, [1], 0.2, 0.0).apply(doc)
    assert list(resolve_edit(nudged, terrain, motions, [2], [(doc.rigs[2], motions[2])])) == [2]


def test_an_unchanged_track_solves_no_ground_frame(rough, monkeypatch) -> None:
    doc, terrain, motions = rough
    counts = ground_frames_solved(monkeypatch)
    again = solve_tracks(doc, terrain, [1], previous=[(doc.rigs[1], motions[1])])[0]
    assert counts == [0]
    assert np.array_equal(again.body, motions[1].body)


@pytest.mark.parametrize("method", ["grid", "mesh"])
def test_ground_reuse_solves_only_the_rest_and_agrees_exactly(rough, method) -> None:
    """Frames from f0 on re-solved from the frames before them: the full stage's answer,
    bit for bit, on either contact finder (the mesh casts seed rays under those frames only).
    """
    doc, terrain, motions = rough
    m = motions[2]
    arrays = RigArrays.from_rigs([doc.rigs[2]])
    x, y, psi = m.zero_xy[None, :, 0], m.zero_xy[None, :, 1].copy(), m.heading[None]
    f0 = m.frame_count // 2
    y[0, f0:] += 0.3  # the second half moved
    yaw = m.wheel_steer[None]
    before, _ = ground_detect(arrays, x, m.zero_xy[None, :, 1], psi, terrain, wheel_yaw=yaw,
                              method=method)
    full, full_stats = ground_detect(arrays, x, y, psi, terrain, wheel_yaw=yaw, method=method)
    keep = np.zeros((1, m.frame_count), dtype=bool)
    keep[0, :f0] = True
    part, part_stats = ground_detect(arrays, x, y, psi, terrain, wheel_yaw=yaw, method=method,
                                     reuse=(before, keep))
    for name in ("position", "rotation", "wheel_center", "suspension", "contact", "off_terrain"):
        assert np.array_equal(getattr(part, name), getattr(full, name)), name
    if method == "mesh":
        assert part_stats.rays < full_stats.rays


@pytest.mark.parametrize("budget", [None, 50])
def test_a_longer_take_reuses_the_frames_the_earlier_solve_had(rough, budget,
                                                               monkeypatch) -> None:
    """Retiming the last key later lengthens the take: the frames both solves have stand,
    the new ones are solved (provisionally holding the earlier last frame meanwhile)."""
    doc, terrain, motions = rough
    last = len(doc.tracks[2].keys) - 1
    after = edit.retime_keys(doc, 2, [last], 1.0, doc.take.fps).apply(doc)
    assert after.take.frame_count > motions[2].frame_count
    full = solve_tracks(after, terrain, [2])[0]
    counts = ground_frames_solved(monkeypatch)
    motion = solve_tracks(after, terrain, [2], previous=[(doc.rigs[2], motions[2])],
                          budget=budget, playhead=0)[0]
    assert counts[0] < full.frame_count
    assert np.isfinite(motion.body).all() and np.all(motion.chassis[:, 2, 2] > 0.5)  # upright
    while motion.ground_pending is not None:
        motion = solve_tracks(after, terrain, [2], previous=[(after.rigs[2], motion)],
                              budget=budget)[0]
    np.testing.assert_allclose(motion.body, full.body, rtol=0, atol=1e-9)


def test_a_budgeted_resolve_shows_the_playhead_at_once_and_finishes_as_a_full_solve(
        rough, monkeypatch) -> None:
    doc, terrain, motions = rough
    track, budget = 0, 60
    after = edit.move_keys(doc, track, [1], 0.6, 0.4).apply(doc)  # moves almost every frame
    full = solve_tracks(after, terrain, [track])[0]
    moved = _moved_frames(full, motions[track])
    playhead = int(moved[-1])  # a frame the edit moved, far beyond the budget
    assert playhead > 2 * budget
    counts = ground_frames_solved(monkeypatch)
    first = solve_tracks(after, terrain, [track], previous=[(doc.rigs[track], motions[track])],
                         budget=budget, playhead=playhead)[0]
    assert first.ground_pending is not None and counts == [budget + 1]
    # The frame on screen is right at once (within the ground's own tolerance), and the
    # frames the budget reached are final.
    assert np.abs(first.body[playhead] - full.body[playhead]).max() < 2e-3
    done = first.ground_pending
    np.testing.assert_allclose(first.body[:done], full.body[:done], rtol=0, atol=1e-9)
    steps, motion = 0, first
    while motion.ground_pending is not None:
        motion = solve_tracks(after, terrain, [track], previous=[(after.rigs[track], motion)],
                              budget=budget, playhead=playhead)[0]
        steps += 1
    assert steps == int(np.ceil((full.frame_count - done) / budget))
    assert max(counts) <= budget + 1
    for name in solver.FINITE_FIELDS:
        np.testing.assert_allclose(getattr(motion, name), getattr(full, name), rtol=0,
                                   atol=1e-9, err_msg=name)


def test_finish_pending_steps_only_the_tracks_in_progress(rough) -> None:
    from realtime.app.solving import GROUND_BUDGET, finish_pending

    doc, terrain, motions = rough
    after = edit.move_keys(doc, 2, [1], -0.5, 0.3).apply(doc)
    first = solve_tracks(after, terrain, [2], previous=[(doc.rigs[2], motions[2])],
                         budget=GROUND_BUDGET, playhead=0)[0]
    assert first.ground_pending is not None
    shown = [motions[0], motions[1], first]
    stepped = finish_pending(after, terrain, shown, playhead=0)
    assert list(stepped) == [2]
    while shown[2].ground_pending is not None:
        shown[2] = finish_pending(after, terrain, shown, playhead=0)[2]
    full = solve_tracks(after, terrain, [2])[0]
    np.testing.assert_allclose(shown[2].body, full.body, rtol=0, atol=1e-9)
    assert finish_pending(after, terrain, shown) == {}


def test_a_playhead_in_a_hold_beyond_the_budget_is_shown_right(rough) -> None:
    """A vehicle standing at its last key for 3 s; both keys of the stand move: the frame on
    screen in the stand is solved at once, not copied from a provisional frame before it."""
    doc, terrain, _ = rough
    keys = doc.tracks[0].keys
    held = keys + (replace(keys[-1], t=keys[-1].t + 3.0),)
    tracks = (replace(doc.tracks[0], keys=held), *doc.tracks[1:])
    start = edit.Document(replace(doc.take, tracks=tracks), doc.rigs, doc.rig_files)
    before = solve_tracks(start, terrain, [0])[0]
    last = len(held) - 1
    after = edit.move_keys(start, 0, [last - 1, last], 0.0, 0.6).apply(start)
    full = solve_tracks(after, terrain, [0])[0]
    playhead = full.frame_count - 5
    still = np.all(full.zero_xy[playhead - 3:playhead + 1] == full.zero_xy[playhead], axis=1)
    assert still.all(), "the playhead stands in the hold"
    first = solve_tracks(after, terrain, [0], previous=[(start.rigs[0], before)], budget=20,
                         playhead=playhead)[0]
    assert first.ground_pending is not None and first.ground_pending < playhead
    assert np.abs(first.body[playhead] - full.body[playhead]).max() < 2e-3
