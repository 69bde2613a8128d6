"""Capture: recording takes (punch-in, journal, recovery), the record/keyfit commands and
their input files."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from realtime.capture import scripted
from realtime.capture.controls import DriverInput, controls_to_csv, parse_controls
from realtime.capture.drive import LiveVehicle
from realtime.capture.imports import parse_trajectory_csv, read_gpx, smooth
from realtime.capture.journal import journal_path, read_journal
from realtime.capture.keyfit import Samples, fit_keys
from realtime.capture.recording import Recording, RecordSettings, recover_recording
from realtime.errors import FileFormatError
from realtime.model.rig import load_rig
from realtime.model.take import DriverKey, Take, Track, load_take, save_take
from realtime.solver import solve

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "scenes" / "default" / "rigs" / "sedan.rig.toml"


def run_py(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "run.py"), *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


def write_take(folder: Path, keys: tuple[DriverKey, ...]) -> Path:
    path = folder / "shot.take.json"
    rel = os.path.relpath(RIG, folder)
    save_take(Take(24.0, (Track("sedan", rel, keys),)), path)
    return path


def test_punch_in_keeps_every_key_outside_its_range(tmp_path):
    rig = load_rig(RIG)
    old = (DriverKey(0, 0, 0), DriverKey(4, 0, 40, speed_kmh=36), DriverKey(8, 0, 80, 0.0,
           speed_kmh=36), DriverKey(12, 0, 120, 0.0, speed_kmh=36), DriverKey(16, 0, 150))
    take_path = write_take(tmp_path, old)
    take = load_take(take_path)
    motion = solve(rig, old, fps=24)
    car = LiveVehicle.from_motion(rig, motion, 4 * 24)
    rec = Recording(take_path, "sedan", take.tracks[0].rig, car, 4.0, punch_out=11.0,
                    settings=RecordSettings(countdown=0))
    for i in range(int(6.0 / scripted.STEP)):
        rec.step(DriverInput(throttle=0.1, steer=0.2 if i < 300 else -0.2),
                 scripted.STEP)
        rec.frame()
    result = rec.finish(take).tracks[0]
    rec.saved()
    assert not journal_path(take_path).exists()
    kept_before = [k for k in result.keys if k.t < 4.0]
    kept_after = [k for k in result.keys if k.t > 11.0]
    assert kept_before == [k for k in old if k.t < 4.0]
    assert kept_after == [k for k in old if k.t > 11.0]
    assert result.active_take == 2 and result.takes[0].keys == old
    assert result.takes[1].source == "punch-in"
    # The join at the punch-in is smooth: the drive starts from the solved state there.
    new = solve(rig, result.keys, fps=24)
    jump = np.abs(np.diff(new.speed[90:110]))
    assert jump.max() < 0.5


def test_recording_journal_recovers_the_drive(tmp_path):
    rig = load_rig(RIG)
    take_path = write_take(tmp_path, (DriverKey(0, 0, 0), DriverKey(2, 0, 0)))
    take = load_take(take_path)
    car = LiveVehicle(rig, (0, 0, 0))
    rec = Recording(take_path, "sedan", take.tracks[0].rig, car, 0.0)
    controls = scripted.slalom().controls
    for i in range(int(8.0 / scripted.STEP)):
        rec.step(controls.at(i * scripted.STEP), scripted.STEP)
    # No finish: the program "crashed". At most the last half second is unflushed.
    journal = read_journal(journal_path(take_path))
    assert journal.samples[-1, 0] >= car.time - 0.51
    rec.journal._file.close()
    recovered = recover_recording(take_path)
    track = load_take(take_path).tracks[0]
    assert track.takes[-1].source == "recovered" and track.active_take == 2
    assert track.keys[-1].t >= car.time - 0.51
    assert recovered.keys == len(track.keys)
    assert not journal_path(take_path).exists()


def test_sigkill_while_recording_loses_at_most_a_second(tmp_path):
    scene = tmp_path / "scene"
    scene.mkdir()
    (scene / "scene.toml").write_text('format = 1\nterrain = "flat"\ntake = "shot.take.json"\n')
    write_take(scene, (DriverKey(0, 0, 0), DriverKey(2, 0, 0)))
    controls = tmp_path / "drive.csv"
    controls.write_text(controls_to_csv(scripted.hills_drive(40).controls))
    out = scene / "shot.take.json"
    proc = subprocess.Popen(
        [sys.executable, str(ROOT / "run.py"), "record", str(scene), "--vehicle", "sedan",
         "--controls", str(controls), "--out", str(out), "--realtime"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # Wait until the drive has started (the journal exists), then drive for a while.
    deadline = time.monotonic() + 120
    while not journal_path(out).exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert journal_path(out).exists(), proc.stderr.read() if proc.poll() else "no journal"
    started = time.monotonic()
    time.sleep(3.0)
    proc.send_signal(signal.SIGKILL)
    driven = time.monotonic() - started
    proc.wait()
    result = run_py("recover", str(scene))
    assert result.returncode == 0, result.stderr
    track = load_take(out).tracks[0]
    assert track.takes[-1].source == "recovered"
    assert track.keys[-1].t >= driven - 1.0 - 0.3  # 0.3 s for process start-up jitter


def test_record_command_writes_a_take_that_solves_to_the_drive(tmp_path):
    controls = tmp_path / "drive.csv"
    controls.write_text(controls_to_csv(scripted.slalom().controls))
    out = tmp_path / "recorded.take.json"
    result = run_py("record", str(ROOT / "scenes" / "default"), "--vehicle", "sedan",
                    "--controls", str(controls), "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert "keys" in result.stdout and "max error" in result.stdout
    take = load_take(out)
    sedan = take.track("sedan")
    assert [r.source for r in sedan.takes] == ["hand", "drive"]
    assert (out.parent / sedan.rig).resolve() == (ROOT / "scenes/default/rigs/sedan.rig.toml")
    # Every other track is untouched.
    original = load_take(ROOT / "scenes" / "default" / "demo.take.json")
    for tr in original.tracks:
        if tr.name != "sedan":
            assert take.track(tr.name).keys == tr.keys


def test_keyfit_command_from_csv_and_its_take_solves_as_a_scene(tmp_path):
    rig = load_rig(RIG)
    traj = scripted.replay(rig, scripted.hairpin().controls)
    rows = ["t,x,y,heading_deg"] + [f"{t:.6f},{x:.6f},{y:.6f},{math.degrees(p):.6f}"
                                    for t, x, y, p in zip(traj.time, traj.x, traj.y, traj.psi,
                                                          strict=True)]
    csv_path = tmp_path / "hairpin.csv"
    csv_path.write_text("\n".join(rows) + "\n")
    out = tmp_path / "fit.take.json"
    result = run_py("keyfit", str(csv_path), "--rig", str(RIG), "--out", str(out),
                    "--no-smooth")
    assert result.returncode == 0, result.stderr
    assert "re-solve: max position error" in result.stdout
    (tmp_path / "scene.toml").write_text('format = 1\nterrain = "flat"\n'
                                         'take = "fit.take.json"\n')
    solved = run_py("solve", str(tmp_path))
    assert solved.returncode == 0, solved.stderr


def _gpx(lat: np.ndarray, lon: np.ndarray, t: np.ndarray) -> str:
    from datetime import UTC, datetime, timedelta

    start = datetime(2026, 5, 1, 12, 0, 0, tzinfo=UTC)
    points = "".join(
        f'<trkpt lat="{a:.8f}" lon="{o:.8f}"><time>'
        f"{(start + timedelta(seconds=float(s))).strftime('%Y-%m-%dT%H:%M:%S.%fZ')}</time></trkpt>"
        for a, o, s in zip(lat, lon, t, strict=True))
    return ('<?xml version="1.0"?><gpx version="1.1" creator="test" '
            'xmlns="http://www.topografix.com/GPX/1/1"><trk><trkseg>'
            f"{points}</trkseg></trk></gpx>")


def test_noisy_gpx_track_is_smoothed_projected_and_fitted():
    from pyproj import Transformer

    rig = load_rig(RIG)
    traj = scripted.replay(rig, scripted.slalom().controls)
    every = slice(None, None, 12)  # 10 Hz GPS
    t, x, y = traj.time[every], traj.x[every], traj.y[every]
    rng = np.random.default_rng(3)
    noisy_x, noisy_y = x + rng.normal(0, 0.3, len(x)), y + rng.normal(0, 0.3, len(y))
    lat0, lon0 = 48.1, 11.5
    proj = f"+proj=tmerc +lat_0={lat0} +lon_0={lon0} +k=1 +ellps=WGS84 +units=m"
    back = Transformer.from_crs(proj, "EPSG:4326", always_xy=True)
    lon, lat = back.transform(noisy_x, noisy_y)
    imported = read_gpx(_gpx(np.asarray(lat), np.asarray(lon), t - t[0]), "drive.gpx")
    assert imported.georeference["projection"].startswith("+proj=tmerc")
    raw = imported.samples
    # Positions come back in metres relative to the first point.
    assert np.allclose(raw.x, noisy_x - noisy_x[0], atol=0.05)
    smoothed = smooth(raw)
    truth_x = np.interp(smoothed.time, t - t[0], x - noisy_x[0])
    truth_y = np.interp(smoothed.time, t - t[0], y - noisy_y[0])
    assert np.max(np.hypot(smoothed.x - truth_x, smoothed.y - truth_y)) < 0.5
    keys = fit_keys(smoothed, rig)
    assert 3 <= len(keys) < len(smoothed.time) / 10


@pytest.mark.parametrize(("text", "where"), [
    ("t,throttle,brake\n0,1,0\n", "line 1"),
    ("t,throttle,brake,steer,handbrake,reverse\n0,1,0,0,0,0\n1,2,0,0,0,0\n",
     "line 3: throttle"),
    ("t,throttle,brake,steer,handbrake,reverse\n0,1,0,0,0,0\n0,0,0,0,0,0\n", "line 3: t"),
    ("t,throttle,brake,steer,handbrake,reverse\n0,1,0,x,0,0\n", "line 2: steer"),
    ("t,throttle,brake,steer,handbrake,reverse\n0,1,0,0,0\n", "line 2"),
])
def test_malformed_controls_name_the_file_and_line(text, where):
    with pytest.raises(FileFormatError) as info:
        parse_controls(text, "drive.csv")
    assert str(info.value).startswith(f"drive.csv: {where}")


@pytest.mark.parametrize(("text", "where"), [
    ("time,x,y\n0,0,0\n1,1,1\n", "line 1"),
    ("t,x,y\n0,0,0\n1,nan,1\n", "line 3: x"),
    ("t,x,y\n0,0,0\n0,1,1\n", "line 3: t"),
    ("t,x,y\n0,0,0\n", "line 2"),
])
def test_malformed_trajectories_name_the_file_and_line(text, where):
    with pytest.raises(FileFormatError) as info:
        parse_trajectory_csv(text, "path.csv")
    assert str(info.value).startswith(f"path.csv: {where}")


def test_gpx_without_times_is_refused():
    text = _gpx(np.array([48.0, 48.001]), np.array([11.0, 11.0]), np.array([0.0, 1.0]))
    text = text.replace("<time>", "<!--").replace("</time>", "-->")
    with pytest.raises(FileFormatError, match="no <time>"):
        read_gpx(text, "x.gpx")


def test_commands_report_bad_files_in_one_line(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x,y\n0,0,0\nzero,1,1\n")
    result = run_py("keyfit", str(bad), "--rig", str(RIG), "--out",
                    str(tmp_path / "x.take.json"))
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [f"error: {bad}: line 3: t: expected a "
                                                  "number, got 'zero'"]
    assert not (tmp_path / "x.take.json").exists()


def test_samples_from_a_live_drive_match_its_trajectory():
    rig = load_rig(RIG)
    traj = scripted.replay(rig, scripted.stop_and_go().controls)
    samples = Samples.from_trajectory(traj)
    assert np.array_equal(samples.x, traj.x) and np.array_equal(samples.limit_flags,
                                                                traj.limit_flags)


def test_record_session_counts_down_then_records_a_new_take(tmp_path):
    from realtime.capture.session import Phase, RecordSession, Target

    rig = load_rig(RIG)
    keys = (DriverKey(0, 0, 0), DriverKey(6, 0, 60, speed_kmh=36), DriverKey(10, 0, 90))
    take_path = write_take(tmp_path, keys)
    take = load_take(take_path)
    motion = solve(rig, keys, fps=24)
    session = RecordSession(take_path, RecordSettings(countdown=2.0, time_scale=0.5))
    jump = session.arm(Target("sedan", rig, take.tracks[0].rig, motion), 3.0)
    assert jump == pytest.approx(1.0) and session.phase is Phase.COUNTDOWN
    playhead = jump
    started_at = None
    while playhead < 3.0 + 4.0:
        if session.update(playhead):
            started_at = playhead
            assert session.car.speed == pytest.approx(motion.speed[72])
        assert "REC sedan" in session.status(playhead)
        for _ in range(2):  # two fixed steps per drawn frame, slowed down
            session.step(DriverInput(throttle=0.3), scripted.STEP * session.time_scale)
            playhead += scripted.STEP * session.time_scale
        session.frame()
    assert started_at == pytest.approx(3.0, abs=0.01)
    assert journal_path(take_path).exists()
    result = session.stop(take)
    save_take(result, take_path)
    session.saved()
    assert not journal_path(take_path).exists()
    track = load_take(take_path).tracks[0]
    assert track.active_take == 2 and track.takes[0].keys == keys
    # Keys land at true take time: 4 s of take time were recorded after the start.
    assert track.keys[0] == keys[0] and track.keys[-1].t == pytest.approx(7.0, abs=0.02)
    assert session.stop(take) is None  # idle: nothing to stop
