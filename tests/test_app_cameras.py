"""Interactive cameras and the playhead: sprung chase, orbit limits, mode cycling, looping."""

from __future__ import annotations

import math

import numpy as np
import pytest

from realtime.app.cameras import CameraRig, ChaseCamera
from realtime.app.loop import Playback
from realtime.errors import RealtimeError
from realtime.model.scene import Camera
from realtime.model.transforms import compose, rot_z


def pose(x: float, y: float, psi: float) -> np.ndarray:
    return compose(rot_z(np.array(psi)), np.array([x, y, 0.3]))


def test_chase_lags_then_settles_behind_the_vehicle():
    cam = ChaseCamera(distance=9.0, height=3.0)
    cam.reset(pose(0, 0, 0))
    target = pose(0, 10, math.radians(90))  # jumped 10 m and turned to face -X
    cam.update(1 / 60, target)
    early = np.asarray(cam.view().eye)
    assert np.linalg.norm(early[:2] - [0, -9]) < 1.0, "a sprung camera must not snap"
    for _ in range(600):
        cam.update(1 / 60, target)
    eye = np.asarray(cam.view().eye)
    # Facing -X, "behind" is +X of the vehicle.
    np.testing.assert_allclose(eye, [9.0, 10.0, 3.3], atol=0.05)


def test_rig_cycles_modes_and_skips_scene_without_cameras():
    pts = np.array([[0, 0, 0], [50, 80, 2.0]])
    rig = CameraRig([], pts)
    seen = [rig.mode]
    for _ in range(3):
        rig.cycle()
        seen.append(rig.mode)
    assert seen == ["chase", "orbit", "top", "chase"]
    rig = CameraRig([Camera("hero", (1, 2, 3), (0, 0, 0))], pts)
    rig.set_mode("scene")
    assert rig.view().eye == (1, 2, 3)
    rig.orbit.orbit(0.0, 10.0)
    assert rig.orbit.elevation <= math.radians(89)


def test_c_reaches_every_scene_camera_then_comes_round():
    pts = np.array([[0, 0, 0], [50, 80, 2.0]])
    cams = [Camera(n, (i, 2, 3), (0, 0, 0)) for i, n in enumerate(("hero", "kerb", "wide"))]
    rig = CameraRig(cams, pts)
    seen = [rig.describe()]
    for _ in range(6):
        rig.cycle()
        seen.append(rig.describe())
    assert seen == ["chase", "orbit", "top", "scene:hero", "scene:kerb", "scene:wide", "chase"]
    rig.choose("kerb")
    assert rig.view().eye == (1, 2, 3)
    with pytest.raises(RealtimeError, match="cameras: chase, orbit, top, hero"):
        rig.choose("drone")


def test_playback_plays_its_range_in_a_loop():
    pb = Playback(duration=10.0, fps=24.0, time=2.0, range=(2.0, 4.0))
    pb.step(3.0)
    assert pb.time == pytest.approx(3.0)


def test_playback_loops_and_scrub_clamps():
    pb = Playback(duration=2.0, fps=24.0)
    pb.step(2.5)
    assert math.isclose(pb.time, 0.5) and pb.playing
    pb.loop = False
    pb.step(5.0)
    assert pb.time == 2.0 and not pb.playing and pb.frame == pb.last_frame == 48
    pb.scrub(-5)
    assert pb.frame == 0
    pb.scrub(999)
    assert pb.frame == 48


def test_a_shorter_timeline_takes_the_playhead_and_the_play_range_along():
    pb = Playback(duration=19.0, fps=24.0, time=17.0, range=(5.0, 18.0))
    pb.fit(14.0)
    assert pb.time == 14.0 and pb.range == (5.0, 14.0) and pb.last_frame == 336
    pb.fit(19.0)  # longer again: the range stays as it was cut
    assert pb.range == (5.0, 14.0) and pb.time == 14.0
    pb.range = (15.0, 18.0)
    pb.fit(12.0)  # a range wholly past the end: the whole timeline plays
    assert pb.range is None and pb.time == 12.0
