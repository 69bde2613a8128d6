"""``run.py bench farm``: a shot end to end on one machine against a Slurm job array.

Wall-clock seconds, each from a cold process as a farm sees it: ``run.py render`` over the
whole range in one process, against ``run.py farm submit --manager slurm`` with N-frame
chunks until ``farm status`` reports every frame complete (submission, queueing, one
process start per chunk, rendering, the manifest checks). Uses the cluster that
``SLURM_CONF`` names, or with ``--local-slurm`` starts a private single-node one (root,
Debian's slurm-wlm and munge) and stops it afterwards. Medians of ``--repeats`` runs.
On a single node the array can win only by running chunks side by side on its cores.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from realtime.errors import RealtimeError

REPO = Path(__file__).resolve().parents[2]
DEFAULT_SCENE = REPO / "scenes" / "default"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scene", default=str(DEFAULT_SCENE), help="scene folder")
    parser.add_argument("--frames", default=None, help="A-B (default: the whole take)")
    parser.add_argument("--chunk", type=int, default=None,
                        help="frames per chunk (default: a quarter of the range)")
    parser.add_argument("--size", default="1280x720", help="WIDTHxHEIGHT (default 1280x720)")
    parser.add_argument("--samples", type=int, default=4, help="MSAA samples (default 4)")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each (default 3)")
    parser.add_argument("--local-slurm", action="store_true",
                        help="start a private single-node Slurm for the run")
    parser.add_argument("--timeout", type=float, default=3600, help="seconds per array run")


def _run_py(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(REPO / "run.py"), *args], capture_output=True,
                          text=True, cwd=REPO)


def _one_machine(args, frames: str, out: Path) -> float:
    started = time.perf_counter()
    proc = _run_py("render", args.scene, "--frames", frames, "--out", str(out), "--size",
                   args.size, "--samples", str(args.samples), "--quiet")
    if proc.returncode != 0:
        raise RealtimeError(f"the one-machine render failed: {proc.stderr.strip()}")
    return time.perf_counter() - started


def _array(args, frames: str, chunk: int, out: Path) -> float:
    started = time.perf_counter()
    proc = _run_py("farm", "submit", args.scene, "--manager", "slurm", "--frames", frames,
                   "--chunk", str(chunk), "--out", str(out), "--size", args.size,
                   "--samples", str(args.samples))
    if proc.returncode != 0:
        raise RealtimeError(f"farm submit failed: {proc.stderr.strip()}")
    job_id = json.loads((out / "farm" / "job.json").read_text())["submissions"][0]["job_id"]
    while True:  # squeue is cheap; `farm status` (hashing every frame) runs once at the end
        queue = subprocess.run(["squeue", "-h", "-j", job_id, "-o", "%i"], capture_output=True,
                               text=True)
        if queue.returncode == 0 and not queue.stdout.strip():
            break
        if time.perf_counter() - started > args.timeout:
            raise RealtimeError(f"the array did not finish in {args.timeout:.0f} s")
        time.sleep(0.25)
    status = _run_py("farm", "status", str(out), "--json")
    if status.returncode != 0:
        raise RealtimeError(f"the array left chunks {json.loads(status.stdout)['failed']} "
                            f"incomplete; see `run.py farm status {out}`")
    return time.perf_counter() - started


def run(args: argparse.Namespace) -> int:
    import os

    from realtime.farm.plan import make_plan

    with tempfile.TemporaryDirectory(prefix="bench-farm-") as tmp:
        tmp_path = Path(tmp)
        cluster = None
        if args.local_slurm:
            from realtime.farm import localslurm

            cluster = tmp_path / "slurm"
            try:
                os.environ.update(localslurm.start(cluster))
            except localslurm.SlurmUnavailable as exc:
                raise RealtimeError(f"--local-slurm: {exc}") from None
        try:
            probe = make_plan(args.scene, args.frames, 1, tmp_path)
            count = probe.last - probe.first + 1
            chunk = args.chunk or max(1, -(-count // 4))
            frames = f"{probe.first}-{probe.last}"
            chunks = -(-count // chunk)
            print(f"bench farm: {Path(args.scene).name} frames {frames} ({count}) at {args.size},"
                  f" {args.samples} samples; array of {chunks} chunks of {chunk}; "
                  f"{os.cpu_count()} CPUs here")
            single, array = [], []
            for i in range(args.repeats):
                single.append(_one_machine(args, frames, tmp_path / f"single{i}"))
                array.append(_array(args, frames, chunk, tmp_path / f"array{i}"))
                print(f"  run {i + 1}: one machine {single[-1]:.1f} s, array {array[-1]:.1f} s",
                      flush=True)
        finally:
            if cluster is not None:
                localslurm.stop(cluster)
    one, arr = statistics.median(single), statistics.median(array)
    print(f"median one machine {one:.1f} s ({one / count * 1000:.0f} ms/frame), "
          f"Slurm array {arr:.1f} s ({arr / count * 1000:.0f} ms/frame); "
          f"array/one = {arr / one:.2f}")
    return 0
