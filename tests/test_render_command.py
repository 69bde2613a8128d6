"""``run.py render``: chunks render the same frames as a full run; bad input says what to do."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from realtime.commands.render import render_scene
from realtime.errors import RealtimeError
from realtime.model.frame_range import parse_frame_range
from tests.render_scenes import REPO, straight_scene


@pytest.fixture(scope="module")
def scene_dir(tmp_path_factory):
    return straight_scene(tmp_path_factory.mktemp("cmd"))


def test_chunks_match_a_longer_run(scene_dir, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    render_scene(scene_dir, "10-12", a, "160x90", "follow:car", samples=2)
    render_scene(scene_dir, "12-12", b, "160x90", "follow:car", samples=2)
    assert sorted(p.name for p in a.glob("*.png")) == [f"frame_000{n}.png" for n in (10, 11, 12)]
    one = np.asarray(Image.open(a / "frame_00012.png"))
    other = np.asarray(Image.open(b / "frame_00012.png"))
    assert one.shape == (90, 160, 3) and one.std() > 5
    assert np.array_equal(one, other), "a chunk rendered alone differs from the full run"
    assert not np.array_equal(one, np.asarray(Image.open(a / "frame_00010.png")))


def test_video_playblast(scene_dir, tmp_path):
    video = tmp_path / "blast.mp4"
    summary = render_scene(scene_dir, "0-5", None, "160x90", "overview", video=video, samples=0)
    assert summary["frames"] == 6
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(video))
    meta = next(reader)
    assert tuple(meta["size"]) == (160, 90)
    assert sum(1 for _ in reader) == 6


@pytest.mark.parametrize(("text", "message"), [
    ("5-2", "first frame 5 is after the last 2"),
    ("0-9999", "outside the take's frames 0-96"),
    ("-3", "expected A-B"),
    ("a-b", "expected A-B"),
])
def test_bad_frame_ranges(text, message):
    with pytest.raises(RealtimeError, match=message):
        parse_frame_range(text, 97)


def test_bad_size_scene_and_camera(scene_dir, tmp_path):
    with pytest.raises(RealtimeError, match="expected WIDTHxHEIGHT"):
        render_scene(scene_dir, "0", tmp_path, "160by90")
    with pytest.raises(RealtimeError, match="out of range"):
        render_scene(scene_dir, "0", tmp_path, "0x90")
    with pytest.raises(RealtimeError, match="scene not found"):
        render_scene(tmp_path / "nowhere", "0", tmp_path, "160x90")
    with pytest.raises(RealtimeError, match="no camera 'side'"):
        render_scene(scene_dir, "0", tmp_path / "c", "160x90", "side")
    with pytest.raises(RealtimeError, match="even width and height"):
        render_scene(scene_dir, "0", None, "161x90", video=tmp_path / "x.mp4")


def test_command_line_reports_one_clear_line(scene_dir, tmp_path):
    proc = subprocess.run(
        [sys.executable, str(REPO / "run.py"), "render", str(scene_dir), "--frames", "3-1",
         "--out", str(tmp_path)], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith("error: --frames '3-1'")
