"""Bad input gets the tool's own one-line error, never a traceback, a hang or a huge
allocation: each case below once gave a traceback (issue 16) and is reproduced here."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from realtime.cli import join_axis_values, main
from realtime.errors import RealtimeError
from realtime.model.rig import load_rig
from realtime.model.scene import load_scene
from realtime.model.take import DriverKey, load_take
from realtime.solver import solve
from realtime.terrain import load_terrain

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = ROOT / "scenes" / "default"
SEDAN = DEFAULT / "rigs" / "sedan.rig.toml"


def small_scene(folder: Path, keys: list[dict] | None = None, fps: float = 24.0,
                rig_text: str | None = None) -> Path:
    """One sedan on flat ground: scene.toml, a take and its rig."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scene.toml").write_text('format = 1\nname = "s"\nterrain = "flat"\n'
                                       'take = "t.take.json"\n')
    (folder / "car.rig.toml").write_text(rig_text or SEDAN.read_text().split("[geometry]")[0])
    keys = keys or [{"t": 0, "x": 0, "y": 0, "heading_deg": 0},
                    {"t": 2, "x": 0, "y": 20, "heading_deg": 0}]
    take = {"format": 1, "fps": fps, "tracks": [{"name": "car", "rig": "car.rig.toml",
                                                 "keys": keys}]}
    (folder / "t.take.json").write_text(json.dumps(take))
    return folder


def one_line_error(capsys, argv: list[str]) -> str:
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, f"exit {code}: {err}"
    assert err.startswith("error: ") and "\n" not in err and "Traceback" not in err
    return err


def rig_with(line_old: str, line_new: str) -> str:
    text = SEDAN.read_text().split("[geometry]")[0]
    assert line_old in text
    return text.replace(line_old, line_new)


@pytest.mark.parametrize(("old", "new", "field"), [
    ("pitch_limit_deg = 2.0", "pitch_limit_deg = 60.0", "secondary.pitch_limit_deg"),
    ("damping = 0.6", "damping = 11.0", "secondary.damping"),
    ("wheelbase = 3.05", "wheelbase = 1e300", "dimensions.wheelbase"),
    ("wheelbase = 3.05", "wheelbase = " + "9" * 400, "dimensions.wheelbase"),
    ("max_accel = 4.5", "max_accel = 1e300", "limits.max_accel"),
])
def test_bad_rig_values_name_the_field(tmp_path, capsys, old, new, field):
    folder = small_scene(tmp_path / "s", rig_text=rig_with(old, new))
    err = one_line_error(capsys, ["solve", str(folder)])
    assert "car.rig.toml" in err and field in err


@pytest.mark.parametrize(("keys", "field"), [
    ([{"t": 0, "x": 0, "y": 0, "heading_deg": 0},
      {"t": 1e-300, "x": 0, "y": 1, "heading_deg": 0}], "keys[1].t"),
    ([{"t": 0, "x": 0, "y": 0, "heading_deg": 0},
      {"t": 1e6, "x": 0, "y": 1, "heading_deg": 0}], "keys[1].t"),
    ([{"t": 0, "x": 1e300, "y": 0, "heading_deg": 0}], "keys[0].x"),
    ([{"t": 0, "x": int("9" * 500), "y": 0, "heading_deg": 0}], "keys[0].x"),
])
def test_bad_keys_name_the_field(tmp_path, capsys, keys, field):
    folder = small_scene(tmp_path / "s", keys=keys)
    err = one_line_error(capsys, ["solve", str(folder)])
    assert "t.take.json" in err and field in err


def test_huge_fps_or_duration_is_refused_before_allocation(tmp_path, capsys):
    folder = small_scene(tmp_path / "a", fps=1e6)
    assert "fps" in one_line_error(capsys, ["solve", str(folder)])
    keys = [{"t": 0, "x": 0, "y": 0, "heading_deg": 0},
            {"t": 80000, "x": 0, "y": 1, "heading_deg": 0}]
    folder = small_scene(tmp_path / "b", keys=keys, fps=1000)
    assert "frames" in one_line_error(capsys, ["solve", str(folder)])


