"""Open Job Description: a job template with one step whose tasks are the plan's chunks.

The template (specification ``jobtemplate-2023-09``, no extensions) has job parameters
for the scene folder, the output folder, the Python and ``run.py`` paths, so a farm can
map paths; each task carries ``Chunk``, ``First`` and ``Last`` (associated lists, one
entry per chunk). It is checked with ``openjd-model`` before it is written, runs locally
with ``openjd run`` (what ``farm submit --manager openjd`` does without ``--dry-run``) and
is a job bundle for Deadline Cloud (``deadline bundle submit OUT/farm/openjd/NAME``).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from realtime.errors import RealtimeError
from realtime.farm.job import Job, farm_dir
from realtime.farm.plan import FarmPlan


class LocalRunFailed(RealtimeError):
    """``openjd run`` ended with a failed task; the run still counts as a submission."""

    def __init__(self, message: str, job_id: str) -> None:
        super().__init__(message)
        self.job_id = job_id


FIRST = "{{Task.Param.First}}"
LAST = "{{Task.Param.Last}}"


def _args(plan: FarmPlan) -> list[str]:
    """The chunk command with the job's parameters in place of its paths."""
    args = []
    for arg in plan.command(FIRST, LAST)[1:]:
        if arg == plan.run_py:
            arg = "{{Param.RunPy}}"
        elif arg == plan.scene:
            arg = "{{Param.SceneDir}}"
        elif arg == plan.out or arg.startswith(plan.out + "/"):
            arg = "{{Param.OutDir}}" + arg[len(plan.out):]
        args.append(arg)
    return args


def template(job: Job) -> dict[str, Any]:
    plan = job.plan
    chunks = plan.chunks
    step = "Render" if plan.kind == "render" else "Export"
    return {
        "specificationVersion": "jobtemplate-2023-09",
        "name": job.name,
        "description": f"{plan.kind} of {Path(plan.scene).name}, frames {plan.first}-"
                       f"{plan.last} in {len(chunks)} chunks of {plan.chunk_size}",
        "parameterDefinitions": [
            {"name": "SceneDir", "type": "PATH", "objectType": "DIRECTORY", "dataFlow": "IN",
             "description": "the scene folder"},
            {"name": "OutDir", "type": "PATH", "objectType": "DIRECTORY", "dataFlow": "OUT",
             "description": "where the frames go"},
            {"name": "RunPy", "type": "PATH", "objectType": "FILE", "dataFlow": "IN",
             "description": "the project's run.py"},
            {"name": "Python", "type": "STRING", "default": plan.python,
             "description": "the Python that has the project installed"},
        ],
        "steps": [{
            "name": step,
            "parameterSpace": {
                "taskParameterDefinitions": [
                    {"name": "Chunk", "type": "INT", "range": [c.index for c in chunks]},
                    {"name": "First", "type": "INT", "range": [c.first for c in chunks]},
                    {"name": "Last", "type": "INT", "range": [c.last for c in chunks]},
                ],
                "combination": "(Chunk, First, Last)",
            },
            "script": {"actions": {"onRun": {"command": "{{Param.Python}}",
                                             "args": _args(plan)}}},
        }],
    }


def parameter_values(job: Job) -> dict[str, str]:
    """The job's paths (OpenJD allows only relative defaults for PATH parameters)."""
    plan = job.plan
    return {"SceneDir": plan.scene, "OutDir": plan.out, "RunPy": plan.run_py,
            "Python": plan.python}


def check(data: dict[str, Any]) -> None:
    """Validate with openjd-model's own decoder; a clear error when it refuses."""
    try:
        from openjd.model import DocumentType, decode_job_template, document_string_to_object
    except ImportError as exc:
        raise RealtimeError(f"openjd-model is not installed ({exc}); install the project's "
                            "farm extra: pip install -e '.[farm]'") from None
    import json

    try:
        decode_job_template(template=document_string_to_object(
            document=json.dumps(data), document_type=DocumentType.JSON))
    except Exception as exc:
        raise RealtimeError(f"the OpenJD template is not valid: {exc}") from None


def write_template(job: Job, emit: Path | None = None) -> Path:
    import yaml

    from realtime.model.atomic import write_atomic

    data = template(job)
    check(data)
    path = emit or farm_dir(job.plan.out) / "openjd" / job.name / "template.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, yaml.safe_dump(data, sort_keys=False, width=1000).encode())
    # the job bundle's values, as Deadline Cloud reads them beside template.yaml
    values = {"parameterValues": [{"name": k, "value": v}
                                  for k, v in parameter_values(job).items()]}
    values_name = "parameter_values.yaml" if emit is None else f"{path.stem}.values.yaml"
    write_atomic(path.with_name(values_name),
                       yaml.safe_dump(values, sort_keys=False, width=1000).encode())
    return path


def openjd_cli() -> list[str]:
    found = shutil.which("openjd") or str(Path(sys.executable).with_name("openjd"))
    if not Path(found).exists():
        raise RealtimeError("the openjd command is not installed (pip install openjd-cli, "
                            "part of the project's farm extra)")
    return [found]


def run_chunks(job: Job, indices: list[int]) -> str:
    """Run only these chunks of the job's template locally (``openjd run --tasks``)."""
    path = Path(job.files.get("template") or write_template(job))
    by_index = {c.index: c for c in job.plan.chunks}
    tasks = [{"Chunk": i, "First": by_index[i].first, "Last": by_index[i].last}
             for i in indices]
    return run_template(job, path, tasks)


def run_template(job: Job, path: Path, tasks: list[dict] | None = None) -> str:
    """Run the template's tasks (all, or these) locally with ``openjd run``; the run id."""
    import json

    job_id = "local-" + datetime.now(UTC).strftime("%Y%m%dT%H%M%S%f")
    log = farm_dir(job.plan.out) / "openjd" / f"{job_id}.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    step = template(job)["steps"][0]["name"]
    cmd = [*openjd_cli(), "run", str(path), "--step", step,
           "--job-param", json.dumps(parameter_values(job))]
    if tasks is not None:
        cmd += ["--tasks", json.dumps(tasks)]
    with open(log, "w", encoding="utf-8") as f:
        proc = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT)
    if proc.returncode != 0:
        raise LocalRunFailed(f"openjd run failed (exit {proc.returncode}); its log: {log}",
                             job_id)
    return job_id
