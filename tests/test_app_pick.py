"""Viewport picking: the ray from the pixel where a key's gizmo is drawn finds that key."""

from __future__ import annotations

import math

import numpy as np
import pytest

from realtime.app import pick
from realtime.app.edit import Document
from realtime.app.solving import solve_tracks
from realtime.model.rig import Rig
from realtime.model.take import DriverKey, Take, Track
from realtime.render.camera import View

KEYS = (DriverKey(0.0, 0.0, 0.0, 0.0), DriverKey(3.0, 4.0, 20.0, -20.0),
        DriverKey(6.0, 15.0, 32.0, -70.0), DriverKey(9.0, 30.0, 36.0, -90.0))
SIZE = (640, 400)
POSES = [
    View((10.0, -30.0, 25.0), (12.0, 18.0, 0.0)),  # behind and above
    View((60.0, 18.0, 12.0), (12.0, 18.0, 0.0), fov_deg=40.0),  # from the side, low
    View((12.0, 18.0, 70.0), (12.0, 18.001, 0.0)),  # straight down
    View((-25.0, 50.0, 30.0), (15.0, 20.0, 0.0), fov_deg=65.0),  # from the far corner
]


@pytest.fixture(scope="module")
def motion():
    doc = Document(Take(24.0, (Track("car", "car.rig.toml", KEYS),)), (Rig("car"),), ("r",))
    return solve_tracks(doc, None)[0]


@pytest.mark.parametrize("view", POSES)
def test_the_pixel_of_each_key_gizmo_picks_that_key(view, motion):
    points = pick.key_points(KEYS, motion)
    pixels = pick.screen_points(view, points, *SIZE)
    for k, (x, y) in enumerate(pixels):
        assert 0 <= x < SIZE[0] and 0 <= y < SIZE[1], "pose must see every key"
        assert pick.nearest(pixels, x + 3.0, y - 2.0) == k
        # The camera ray through that pixel passes through the gizmo centre.
        origin, direction = pick.ray(view, x, y, *SIZE)
        to_point = points[k] - origin
        off = np.linalg.norm(to_point - direction * (to_point @ direction))
        assert off < 1e-6 * np.linalg.norm(to_point) + 1e-6
        # And meets the ground at the key's place.
        hit = pick.ground_point(origin, direction, None, plane_z=float(points[k, 2]))
        assert math.dist(hit[:2], (KEYS[k].x, KEYS[k].y)) < 1e-6


@pytest.mark.parametrize("view", POSES)
def test_a_click_on_empty_ground_picks_nothing(view, motion):
    points = pick.key_points(KEYS, motion)
    pixels = pick.screen_points(view, points, *SIZE)
    # A pixel far from every gizmo, on the ground.
    grid = np.stack(np.meshgrid(np.arange(10, SIZE[0], 20.0), np.arange(10, SIZE[1], 20.0)),
                    axis=-1).reshape(-1, 2)
    far = grid[np.min(np.linalg.norm(grid[:, None] - pixels[None], axis=2), axis=1) > 60][0]
    assert pick.nearest(pixels, *far) is None
    origin, direction = pick.ray(view, *far, *SIZE)
    assert pick.ground_point(origin, direction, None) is not None or direction[2] >= 0


def test_points_behind_the_camera_are_not_on_screen():
    view = View((0.0, 0.0, 2.0), (0.0, 10.0, 2.0))
    px = pick.screen_points(view, np.array([[0.0, -5.0, 2.0], [0.0, 5.0, 2.0]]), *SIZE)
    assert np.isnan(px[0]).all() and np.isfinite(px[1]).all()


def test_a_ray_picks_the_nearest_vehicle_box():
    eye = np.array([0.0, -20.0, 1.0])
    boxes = np.stack([np.eye(4), np.eye(4)])
    boxes[1, :3, 3] = (0.0, 10.0, 0.0)
    low, high = np.full((2, 3), -1.0), np.full((2, 3), 1.0)
    assert pick.pick_box(eye, np.array([0.0, 1.0, 0.0]), boxes, low, high) == 0
    assert pick.pick_box(eye, np.array([1.0, 0.0, 0.0]), boxes, low, high) is None
    side = np.array([5.0, 10.0, 0.0])
    assert pick.pick_box(side, np.array([-1.0, 0.0, 0.0]), boxes, low, high) == 1


def test_box_selection_takes_the_keys_inside():
    pixels = np.array([[10.0, 10.0], [50.0, 60.0], [200.0, 20.0], [np.nan, np.nan]])
    assert pick.in_rect(pixels, (60.0, 70.0), (5.0, 5.0)).tolist() == [True, True, False, False]