@pytest.mark.parametrize("fps", ["nan", "inf", "-1", "0"])
def test_bad_fps_option(tmp_path, capsys, fps):
    folder = small_scene(tmp_path / "s")
    assert "--fps" in one_line_error(capsys, ["solve", str(folder), "--fps", fps])


def test_tiny_pinned_speed_is_a_stop():
    rig = load_rig(SEDAN)
    for keys in ([DriverKey(0, 0, 0, 0, speed_kmh=1e-15), DriverKey(4, 0, 40, 0,
                                                                   speed_kmh=1e-15)],
                 [DriverKey(0, 0, 0, 0), DriverKey(4, 0, 40, 0, speed_kmh=1e-15),
                  DriverKey(8, 0, 80, 0)]):
        motion = solve(rig, keys)
        assert np.isfinite(motion.chassis).all()
        assert np.linalg.norm(motion.chassis[-1, :2, 3] - [keys[-1].x, keys[-1].y]) < 0.05


@pytest.mark.parametrize("keys", [
    [DriverKey(4, 0, 40, 0), DriverKey(0, 0, 0, 0)],
    [DriverKey(0, 0, 0, 0), DriverKey(0, 0, 40, 0)],
    [DriverKey(0, float("nan"), 0, 0), DriverKey(4, 0, 40, 0)],
    [DriverKey(0, 0, 0, 0), DriverKey(1e-300, 0, 0, 0)],
    [DriverKey(0, 1e160, 0, 0), DriverKey(4, 1e160, 40, 0)],
])
def test_api_refuses_keys_it_cannot_honour(keys):
    with pytest.raises(RealtimeError, match="track .*: key"):
        solve(load_rig(SEDAN), keys)


def special_files(tmp_path: Path) -> dict[str, Path]:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    return {"fifo": fifo, "/dev/zero": Path("/dev/zero"), "loop": loop,
            "long": tmp_path / ("x" * 300), "nul": Path(str(tmp_path / "a\0b"))}


@pytest.mark.parametrize("kind", ["fifo", "/dev/zero", "loop", "long", "nul"])
def test_special_paths_never_hang_or_trace(tmp_path, kind):
    path = special_files(tmp_path)[kind]
    for loader in (load_rig, load_take, load_scene, load_terrain):
        target = path if loader is not load_terrain else Path(str(path) + ".npy")
        if kind in ("fifo", "/dev/zero") and loader is load_terrain:
            target = tmp_path / "terrain.npy"
            target.unlink(missing_ok=True)
            os.symlink(path, target)
        with pytest.raises(RealtimeError):
            loader(target)


def test_special_take_through_the_cli_returns(tmp_path):
    folder = small_scene(tmp_path / "s")
    (folder / "t.take.json").unlink()
    os.mkfifo(folder / "t.take.json")
    proc = subprocess.run([sys.executable, str(ROOT / "run.py"), "solve", str(folder)],
                          capture_output=True, text=True, timeout=60,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 2 and "FIFO" in proc.stderr and "Traceback" not in proc.stderr


def test_deep_nesting_is_refused(tmp_path):
    take = tmp_path / "deep.take.json"
    take.write_text("[" * 50000 + "]" * 50000)
    with pytest.raises(RealtimeError, match="nested 50000 levels"):
        load_take(take)
    rig = tmp_path / "deep.rig.toml"
    rig.write_text("a = " + "[" * 50000 + "]" * 50000)
    with pytest.raises(RealtimeError, match="nested"):
        load_rig(rig)


def test_bad_heightfield_files(tmp_path):
    empty_npy, empty_npz = tmp_path / "e.npy", tmp_path / "e.npz"
    empty_npy.write_bytes(b"")
    empty_npz.write_bytes(b"")
    huge = tmp_path / "huge.npy"
    with open(huge, "wb") as f:  # a header declaring 100000 x 100000 floats, no data
        np.lib.format.write_array_header_1_0(
            f, {"descr": "<f8", "fortran_order": False, "shape": (100000, 100000)})
    huge_npz = tmp_path / "huge.npz"
    with zipfile.ZipFile(huge_npz, "w") as z, z.open("heights.npy", "w") as f:
        np.lib.format.write_array_header_1_0(
            f, {"descr": "<f8", "fortran_order": False, "shape": (100000, 100000)})
    steep = tmp_path / "big.npy"
    np.save(steep, np.full((4, 4), 1e300))
    for path, match in [(empty_npy, "cannot read"), (empty_npz, "cannot read"),
                        (huge, "too big"), (huge_npz, "too big"), (steep, "within")]:
        with pytest.raises(RealtimeError, match=match):
            load_terrain(path)
    with pytest.raises(RealtimeError, match="spacing"):
        load_terrain(tmp_path / "big.npy", spacing=1e300)


def test_huge_png_is_refused_from_its_header(tmp_path):
    import struct
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data)))

    png = tmp_path / "big.png"  # a 20000 x 20000 8-bit header and one empty data chunk
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 20000, 20000,
                                                                          8, 0, 0, 0, 0))
                    + chunk(b"IDAT", zlib.compress(b"")) + chunk(b"IEND", b""))
    with pytest.raises(RealtimeError, match="too big"):
        load_terrain(png)


