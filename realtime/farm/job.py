"""The job manifest a submission writes beside the output: ``OUT/farm/job.json``.

It holds the plan, the manager, the job's name and every submission (job id, the chunk
indices it carried, when), so ``farm status`` and ``farm resubmit`` need only the output
folder. Written atomically like the frames.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from realtime.errors import FileFormatError
from realtime.farm.plan import FarmPlan
from realtime.model.atomic import write_atomic

FARM_DIR = "farm"
JOB_FILE = "job.json"
MANAGERS = ("slurm", "opencue", "openjd")


def farm_dir(out: str | Path) -> Path:
    return Path(out) / FARM_DIR


@dataclass
class Submission:
    job_id: str
    indices: list[int]
    time: str = field(default_factory=lambda: datetime.now(UTC).isoformat(timespec="seconds"))


@dataclass
class Job:
    plan: FarmPlan
    manager: str
    name: str
    retries: int = 0
    submissions: list[Submission] = field(default_factory=list)
    files: dict[str, str] = field(default_factory=dict)  # what the manager was given

    @property
    def path(self) -> Path:
        return farm_dir(self.plan.out) / JOB_FILE

    def save(self) -> Path:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        data = {"format": 1, "manager": self.manager, "name": self.name,
                "retries": self.retries, "plan": self.plan.to_dict(), "files": self.files,
                "submissions": [vars(s) for s in self.submissions]}
        write_atomic(self.path, (json.dumps(data, indent=2) + "\n").encode())
        return self.path

    def latest(self) -> dict[int, str]:
        """Chunk index -> the job id that last carried it."""
        owner: dict[int, str] = {}
        for sub in self.submissions:
            for index in sub.indices:
                owner[index] = sub.job_id
        return owner


def load_job(out: str | Path) -> Job:
    path = farm_dir(out) / JOB_FILE
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise FileFormatError(path, None, "no farm job here; submit one first with "
                              "`run.py farm submit ... --out DIR`") from None
    except ValueError as exc:
        raise FileFormatError(path, None, f"not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise FileFormatError(path, None, "expected a JSON object (a farm job)")
    try:
        if data.get("format") != 1:
            raise FileFormatError(path, "format", f"expected 1, got {data.get('format')!r}")
        if data["manager"] not in MANAGERS:
            raise FileFormatError(path, "manager", f"expected one of {', '.join(MANAGERS)}")
        subs = [Submission(str(s["job_id"]), [int(i) for i in s["indices"]], s.get("time", ""))
                for s in data.get("submissions", [])]
        return Job(FarmPlan.from_dict(data["plan"]), data["manager"], data["name"],
                   int(data.get("retries", 0)), subs, dict(data.get("files", {})))
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise FileFormatError(path, None, f"missing or malformed field ({exc})") from None

