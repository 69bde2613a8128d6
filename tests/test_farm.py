"""Farm: chunk plans, resumable atomic frames, OpenCue specs, OpenJD runs and Slurm arrays.

Everything runs for real: renders through EGL in subprocesses, SIGKILL at random moments,
OpenCue's own serialiser, the ``openjd`` CLI, and a private single-node Slurm cluster
(skipped, saying why, where Slurm cannot start).
"""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from PIL import Image

from realtime.commands.render import render_scene
from realtime.errors import RealtimeError
from realtime.farm.manifest import FrameStore, frame_name
from realtime.farm.plan import make_plan, plan_chunks
from tests.render_scenes import REPO, straight_scene

SIZE = "160x90"
DEFAULT_SCENE = REPO / "scenes" / "default"
ENV = {**os.environ, "PYTHONPATH": str(REPO)}


def run_py(*args: str, timeout: float = 300, env: dict | None = None):
    return subprocess.run([sys.executable, str(REPO / "run.py"), *args], capture_output=True,
                          text=True, cwd=REPO, timeout=timeout, env=env or ENV)


@pytest.fixture(scope="module")
def scene_dir(tmp_path_factory):
    return straight_scene(tmp_path_factory.mktemp("farm_scene"))


@pytest.fixture(scope="module")
def reference(scene_dir, tmp_path_factory):
    """A single-machine render of frames 0-11 (bytes per frame)."""
    out = tmp_path_factory.mktemp("reference")
    render_scene(scene_dir, "0-11", out, SIZE, "above", samples=2)
    return {f: (out / frame_name(f)).read_bytes() for f in range(12)}


# -- plans ----------------------------------------------------------------------------------

def test_chunks_cover_the_range_once_in_order():
    for first, last, size in [(0, 96, 24), (5, 5, 3), (10, 40, 7), (0, 3, 10)]:
        chunks = plan_chunks(first, last, size)
        frames = [f for c in chunks for f in c.frames]
        assert frames == list(range(first, last + 1))
        assert all(len(c.frames) == size for c in chunks[:-1])
        assert 1 <= len(chunks[-1].frames) <= size
        assert [c.index for c in chunks] == list(range(len(chunks)))
    with pytest.raises(RealtimeError, match="--chunk 0"):
        plan_chunks(0, 10, 0)


def test_plan_command_prints_json_and_writes_nothing(tmp_path):
    out = tmp_path / "never"
    proc = run_py("farm", "plan", str(DEFAULT_SCENE), "--frames", "0-96", "--chunk", "25",
                  "--out", str(out), "--json", "--size", SIZE)
    assert proc.returncode == 0, proc.stderr
    plan = json.loads(proc.stdout)
    assert [(c["first"], c["last"]) for c in plan["chunks"]] == [
        (0, 24), (25, 49), (50, 74), (75, 96)]
    command = plan["chunks"][3]["command"]
    assert command[2:6] == ["render", str(DEFAULT_SCENE), "--frames", "75-96"]
    assert "--skip-complete" in command and command[-2:] == ["--size", SIZE]
    assert not out.exists(), "planning must have no side effects"
    bad = run_py("farm", "plan", str(DEFAULT_SCENE), "--frames", "0-9999", "--chunk", "5")
    assert bad.returncode == 2 and "outside the take's frames" in bad.stderr


def test_plan_defaults_to_the_range_a_render_writes(tmp_path):
    """Without --frames a farm job covers what ``render`` writes: on until every vehicle rests,
    which for the default scene runs past the take's last key."""
    from realtime.model.scene import load_scene
    from realtime.solver.scene import solve_scene

    scene = load_scene(DEFAULT_SCENE)
    rendered = max(m.frame_count for m in solve_scene(scene))
    assert rendered > scene.frame_count, "the default scene's sedan runs on past its last key"
    plan = make_plan(DEFAULT_SCENE, None, 100, tmp_path / "frames")
    assert (plan.first, plan.last) == (0, rendered - 1)


# -- atomic, resumable frames -----------------------------------------------------------------

def _final_frames_are_whole(out: Path) -> None:
    for png in out.glob("frame_*.png"):
        with Image.open(png) as image:
            image.load()  # a truncated PNG raises here


