"""Fuzzing (hypothesis): every loader and the solver give a valid object or the tool's own
error, never another exception, a hang or a NaN.

The suite runs the fast profile. The long one (``REALTIME_FUZZ=long python -m pytest
tests/test_fuzz.py``) tries about fifty times as many inputs; see the README.
"""

from __future__ import annotations

import json
import os
import signal
import tomllib
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from realtime.capture.controls import load_controls
from realtime.capture.imports import load_trajectory
from realtime.capture.journal import read_journal
from realtime.errors import RealtimeError
from realtime.fit.loading import load_geometry
from realtime.model.rig import Dimensions, load_rig, rig_from_dict
from realtime.model.scene import load_scene
from realtime.model.take import DriverKey, load_take
from realtime.solver import solve
from realtime.terrain import Terrain, load_terrain
from realtime.terrain.heightfield import HeightField

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = ROOT / "scenes" / "default"
PROFILE = os.environ.get("REALTIME_FUZZ", "fast")
SCALE = 50 if PROFILE == "long" else 1
COMMON = dict(deadline=None, derandomize=PROFILE != "long", database=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture,
                                     HealthCheck.too_slow])
HANG_SECONDS = 20


@contextmanager
def no_hang():
    """Fail (rather than wait forever) when one call takes longer than HANG_SECONDS."""
    def alarm(signum, frame):
        raise TimeoutError(f"no answer in {HANG_SECONDS} s")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(HANG_SECONDS)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def valid_or_own_error(loader, path):
    """Call ``loader(path)``: a result or a RealtimeError; anything else fails the test."""
    with no_hang():
        try:
            return loader(path)
        except RealtimeError as exc:
            assert str(exc) and "\n" not in str(exc).strip()
            return None