def test_copied_scene_still_opens_with_its_models(tmp_path):
    from realtime.carmodel import load_car_model

    copy = tmp_path / "elsewhere" / "default"
    shutil.copytree(DEFAULT, copy)
    scene = load_scene(copy)
    track = scene.tracks[0]
    model = load_car_model(track.rig, track.model)
    assert len(model.body.faces) > 100  # the real model, not a placeholder


def test_forward_axis_may_be_written_with_a_space():
    assert join_axis_values(["fit", "m.glb", "--forward", "-X", "--up", "+Z"]) == \
        ["fit", "m.glb", "--forward=-X", "--up", "+Z"]
    from realtime.cli import build_parser

    args = build_parser().parse_args(join_axis_values(["fit", "m.glb", "--forward", "-X"]))
    assert args.forward == "-X"


def test_stdout_closed_early_is_quiet(tmp_path):
    """``| true`` closes the pipe before the first line is written (``| head`` would too,
    once its lines are read)."""
    folder = small_scene(tmp_path / "s")
    proc = subprocess.run(
        f"{sys.executable} {ROOT / 'run.py'} solve {folder} | true",
        shell=True, capture_output=True, text=True, timeout=60,
        env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr


def test_solve_out_onto_read_only_folder_is_one_line(tmp_path, capsys):
    folder = small_scene(tmp_path / "s")
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    try:
        err = one_line_error(capsys, ["solve", str(folder), "--out", str(out / "m.csv")])
        assert "not writable" in err or "read-only" in err
        err = one_line_error(capsys, ["solve", str(folder), "--out", "/dev/null"])
        assert "device" in err
    finally:
        out.chmod(0o755)


def test_heightfield_loading_memory_stays_near_the_mesh_size(tmp_path):
    """A 4000 x 4000 heightfield once peaked at 8.3 GB (about 500 bytes a sample); the
    vertices and triangles themselves take 72 bytes a sample."""
    import tracemalloc

    from realtime.terrain.heightfield import HeightField, save_npz

    n = 600
    path = tmp_path / "big.npz"
    heights = np.random.default_rng(0).normal(0, 1, (n, n)).astype(np.float32)
    save_npz(path, HeightField(heights, (0.0, 0.0), (1.0, 1.0), None))
    del heights
    tracemalloc.start()
    try:
        terrain = load_terrain(path)
        _current, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert terrain.heightfield.shape == (n, n)
    assert peak / (n * n) < 150, f"{peak / (n * n):.0f} bytes a sample"


@pytest.mark.parametrize("name", ["\\udcff", "car\\u0000", "a\\nb"])
def test_track_names_that_cannot_be_written_are_refused(tmp_path, name):
    folder = small_scene(tmp_path / "s")
    take = folder / "t.take.json"
    take.write_text(take.read_text().replace('"name": "car"', f'"name": "{name}"'))
    with pytest.raises(RealtimeError, match=r"tracks\[0\]\.name: expected printable text"):
        load_take(take)