def test_killed_renders_resume_to_complete_frames(scene_dir, reference, tmp_path):
    out = tmp_path / "frames"
    rng = random.Random(18)
    args = ["render", str(scene_dir), "--frames", "0-11", "--out", str(out), "--size", SIZE,
            "--camera", "above", "--samples", "2", "--skip-complete"]
    kills = 0
    for _ in range(4):
        # kill after a random number of written frames plus a random delay, so the kill
        # lands anywhere: between frames, inside a PNG write, between a frame and its entry
        after = rng.randrange(0, 6)
        proc = subprocess.Popen([sys.executable, str(REPO / "run.py"), *args], cwd=REPO,
                                env=ENV, stdout=subprocess.PIPE, text=True)
        done = 0
        for line in proc.stdout:
            if " done " in line:
                done += 1
            if done > after or line.startswith("rendered"):
                break
        time.sleep(rng.uniform(0.0, 0.05))
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            kills += 1
        proc.wait(timeout=60)
        proc.stdout.close()
        _final_frames_are_whole(out)
    assert kills >= 2, "the renders finished before they could be killed"
    final = run_py(*args)
    assert final.returncode == 0, final.stderr
    lines = final.stdout.splitlines()
    started = [line for line in lines if line.endswith(" start")]
    skipped = [line for line in lines if line.endswith(" skip complete")]
    assert len(started) + len(skipped) == 12
    assert all(f"frame {int(s.split()[1])} done" in final.stdout for s in started)
    verified = run_py("verify", str(scene_dir), "--frames", "0-11", "--out", str(out),
                      "--size", SIZE, "--camera", "above", "--samples", "2")
    assert verified.returncode == 0, verified.stdout
    assert sorted(p.name for p in out.iterdir()) == [
        *(frame_name(f) for f in range(12)), "manifest"], "temporaries were left behind"
    for frame, data in reference.items():
        assert (out / frame_name(frame)).read_bytes() == data, f"frame {frame} differs"


def test_only_a_recorded_matching_frame_counts_as_complete(scene_dir, reference, tmp_path):
    out = tmp_path / "frames"
    render_scene(scene_dir, "0-3", out, SIZE, "above", samples=2)
    frame1, frame2 = out / frame_name(1), out / frame_name(2)
    frame1.write_bytes(frame1.read_bytes()[:500])  # truncated under its final name
    (out / "manifest" / "frame_00002.json").unlink()  # written, never recorded
    stem = frame_name(3).removesuffix(".png")
    (out / f".{stem}.abcdefgh.tmp.png").write_bytes(b"half")  # a killed writer's leftover
    check = run_py("verify", str(scene_dir), "--frames", "0-3", "--out", str(out), "--size",
                   SIZE, "--camera", "above", "--samples", "2")
    assert check.returncode == 1
    assert "frame 1 damaged" in check.stdout and "frame 2 unrecorded" in check.stdout
    assert "2/4 complete" in check.stdout
    # other settings make every frame stale
    other = run_py("verify", str(scene_dir), "--frames", "0-3", "--out", str(out), "--size",
                   SIZE, "--camera", "above", "--samples", "0")
    assert other.returncode == 1 and "0/4 complete" in other.stdout
    assert other.stdout.count(" stale:") == 3  # and frame 2 still unrecorded
    summary = render_scene(scene_dir, "0-3", out, SIZE, "above", samples=2, skip_complete=True)
    assert summary["frames"] == 2 and summary["skipped"] == 2
    assert frame1.read_bytes() == reference[1] and frame2.read_bytes() == reference[2]
    assert not list(out.glob(".*.tmp*"))
    with pytest.raises(RealtimeError, match="PNG frames only"):
        render_scene(scene_dir, "0-3", out, SIZE, "above", video=tmp_path / "x.mp4",
                     skip_complete=True)


def test_frame_lines_on_stdout_for_start_end_and_error(scene_dir, tmp_path):
    out = tmp_path / "frames"
    out.mkdir()
    (out / frame_name(2)).mkdir()  # a folder where frame 2 must go: its write fails
    proc = run_py("render", str(scene_dir), "--frames", "0-3", "--out", str(out), "--size",
                  SIZE, "--samples", "0")
    assert proc.returncode == 2
    lines = proc.stdout.splitlines()
    assert "frame 0 start" in lines and any(x.startswith("frame 0 done ") for x in lines)
    assert any(x.startswith("frame 2 error: ") for x in lines), proc.stdout
    assert proc.stderr.strip() == (f"error: {out}: cannot write frame 2: frame_00002.png: is "
                                   "a folder; give a file name; the frames before it are "
                                   "complete (rerun with --skip-complete to go on)")
    assert FrameStore(out, "any").check(2).state != "complete"


