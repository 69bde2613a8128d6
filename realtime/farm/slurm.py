"""Slurm: one job array per shot, one array task per chunk, through Slurm's own tools.

The batch script (``OUT/farm/slurm/NAME.sh``) maps ``$SLURM_ARRAY_TASK_ID`` to the
chunk's frames and runs the chunk command; each task logs to
``OUT/farm/slurm/logs/NAME_JOBID_TASK.log``. Slurm does not retry a failed task, so
``--retries`` loops inside the script, and ``farm resubmit`` sends only the failed
indices again (``sbatch --array=2,5`` on the same script). States come from ``sacct``
where accounting is on, else from ``scontrol show job`` (jobs the controller still holds).
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
from pathlib import Path

from realtime.errors import RealtimeError
from realtime.farm.job import Job, farm_dir
from realtime.farm.plan import FarmPlan

ACTIVE = {"PENDING", "RUNNING", "CONFIGURING", "COMPLETING", "REQUEUED", "RESIZING",
          "SUSPENDED", "STAGE_OUT", "SIGNALING", "REQUEUE_HOLD", "REQUEUE_FED"}


def script_text(plan: FarmPlan, name: str, retries: int, log_dir: Path) -> str:
    """The sbatch script: chunk table, one log per task, retries in a loop."""
    chunks = plan.chunks
    cases = "\n".join(f"    {c.index}) FIRST={c.first}; LAST={c.last} ;;" for c in chunks)
    command = " ".join(_shell_arg(a) for a in plan.command("@FIRST@", "@LAST@"))
    log = log_dir / f"{name}_%A_%a.log"
    return f"""#!/bin/bash
# {plan.kind} of {plan.scene}, frames {plan.first}-{plan.last} in {len(chunks)} chunks of
# {plan.chunk_size}. Written by `run.py farm submit`; resubmit failed chunks with
# `run.py farm resubmit {plan.out}` (or sbatch --array=I,J this script).
#SBATCH --job-name={name}
#SBATCH --array=0-{len(chunks) - 1}
#SBATCH --output={log}
#SBATCH --ntasks=1
set -u
case "${{SLURM_ARRAY_TASK_ID:?submit this script with sbatch --array}}" in
{cases}
    *) echo "chunk $SLURM_ARRAY_TASK_ID error: not in this plan (0-{len(chunks) - 1})"; exit 2 ;;
esac
echo "chunk $SLURM_ARRAY_TASK_ID frames $FIRST-$LAST start on $(hostname)"
cd {shlex.quote(str(Path(plan.run_py).parent))}
attempt=0
until {command}; do
    status=$?
    attempt=$((attempt + 1))
    if [ "$attempt" -gt {retries} ]; then
        echo "chunk $SLURM_ARRAY_TASK_ID error: exit $status after $attempt tries"
        exit "$status"
    fi
    echo "chunk $SLURM_ARRAY_TASK_ID retry $attempt of {retries} (exit $status)"
done
echo "chunk $SLURM_ARRAY_TASK_ID frames $FIRST-$LAST done"
"""


def _shell_arg(arg: str) -> str:
    """Quote ``arg`` for bash, turning the tokens @FIRST@/@LAST@ into "$FIRST"/"$LAST"."""
    pieces = re.split(r"(@FIRST@|@LAST@)", arg)
    quoted = [f'"${p.strip("@")}"' if p in ("@FIRST@", "@LAST@") else shlex.quote(p)
              for p in pieces if p]
    return "".join(quoted) or "''"


def _tool(name: str) -> str:
    found = shutil.which(name)
    if found is None:
        raise RealtimeError(f"Slurm's {name} is not on PATH: run this on a Slurm submit host "
                            "(Debian: apt-get install slurm-client), or use --dry-run --emit")
    return found


def _call(args: list[str]) -> subprocess.CompletedProcess:
    try:
        return subprocess.run(args, capture_output=True, text=True, timeout=60,
                              env=os.environ.copy())
    except subprocess.TimeoutExpired:
        raise RealtimeError(f"{Path(args[0]).name} did not answer within 60 s") from None


def write_script(plan: FarmPlan, name: str, retries: int) -> Path:
    from realtime.model.atomic import write_atomic

    folder = farm_dir(plan.out) / "slurm"
    (folder / "logs").mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.sh"
    write_atomic(path, script_text(plan, name, retries, folder / "logs").encode())
    path.chmod(0o755)
    return path


def sbatch(script: Path, indices: list[int], extra: list[str] = ()) -> str:
    """Submit ``script`` as an array of ``indices``; return the job id."""
    array = ",".join(str(i) for i in indices)
    proc = _call([_tool("sbatch"), "--parsable", f"--array={array}", *extra, str(script)])
    if proc.returncode != 0:
        raise RealtimeError(f"sbatch failed: {(proc.stderr or proc.stdout).strip()}")
    return proc.stdout.strip().split(";")[0]


def _indices(text: str) -> list[int]:
    """Slurm's array index lists: ``3``, ``[0-2,5]``, ``0-3%2``."""
    text = text.strip("[]").split("%")[0]
    found: list[int] = []
    for part in filter(None, text.split(",")):
        a, _, b = part.partition("-")
        found.extend(range(int(a), int(b or a) + 1))
    return found


def task_states(job_id: str) -> dict[int, str]:
    """Array index -> Slurm state (``COMPLETED``, ``FAILED``, ``PENDING``, ...)."""
    sacct = shutil.which("sacct")
    if sacct is not None:
        proc = _call([sacct, "-j", job_id, "-X", "-n", "-P", "-o", "JobID,State"])
        if proc.returncode == 0 and proc.stdout.strip():
            states: dict[int, str] = {}
            for line in proc.stdout.splitlines():
                jid, _, state = line.partition("|")
                _, sep, idx = jid.partition("_")
                if sep:
                    for i in _indices(idx):
                        states[i] = state.split()[0]
            return states
    proc = _call([_tool("scontrol"), "show", "job", "-o", job_id])
    if proc.returncode != 0:
        return {}  # the controller forgot the job and there is no accounting
    states = {}
    for line in proc.stdout.splitlines():
        idx = re.search(r"\bArrayTaskId=(\S+)", line)
        state = re.search(r"\bJobState=(\S+)", line)
        if idx and state:
            for i in _indices(idx.group(1)):
                states[i] = state.group(1)
    return states


def submit(job: Job, dry_run: bool, extra: list[str] = ()) -> tuple[str, Path]:
    script = write_script(job.plan, job.name, job.retries)
    indices = [c.index for c in job.plan.chunks]
    if dry_run:
        return "dry-run", script
    return sbatch(script, indices, extra), script


def resubmit(job: Job, indices: list[int], extra: list[str] = ()) -> str:
    script = Path(job.files["script"])
    if not script.exists():
        script = write_script(job.plan, job.name, job.retries)
    return sbatch(script, indices, extra)


def states(job: Job) -> dict[int, str]:
    """Chunk index -> the state of its latest task (``UNKNOWN`` once Slurm forgot it)."""
    result: dict[int, str] = {}
    by_job: dict[str, list[int]] = {}
    for index, job_id in job.latest().items():
        by_job.setdefault(job_id, []).append(index)
    for job_id, indices in by_job.items():
        found = task_states(job_id) if job_id != "dry-run" else {}
        for index in indices:
            result[index] = found.get(index, "UNKNOWN")
    return result


def log_path(job: Job, index: int) -> Path | None:
    job_id = job.latest().get(index)
    if job_id is None:
        return None
    return farm_dir(job.plan.out) / "slurm" / "logs" / f"{job.name}_{job_id}_{index}.log"