def _sample_files(tmp: Path) -> dict[str, tuple[object, bytes]]:
    import io

    from PIL import Image

    hf = io.BytesIO()
    np.save(hf, np.linspace(0, 3, 16).reshape(4, 4))
    png = io.BytesIO()
    Image.fromarray(np.arange(64, dtype=np.uint8).reshape(8, 8)).save(png, format="PNG")
    npz = io.BytesIO()
    np.savez(npz, heights=np.zeros((4, 4)), origin=np.zeros(2), spacing=np.ones(2))
    return {
        "rig.toml": (load_rig, (DEFAULT / "rigs" / "sedan.rig.toml").read_bytes()),
        "take.json": (load_take, _small_take_bytes()),
        "controls.csv": (load_controls, b"t,throttle,brake,steer,handbrake,reverse\n"
                         b"0,1,0,0,0,0\n1,0.5,0,0.2,0,0\n2,0,1,0,0,0\n"),
        "trajectory.csv": (load_trajectory, b"t,x,y\n0,0,0\n1,5,0\n2,10,1\n3,15,3\n"),
        "track.gpx": (load_trajectory, b'<?xml version="1.0"?><gpx><trk><trkseg>'
                      b'<trkpt lat="48.1" lon="11.5"><time>2024-01-01T00:00:00Z</time></trkpt>'
                      b'<trkpt lat="48.1001" lon="11.5001"><time>2024-01-01T00:00:02Z</time>'
                      b'</trkpt></trkseg></trk></gpx>'),
        "terrain.npy": (load_terrain, hf.getvalue()),
        "terrain.npz": (load_terrain, npz.getvalue()),
        "terrain.png": (load_terrain, png.getvalue()),
        "terrain.obj": (load_terrain,
                        b"v 0 0 0\nv 10 0 0\nv 0 10 0\nv 10 10 1\nf 1 2 3\nf 2 4 3\n"),
        "journal.jsonl": (read_journal, _journal_bytes()),
        "model.obj": (load_geometry, b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
        "t.take.json.autosave": (_read_autosave, _autosave_bytes()),
        "farm/job.json": (_load_job, _job_bytes()),
        "manifest/frame_00000.json": (_check_frame, _entry_bytes()),
    }


# -- the capture, editing and farm files, each written by the code that writes it -----------

def _demo_document():
    from realtime.app.edit import Document
    from realtime.model.take import load_take

    take = load_take(DEFAULT / "demo.take.json")
    files = tuple(str((DEFAULT / t.rig).resolve()) for t in take.tracks)
    return Document(take, tuple(load_rig(f) for f in files), files)


def _small_take() -> object:
    """Two tracks of the demo take, the first with a recorded take beside its keys."""
    from realtime.model.take import Take

    take = DOC.take
    first = take.tracks[0]
    recorded = first.add_take([replace(k, t=k.t + 0.5) for k in first.keys[:3]], "drive")
    return Take(take.fps, (recorded, take.tracks[1]))


def _small_take_bytes() -> bytes:
    from realtime.model.take import take_to_dict

    return json.dumps(take_to_dict(_small_take()), indent=1).encode()


def _journal_bytes() -> bytes:
    import tempfile

    from realtime.capture.journal import JournalHeader, JournalWriter

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "t.take.json.journal"
        writer = JournalWriter(path, JournalHeader("car", "car.rig.toml", 1.0, 4.0, False,
                                                   "2026-01-01T00:00:00", {"fps": 24.0}),
                               flush_interval=0.1)
        for i in range(12):
            writer.append(1.0 + i / 24, i * 0.5, 0.1 * i, 0.01 * i, 12.0, i % 3)
        writer.close()
        return path.read_bytes()


def _autosave_bytes() -> bytes:
    import tempfile

    from realtime.app.edit import move_keys, write_autosave

    moved = move_keys(DOC, 0, [1], 2.0, -1.0).apply(DOC)
    with tempfile.TemporaryDirectory() as tmp:
        return write_autosave(moved, Path(tmp) / "t.take.json").read_bytes()


def _read_autosave(path: Path):
    from realtime.app.edit import read_autosave

    return read_autosave(path.with_name(path.name.removesuffix(".autosave")), DOC)


def _job_bytes() -> bytes:
    import tempfile

    from realtime.farm.job import Job, Submission
    from realtime.farm.plan import FarmPlan

    with tempfile.TemporaryDirectory() as tmp:
        plan = FarmPlan(scene=str(DEFAULT), kind="render", first=0, last=47, chunk_size=12,
                        out=tmp)
        job = Job(plan, "slurm", "fuzz", 1, [Submission("17", [0, 1, 2, 3])])
        return job.save().read_bytes()


def _load_job(path: Path):
    from realtime.farm.job import load_job

    job = load_job(path.parent.parent)
    with no_hang():
        _ = job.plan.chunks  # what every farm command does next
    return job


FRAME = b"\x89PNG not really"
FRAME_KEY = "k" * 64


def _entry_bytes() -> bytes:
    from realtime.farm.manifest import sha256_bytes

    return json.dumps({"format": 1, "frame": 0, "file": "frame_00000.png",
                       "size": len(FRAME), "sha256": sha256_bytes(FRAME),
                       "key": FRAME_KEY}).encode()


def _check_frame(path: Path):
    """A manifest entry is judged, never trusted: any bytes give a frame state."""
    from realtime.farm.manifest import FrameStore

    folder = path.parent.parent
    (folder / "frame_00000.png").write_bytes(FRAME)
    state = FrameStore(folder, FRAME_KEY).check(0)
    assert state.state in ("complete", "missing", "unrecorded", "stale", "damaged")
    return state


DOC = _demo_document()
SAMPLES = _sample_files(Path("."))
edits = st.lists(st.tuples(st.integers(0, 1 << 20), st.integers(0, 255)), max_size=8)


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_each_sample_is_a_file_its_loader_accepts(tmp_path, name):
    """Mutations start from a valid file, so the fuzz reaches past the first check."""
    loader, good = SAMPLES[name]
    path = tmp_path / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(good)
    result = loader(path)
    assert result is not None
    if name.startswith("manifest/"):
        assert result.complete, result


@pytest.mark.parametrize("name", sorted(SAMPLES))
@settings(max_examples=25 * SCALE, **COMMON)
@given(edits=edits, cut=st.integers(0, 1 << 20), junk=st.binary(max_size=64))
def test_loaders_survive_mutated_files(tmp_path, name, edits, cut, junk):
    loader, good = SAMPLES[name]
    data = bytearray(good)
    for pos, byte in edits:
        data[pos % len(data)] = byte
    data = bytes(data[: max(1, cut % (len(data) + 1))]) + junk
    path = tmp_path / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    valid_or_own_error(loader, path)


@pytest.mark.parametrize("name", sorted(SAMPLES))
@settings(max_examples=10 * SCALE, **COMMON)
@given(data=st.binary(max_size=512))
def test_loaders_survive_random_bytes(tmp_path, name, data):
    path = tmp_path / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    valid_or_own_error(SAMPLES[name][0], path)


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner,
                                                                max_size=4),
    max_leaves=12)
numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**30, 10**30),
                    st.sampled_from([0, -1, 1e-300, 1e300, 45.0001, 10.0, 1e6]))


@settings(max_examples=40 * SCALE, **COMMON)
@given(field=st.sampled_from(["t", "x", "y", "heading_deg", "speed_kmh", "tan_in", "reverse"]),
       value=numbers | json_values, fps=numbers)
def test_take_with_wrong_values(tmp_path, field, value, fps):
    take = json.loads((DEFAULT / "demo.take.json").read_text())
    take["fps"] = fps
    take["tracks"][0]["keys"][1][field] = value
    path = tmp_path / "t.take.json"
    try:
        path.write_text(json.dumps(take))
    except ValueError:  # json cannot write it; the loader never sees it
        return
    valid_or_own_error(load_take, path)


@settings(max_examples=40 * SCALE, **COMMON)
@given(where=st.sampled_from(["job", "plan", "submission", "autosave", "journal", "entry"]),
       key=st.sampled_from(["format", "manager", "name", "retries", "plan", "submissions",
                            "frames", "chunk_size", "out", "options", "job_id", "indices",
                            "saved_at", "take", "rigs", "track", "rig", "start", "punch_out",
                            "settings", "frame", "size", "sha256", "key", "file"])
       | st.text(max_size=4),
       value=numbers | json_values)
def test_capture_edit_and_farm_files_with_wrong_values(tmp_path, where, key, value):
    """Structurally valid files (autosave, journal header, farm job, manifest entry) with
    one field of the wrong kind, size or sign."""
    name, part = {"job": ("farm/job.json", ()), "plan": ("farm/job.json", ("plan",)),
                  "submission": ("farm/job.json", ("submissions", 0)),
                  "autosave": ("t.take.json.autosave", ()), "journal": ("journal.jsonl", ()),
                  "entry": ("manifest/frame_00000.json", ())}[where]
    loader, good = SAMPLES[name]
    lines = good.decode().splitlines()
    data = json.loads(lines[0] if where == "journal" else good)
    target = data
    for step in part:
        target = target[step]
    target[key] = value
    try:
        text = json.dumps(data)
    except ValueError:
        return
    if where == "journal":
        text = "\n".join([text, *lines[1:]]) + "\n"
    path = tmp_path / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    valid_or_own_error(loader, path)


SEDAN = tomllib.loads((DEFAULT / "rigs" / "sedan.rig.toml").read_text())


@settings(max_examples=40 * SCALE, **COMMON)
@given(section=st.sampled_from(["dimensions", "limits", "secondary"]), key=st.text(max_size=4)
       | st.sampled_from(["wheelbase", "track_front", "max_accel", "damping",
                          "pitch_limit_deg", "turning_circle", "frequency"]),
       value=numbers | json_values)
def test_rig_with_wrong_values(section, key, value):
    data = json.loads(json.dumps(SEDAN))
    data[section][key] = value
    with no_hang():
        try:
            rig_from_dict(data, "fuzz.rig.toml")
        except RealtimeError:
            pass


def test_scene_copy_with_broken_parts_never_traces(tmp_path):
    import shutil

    for i, (name, text) in enumerate([("scene.toml", "format = 1\nterrain = 5"),
                                      ("demo.take.json", "{\"format\": 1, \"tracks\": [{}]}"),
                                      ("rigs/sedan.rig.toml", "format = 1\n[dimensions]\nx=1")]):
        folder = tmp_path / f"s{i}"
        shutil.copytree(DEFAULT, folder)
        (folder / name).write_text(text)
        valid_or_own_error(load_scene, folder)


BASE_RIG = load_rig(DEFAULT / "rigs" / "sedan.rig.toml")
rigs = st.builds(
    lambda wb, tr, r, travel, speed: replace(
        BASE_RIG, geometry=None,
        dimensions=replace(BASE_RIG.dimensions, wheelbase=wb, track_front=tr, track_rear=tr,
                           wheel_radius_front=r, wheel_radius_rear=r, suspension_travel=travel),
        limits=replace(BASE_RIG.limits, max_speed_kmh=speed, turning_circle=None,
                       max_steer_deg=35.0)),
    st.floats(0.05, 20.0), st.floats(0.2, 8.0), st.floats(0.05, 1.5), st.floats(0.01, 1.0),
    st.floats(5.0, 600.0))