# -- OpenCue ------------------------------------------------------------------------------------

def test_opencue_spec_from_pyoutline(tmp_path):
    pytest.importorskip("outline", reason="opencue-pyoutline is in the test extra")
    emit = tmp_path / "job.xml"
    out = tmp_path / "out"
    proc = run_py("farm", "submit", str(DEFAULT_SCENE), "--manager", "opencue", "--frames",
                  "0-96", "--chunk", "24", "--out", str(out), "--retries", "3", "--dry-run",
                  "--emit", str(emit), "--size", SIZE, "--name", "shot010")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("job dry-run on opencue")
    root = ET.parse(emit).getroot()
    job = root.find("job")
    assert job.get("name") == "shot010" and job.findtext("maxretries") == "3"
    (layer,) = job.find("layers")
    assert layer.findtext("range") == "0-96" and layer.findtext("chunk") == "24"
    cmd = layer.findtext("cmd")
    assert "--frames #FRAME_START#-#FRAME_END#" in cmd
    plan = make_plan(DEFAULT_SCENE, "0-96", 24, out, options=("--size", SIZE))
    chunk = plan.chunks[2]
    filled = cmd.replace("#FRAME_START#", str(chunk.first)).replace("#FRAME_END#",
                                                                     str(chunk.last))
    assert filled == " ".join(plan.chunk_command(chunk))
    manifest = json.loads((out / "farm" / "job.json").read_text())
    assert manifest["manager"] == "opencue" and manifest["submissions"][0]["job_id"] == "dry-run"
    assert len(manifest["plan"]["chunks"]) == 5


# -- Open Job Description --------------------------------------------------------------------

def _openjd() -> str:
    found = shutil.which("openjd") or str(Path(sys.executable).with_name("openjd"))
    if not Path(found).exists():
        pytest.skip("openjd-cli is in the test extra but is not installed here")
    return found


