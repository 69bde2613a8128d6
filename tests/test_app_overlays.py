"""Overlay lines after an edit: only the edited (focus) track's lines are rebuilt."""

from __future__ import annotations

from realtime.app import edit
from realtime.app.overlaycache import OverlayCache
from realtime.app.solving import solve_tracks
from realtime.model.rig import Rig
from realtime.model.take import DriverKey, Take, Track
from realtime.render.renderer import SceneRenderer

KEYS = (DriverKey(0.0, 0.0, 0.0, 0.0), DriverKey(3.0, 0.0, 20.0, 0.0),
        DriverKey(6.0, 10.0, 35.0, -60.0))


def test_dragging_the_focus_track_rebuilds_only_its_layer(gl):
    tracks = tuple(Track(f"v{i}", "r", tuple(
        DriverKey(k.t, k.x + 8 * i, k.y, k.heading_deg) for k in KEYS)) for i in range(3))
    doc = edit.Document(Take(24.0, tracks), (Rig(),) * 3, ("a", "b", "c"))
    motions = solve_tracks(doc, None)
    renderer = SceneRenderer(gl, shadow_size=64)
    cache = OverlayCache(renderer)
    colors = [(1.0, 0.0, 0.0)] * 3

    def show(d: edit.Document, ms, focus: int = 0) -> tuple[int, int]:
        cache.refresh([t.keys for t in d.tracks], ms, colors, 0, focus, True, True)
        layers = renderer.line_layers
        return layers["overlay"][0].levels.source_segments, \
            layers["edit"][0].levels.source_segments

    others, own = show(doc, motions)
    assert cache.rebuilt_main == 1 and others > 0 and own > 0
    for step in range(1, 4):  # a drag: the focus track's keys and motion change
        moved = edit.move_keys(doc, 0, [1], 0.5 * step, 0.0).apply(doc)
        ms = [solve_tracks(moved, None, [0])[0], *motions[1:]]
        assert show(moved, ms)[0] == others
    assert cache.rebuilt_main == 1, "the other tracks' lines were rebuilt during the drag"
    other = edit.move_keys(doc, 1, [1], 1.0, 0.0).apply(doc)
    show(other, [motions[0], solve_tracks(other, None, [1])[0], motions[2]])
    assert cache.rebuilt_main == 2, "an edit of another track rebuilds the others' layers"
    show(other, [motions[0], solve_tracks(other, None, [1])[0], motions[2]], focus=1)
    assert cache.rebuilt_main == 3, "a new focus track moves layers"
