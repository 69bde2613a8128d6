"""Full and read-only disks: every output command stops with the tool's own one line
naming where it could not write, and leaves no partial file under a final name.

The disks are real where the tests may mount (as root): a 256 KiB tmpfs filled to the
last block, and a tmpfs mounted read-only (which even root cannot write). Elsewhere the
full disk is a file-size limit of 0 bytes on the command's process (``RLIMIT_FSIZE``:
the kernel refuses every write) and the read-only folder is a folder without write
permission (the tool judges permission bits, so that holds for root too).
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from test_harden_inputs import small_scene

from realtime.cli import main

ROOT = Path(__file__).resolve().parent.parent
FILLER = "filler"


@dataclass(frozen=True)
class Disk:
    folder: Path
    kind: str  # tmpfs | rlimit | chmod
    preexec: Callable[[], None] | None = None  # for a subprocess: applies the limit

    def files(self) -> list[str]:
        """Everything written here (the filler aside), temporaries included."""
        return sorted(str(p.relative_to(self.folder)) for p in self.folder.rglob("*")
                      if p.is_file() and p.name != FILLER)


def _mount(point: Path, options: str) -> bool:
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    point.mkdir(exist_ok=True)
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(point)],
                          capture_output=True)
    return proc.returncode == 0


def _umount(point: Path) -> None:
    if subprocess.run(["umount", str(point)], capture_output=True).returncode:
        subprocess.run(["umount", "-l", str(point)], capture_output=True)


def _no_file_bytes() -> None:
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # the write fails (EFBIG) instead
    resource.setrlimit(resource.RLIMIT_FSIZE, (0, 0))


@pytest.fixture
def full_disk(tmp_path) -> Iterator[Disk]:
    point = tmp_path / "full"
    if _mount(point, "size=256k,mode=0755"):
        try:
            with open(point / FILLER, "wb", buffering=0) as f:
                try:
                    while True:
                        f.write(b"\0" * 4096)
                except OSError:
                    pass  # full to the last block
            yield Disk(point, "tmpfs")
        finally:
            _umount(point)
    else:
        point.mkdir()
        yield Disk(point, "rlimit", _no_file_bytes)


@pytest.fixture
def read_only_disk(tmp_path) -> Iterator[Disk]:
    point = tmp_path / "ro"
    if _mount(point, "size=64k,ro"):
        try:
            yield Disk(point, "tmpfs")
        finally:
            _umount(point)
    else:
        point.mkdir()
        point.chmod(0o555)
        try:
            yield Disk(point, "chmod")
        finally:
            point.chmod(0o755)


def cli(disk: Disk, argv: list[str], capfd) -> tuple[int, str, str]:
    """Run the command line (in this process when the disk is real, else in a child with
    the disk's limit); returns the exit code, stdout and stderr (file descriptors, so what
    a C++ library prints is caught too)."""
    if disk.preexec is None:
        code = main(argv)
        out, err = capfd.readouterr()
        return code, out, err
    proc = subprocess.run([sys.executable, str(ROOT / "run.py"), *argv], capture_output=True,
                          text=True, timeout=300, preexec_fn=disk.preexec,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    return proc.returncode, proc.stdout, proc.stderr


def one_line(code: int, err: str) -> str:
    assert code == 2, err[-2000:]
    lines = err.strip().splitlines()
    assert len(lines) == 1, f"{len(lines)} lines: {err[:2000]}"
    assert lines[0].startswith("error: ") and "Traceback" not in err
    return lines[0]


def no_space(line: str) -> bool:
    return "No space left on device" in line or "File too large" in line


@pytest.mark.parametrize("name", ["cars.usda", "cars.usdc", "cars.usd", "cars.gltf",
                                  "cars.glb", "cars.csv", "chan"])
def test_export_onto_a_full_disk_is_one_line_and_leaves_nothing(tmp_path, full_disk, capfd,
                                                                name):
    """USD once printed over a million error lines (one per buffer it could not flush)."""
    scene = small_scene(tmp_path / "s")
    out = full_disk.folder / name
    args = ["export", str(scene), "--out", str(out)] + (["--format", "chan"]
                                                        if name == "chan" else [])
    code, _, err = cli(full_disk, args, capfd)
    line = one_line(code, err)
    assert f"error: {out.with_suffix('')}" in line and no_space(line), line  # or its .bin
    assert full_disk.files() == []


def test_solve_out_onto_a_full_disk_is_one_line(tmp_path, full_disk, capfd):
    scene = small_scene(tmp_path / "s")
    out = full_disk.folder / "motion.csv"
    code, _, err = cli(full_disk, ["solve", str(scene), "--out", str(out)], capfd)
    line = one_line(code, err)
    assert str(out) in line and no_space(line), line
    assert full_disk.files() == []


def test_render_onto_a_full_disk_names_the_folder_and_keeps_no_partial_frame(
        tmp_path, full_disk, capfd):
    scene = small_scene(tmp_path / "s")
    out = full_disk.folder / "frames"
    code, stdout, err = cli(full_disk, ["render", str(scene), "--frames", "0-5", "--size",
                                        "64x36", "--out", str(out)], capfd)
    line = one_line(code, err)
    assert f"error: {out}: cannot write frame 0" in line and no_space(line), line
    assert "frame 0 error" in stdout  # the farm log line
    assert [f for f in full_disk.files() if not f.startswith("frames/manifest")] == []
    assert full_disk.files() == []  # no frame, no manifest entry, no temporary


def test_render_video_onto_a_full_disk_is_one_line(tmp_path, full_disk, capfd):
    scene = small_scene(tmp_path / "s")
    video = full_disk.folder / "blast.mp4"
    code, _, err = cli(full_disk, ["render", str(scene), "--frames", "0-20", "--size",
                                   "64x36", "--video", str(video), "--quiet"], capfd)
    line = one_line(code, err)
    # Under a file-size limit the disk has room: ffmpeg's broken pipe is all there is to say.
    assert f"error: {video}: cannot write the video" in line, line
    assert no_space(line) or full_disk.kind == "rlimit", line
    assert full_disk.files() == []


@pytest.mark.parametrize("inside", [False, True])
def test_render_onto_a_read_only_folder_is_one_line_before_rendering(
        tmp_path, read_only_disk, capfd, inside):
    """The folder itself, or a new folder inside it (root could create that one)."""
    scene = small_scene(tmp_path / "s")
    out = read_only_disk.folder / "frames" if inside else read_only_disk.folder
    code, stdout, err = cli(read_only_disk, ["render", str(scene), "--frames", "0-2", "--size",
                                             "64x36", "--out", str(out)], capfd)
    line = one_line(code, err)
    assert line == f"error: {read_only_disk.folder}: folder is read-only; nothing was written"
    assert "frame 0 start" not in stdout  # refused before the solve and the render
    assert read_only_disk.files() == [] and list(read_only_disk.folder.iterdir()) == []


def test_render_frames_after_a_full_disk_resume_with_skip_complete(tmp_path, capfd):
    """A frame is on disk under its name only with its manifest entry: the rerun with
    --skip-complete renders exactly what the failed run did not finish."""
    point = tmp_path / "small"
    scene = small_scene(tmp_path / "s")
    if not _mount(point, "size=64k,mode=0755"):
        pytest.skip("cannot mount a small tmpfs here")
    try:
        out = point / "frames"
        argv = ["render", str(scene), "--frames", "0-40", "--size", "96x54", "--out", str(out)]
        code = main(argv)
        _, err = capfd.readouterr()
        assert code == 2 and "cannot write frame" in err
        written = sorted(out.glob("frame_*.png"))
        assert 0 < len(written) < 41
        entries = {json.loads(p.read_text())["file"] for p in (out / "manifest").glob("*.json")}
        assert {p.name for p in written} == entries  # each frame has its entry
        assert not [p for p in out.rglob(".*") if p.is_file()]  # no temporary left
        shutil.move(str(out), str(tmp_path / "frames"))
    finally:
        _umount(point)
    out = tmp_path / "frames"
    assert main([*argv[:-1], str(out), "--skip-complete"]) == 0
    log = capfd.readouterr().out
    assert log.count(" skip complete") == len(written)
    assert len(list(out.glob("frame_*.png"))) == 41