def test_openjd_export_chunks_one_file_each(scene_dir, tmp_path):
    _openjd()
    out = tmp_path / "out"
    proc = run_py("farm", "submit", str(scene_dir), "--manager", "openjd", "--kind", "export",
                  "--format", "csv", "--frames", "0-9", "--chunk", "5", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    name = scene_dir.name
    files = [out / f"{name}_0-4.csv", out / f"{name}_5-9.csv"]
    rows = [f.read_text().strip().splitlines() for f in files]
    assert [len(r) for r in rows] == [6, 6], "a header and five frames per chunk"
    assert run_py("farm", "status", str(out)).returncode == 0
    files[1].unlink()
    status = run_py("farm", "status", str(out), "--json")
    assert status.returncode == 1 and json.loads(status.stdout)["failed"] == [1]


def test_openjd_template_checks_and_runs_its_chunks(scene_dir, reference, tmp_path):
    openjd = _openjd()
    out = tmp_path / "out"
    common = ["farm", "submit", str(scene_dir), "--manager", "openjd", "--frames", "0-5",
              "--chunk", "3", "--out", str(out), "--size", SIZE, "--camera", "above",
              "--samples", "2"]
    dry = run_py(*common, "--dry-run", "--emit", str(tmp_path / "template.yaml"))
    assert dry.returncode == 0, dry.stderr
    check = subprocess.run([openjd, "check", str(tmp_path / "template.yaml")],
                           capture_output=True, text=True, timeout=120)
    assert check.returncode == 0, check.stdout + check.stderr
    (out / frame_name(4)).mkdir(parents=True)  # chunk 1 (frames 3-5) will fail
    run = run_py(*common)
    assert run.returncode == 2 and "openjd run failed" in run.stderr
    status = run_py("farm", "status", str(out), "--json")
    assert status.returncode == 1
    report = json.loads(status.stdout)
    assert report["chunks"][0]["state"] == "complete" and report["failed"] == [1], report
    assert report["chunks"][1]["incomplete"][0]["frame"] == 4
    (out / frame_name(4)).rmdir()
    again = run_py("farm", "resubmit", str(out))
    assert again.returncode == 0, again.stdout + again.stderr
    assert run_py("farm", "status", str(out)).returncode == 0
    for frame in range(6):
        assert (out / frame_name(frame)).read_bytes() == reference[frame]


# -- Slurm ----------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def slurm(tmp_path_factory):
    from realtime.farm.localslurm import SlurmUnavailable, start, stop

    folder = tmp_path_factory.mktemp("slurm")
    try:
        env = start(folder)
    except SlurmUnavailable as exc:
        pytest.skip(f"Slurm cannot start here: {exc}")
    yield {**ENV, **env}
    stop(folder)


def _wait_settled(out: Path, env: dict, timeout: float = 600) -> dict:
    """Wait until Slurm holds none of the job's tasks (squeue), then ask `farm status`."""
    job = json.loads((out / "farm" / "job.json").read_text())
    job_id = job["submissions"][-1]["job_id"]
    deadline = time.monotonic() + timeout
    while True:
        queue = subprocess.run(["squeue", "-h", "-j", job_id, "-o", "%i %T"], env=env,
                               capture_output=True, text=True, timeout=60)
        if queue.returncode == 0 and not queue.stdout.strip():
            break
        assert time.monotonic() < deadline, f"the Slurm job did not finish: {queue.stdout}"
        time.sleep(0.5)
    proc = run_py("farm", "status", str(out), "--json", env=env)
    report = json.loads(proc.stdout)
    assert not any(c["state"] == "active" for c in report["chunks"]), report
    return report


def test_slurm_array_end_to_end(slurm, tmp_path):
    out = tmp_path / "out"
    frames = "0-15"
    single = tmp_path / "single"
    started = time.perf_counter()
    render_scene(DEFAULT_SCENE, frames, single, SIZE, samples=2)
    single_s = time.perf_counter() - started
    out.mkdir()
    (out / frame_name(9)).mkdir()  # chunk 2 (frames 8-11) fails on this frame
    started = time.perf_counter()
    sub = run_py("farm", "submit", str(DEFAULT_SCENE), "--manager", "slurm", "--frames", frames,
                 "--chunk", "4", "--out", str(out), "--size", SIZE, "--samples", "2",
                 env=slurm)
    assert sub.returncode == 0, sub.stderr
    assert sub.stdout.startswith("job ")
    report = _wait_settled(out, slurm)
    assert report["failed"] == [2], report
    states = {c["index"]: c["manager_state"] for c in report["chunks"]}
    assert states[2] == "FAILED" and all(states[i] == "COMPLETED" for i in (0, 1, 3))
    text = run_py("farm", "status", str(out), env=slurm)
    assert text.returncode == 1 and "failed: 2" in text.stdout
    logs = sorted((out / "farm" / "slurm" / "logs").glob("*.log"))
    assert len(logs) == 4, "one log per array task"
    failed_log = next(p for p in logs if p.name.endswith("_2.log")).read_text()
    assert "frame 9 error:" in failed_log and "frame 8 done" in failed_log
    (out / frame_name(9)).rmdir()
    again = run_py("farm", "resubmit", str(out), env=slurm)
    assert again.returncode == 0, again.stderr
    assert "resubmitted chunks 2 as job" in again.stdout
    report = _wait_settled(out, slurm)
    array_s = time.perf_counter() - started
    assert report["failed"] == [] and all(c["state"] == "complete" for c in report["chunks"])
    job = json.loads((out / "farm" / "job.json").read_text())
    assert [s["indices"] for s in job["submissions"]] == [[0, 1, 2, 3], [2]]
    resumed = (out / "farm" / "slurm" / "logs").glob(f"*_{job['submissions'][1]['job_id']}_2.log")
    resumed_log = next(resumed).read_text()
    assert "frame 8 skip complete" in resumed_log and "frame 9 done" in resumed_log
    assert run_py("farm", "status", str(out), env=slurm).returncode == 0
    assert run_py("verify", str(DEFAULT_SCENE), "--frames", frames, "--out", str(out),
                  "--size", SIZE, "--samples", "2").returncode == 0
    for frame in range(16):
        assert (out / frame_name(frame)).read_bytes() == \
            (single / frame_name(frame)).read_bytes(), f"frame {frame} differs"
    print(f"\nslurm end to end, default scene frames {frames} at {SIZE}: one process "
          f"{single_s:.1f} s, array with a failure and a resubmit {array_s:.1f} s")