@st.composite
def key_lists(draw):
    n = draw(st.integers(1, 5))
    gaps = draw(st.lists(st.floats(0.001, 3.0), min_size=n, max_size=n))
    times = np.cumsum([0.0, *gaps[1:]])
    far = draw(st.sampled_from([1.0, 1e3, 1e6]))
    keys = []
    for t in times:
        keys.append(DriverKey(
            t=float(t), x=draw(st.floats(-far, far)), y=draw(st.floats(-far, far)),
            heading_deg=draw(st.floats(-720, 720)),
            tan_in=draw(st.none() | st.floats(0.01, 100.0)),
            tan_out=draw(st.none() | st.floats(0.01, 100.0)),
            reverse=draw(st.booleans()),
            speed_kmh=draw(st.none() | st.floats(0.0, 300.0) | st.just(1e-15))))
    return keys


@st.composite
def terrains(draw):
    kind = draw(st.sampled_from(["flat", "noise", "ridges", "cliff"]))
    if kind == "flat":
        return None
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = 41
    amp = draw(st.floats(0.1, 80.0))
    if kind == "noise":
        h = rng.normal(0, amp, (n, n))
    elif kind == "ridges":
        h = amp * (np.indices((n, n))[1] % 2)
    else:
        h = np.where(np.indices((n, n))[1] > n // 2, amp, 0.0)
    spacing = draw(st.floats(0.2, 5.0))
    half = spacing * (n - 1) / 2
    return Terrain.from_heightfield(HeightField(h, (-half, -half), (spacing, spacing), None),
                                    "fuzz")


def _run_solve(rig, keys, terrain, fps):
    with no_hang():
        try:
            motion = solve(rig, keys, terrain=terrain, fps=fps)
        except RealtimeError:
            event("refused by the tool's own error")
            return
        except ValueError as exc:  # a rig the turning-circle check refuses
            assert "turning circle" in str(exc) or "steer" in str(exc), exc
            event("rig refused")
            return
    event("solved")
    for name in ("chassis", "body", "wheels", "speed", "suspension", "secondary", "contact"):
        assert np.isfinite(getattr(motion, name)).all(), f"NaN in {name}"


@settings(max_examples=30 * SCALE, **COMMON)
@given(rig=rigs, keys=key_lists(), terrain=terrains(), fps=st.sampled_from([12.0, 24.0, 30.0]))
def test_solver_random_cases(rig, keys, terrain, fps):
    if max(k.t for k in keys) * fps > 200:  # keep the fast profile fast
        keys = [replace(k, t=k.t * 200 / (fps * max(k.t for k in keys))) for k in keys]
        keys = [k for i, k in enumerate(keys) if i == 0 or k.t - keys[i - 1].t >= 0.001]
    _run_solve(rig, keys, terrain, fps)


def test_steep_noisy_ground_and_extreme_rigs_stay_finite():
    """Once NaN (issue 16): height jumps of tens of metres between grid points, and a tiny
    wheelbase under a very wide track."""
    rng = np.random.default_rng(1)
    keys = [DriverKey(0, 0, -40, 0, speed_kmh=50), DriverKey(4, 0, 0, 0),
            DriverKey(8, 20, 30, -60)]
    ground = Terrain.from_heightfield(
        HeightField(rng.normal(0, 80, (101, 101)), (-50.0, -50.0), (1.0, 1.0), None), "noise")
    for wheelbase, track in ((3.05, 1.6), (0.05, 5.0), (0.2, 10.0)):
        dims: Dimensions = replace(BASE_RIG.dimensions, wheelbase=wheelbase,
                                   track_front=track, track_rear=track)
        rig = replace(BASE_RIG, dimensions=dims, geometry=None)
        motion = solve(rig, keys, terrain=ground)
        for name in ("chassis", "body", "wheels", "suspension"):
            assert np.isfinite(getattr(motion, name)).all(), (wheelbase, track, name)
        up = motion.chassis[:, :3, 2]
        assert (up[:, 2] > 0.17 - 1e-9).all()  # never tipped past 80 degrees
