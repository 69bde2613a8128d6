"""``run.py farm plan|submit|status|resubmit``: a shot's chunks on Slurm, OpenCue or OpenJD.

``plan`` prints the chunks (no side effects). ``submit`` hands them to a manager and
writes ``OUT/farm/job.json`` (plan, manager, job id). ``status`` reports per chunk what
the manager says and what the output's manifest proves, and exits 1 unless every frame is
complete. ``resubmit`` sends only the failed chunks again.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

from realtime.errors import RealtimeError
from realtime.farm.job import MANAGERS, Job, Submission, load_job
from realtime.farm.plan import KINDS, make_plan
from realtime.model.atomic import write_atomic


def _plan_arguments(p: argparse.ArgumentParser, out_required: bool) -> None:
    p.add_argument("scene", help="scene folder (or its scene.toml)")
    p.add_argument("--frames", default=None, metavar="A-B",
                   help="inclusive frame range (default: the whole take)")
    p.add_argument("--chunk", type=int, required=True, metavar="N", help="frames per chunk")
    p.add_argument("--kind", choices=KINDS, default="render", help="render PNG frames "
                   "(default) or export baked motion, one file per chunk")
    p.add_argument("--out", required=out_required, default="frames",
                   help="output folder of the frames (or export files) and the job files")
    p.add_argument("--size", help="render: WIDTHxHEIGHT (default 1280x720)")
    p.add_argument("--camera", help="render: camera name (default overview)")
    p.add_argument("--samples", help="render: MSAA samples (default 4)")
    p.add_argument("--format", choices=("usd", "gltf", "chan", "csv"),
                   help="export: the format (required with --kind export)")
    p.add_argument("--python", help="the Python on the farm nodes (default: this one)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="farm_command", metavar="ACTION", required=True)
    plan = sub.add_parser("plan", help="print the chunks of a frame range (JSON with --json)")
    _plan_arguments(plan, out_required=False)
    plan.add_argument("--json", action="store_true", help="print the plan as JSON")

    submit = sub.add_parser("submit", help="submit the chunks to a farm manager")
    _plan_arguments(submit, out_required=True)
    submit.add_argument("--manager", choices=MANAGERS, required=True)
    submit.add_argument("--retries", type=int, default=0, metavar="R",
                        help="tries after a failed chunk (Slurm: in the task; OpenCue: "
                        "maxretries; OpenJD: set by the farm that runs it)")
    submit.add_argument("--name", help="job name (default realtime_SCENE_KIND)")
    submit.add_argument("--dry-run", action="store_true",
                        help="write the script, spec or template but submit nothing")
    submit.add_argument("--emit", help="also write the OpenCue spec or OpenJD template here")
    submit.add_argument("--sbatch-arg", action="append", default=[], metavar="ARG",
                        help="Slurm: extra sbatch option, e.g. --sbatch-arg=--partition=gpu")
    submit.add_argument("--show", help="OpenCue: show name")
    submit.add_argument("--shot", help="OpenCue: shot name")

    status = sub.add_parser("status", help="per chunk and per frame: done, running, failed")
    status.add_argument("out", help="the job's output folder (holds farm/job.json)")
    status.add_argument("--json", action="store_true", help="print the report as JSON")
    status.add_argument("--frames", action="store_true",
                        help="also list every incomplete frame")

    resubmit = sub.add_parser("resubmit", help="send only the failed chunks again")
    resubmit.add_argument("out", help="the job's output folder (holds farm/job.json)")
    resubmit.add_argument("--sbatch-arg", action="append", default=[], metavar="ARG")


def _options(args: argparse.Namespace) -> tuple[str, ...]:
    options: list[str] = []
    if args.kind == "render":
        for flag in ("size", "camera", "samples"):
            if getattr(args, flag) is not None:
                options += [f"--{flag}", str(getattr(args, flag))]
        if args.format:
            raise RealtimeError("--format is for --kind export; renders write PNG frames")
    else:
        if any(getattr(args, f) is not None for f in ("size", "camera", "samples")):
            raise RealtimeError("--size, --camera and --samples are for --kind render")
        if args.format:
            options += ["--format", args.format]
    return tuple(options)


def _plan(args: argparse.Namespace):
    return make_plan(args.scene, args.frames, args.chunk, args.out, kind=args.kind,
                     options=_options(args), python=args.python)


def run_plan(args: argparse.Namespace) -> int:
    plan = _plan(args)
    if args.json:
        print(json.dumps(plan.to_dict(), indent=2))
        return 0
    chunks = plan.chunks
    print(f"{plan.kind} {plan.scene} frames {plan.first}-{plan.last}: {len(chunks)} chunks "
          f"of {plan.chunk_size}")
    for c in chunks:
        print(f"chunk {c.index} frames {c.label} ({len(c.frames)})")
    return 0


def _name(args: argparse.Namespace, plan) -> str:
    name = args.name or f"realtime_{Path(plan.scene).name}_{plan.kind}"
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}", name):
        raise RealtimeError(f"--name {name!r}: use letters, digits, '_', '.' and '-' "
                            "(it names files and the farm job)")
    return name


def run_submit(args: argparse.Namespace) -> int:
    if args.retries < 0:
        raise RealtimeError(f"--retries {args.retries}: expected 0 or more")
    plan = _plan(args)
    job = Job(plan, args.manager, _name(args, plan), args.retries)
    emit = Path(args.emit) if args.emit else None
    if args.manager == "slurm":
        from realtime.farm import slurm

        job_id, path = slurm.submit(job, args.dry_run, args.sbatch_arg)
        if emit is not None:
            write_atomic(emit, path.read_text(encoding="utf-8"))
        job.files["script"] = str(path)
    elif args.manager == "opencue":
        from realtime.farm import opencue

        job_id, path = opencue.submit(job, args.dry_run, emit, args.show, args.shot)
        job.files["spec"] = str(path)
    else:
        from realtime.farm import openjd

        path = openjd.write_template(job, emit)
        job.files["template"] = str(path)
        try:
            job_id = "dry-run" if args.dry_run else openjd.run_template(job, path)
        except openjd.LocalRunFailed as exc:
            job.submissions.append(Submission(exc.job_id, [c.index for c in plan.chunks]))
            job.save()
            raise
    job.submissions.append(Submission(job_id, [c.index for c in plan.chunks]))
    manifest = job.save()
    print(f"job {job_id} on {args.manager}: {job.name}, {len(plan.chunks)} chunks of "
          f"{plan.chunk_size} (frames {plan.first}-{plan.last}); {path}; manifest {manifest}")
    return 0


def _reports(job: Job):
    from realtime.farm.report import chunk_reports

    if job.manager == "slurm":
        from realtime.farm import slurm

        return chunk_reports(job.plan, slurm.states(job), slurm.ACTIVE)
    return chunk_reports(job.plan)


def run_status(args: argparse.Namespace) -> int:
    job = load_job(args.out)
    reports = _reports(job)
    failed = [r.chunk.index for r in reports if r.state == "failed"]
    if args.json:
        print(json.dumps({"job": job.name, "manager": job.manager,
                          "submissions": [vars(s) for s in job.submissions],
                          "failed": failed, "chunks": [r.to_dict() for r in reports]},
                         indent=2))
    else:
        latest = job.submissions[-1].job_id if job.submissions else "-"
        print(f"{job.name} on {job.manager} (job {latest}), frames {job.plan.first}-"
              f"{job.plan.last}")
        for r in reports:
            print(r.line())
            if args.frames:
                for f in r.incomplete:
                    print(f"  frame {f.frame} {f.state}: {f.detail}")
        if job.manager == "slurm":
            from realtime.farm import slurm

            for index in failed:
                log = slurm.log_path(job, index)
                if log is not None:
                    print(f"  chunk {index} log: {log}")
        done = sum(r.state == "complete" for r in reports)
        print(f"{done}/{len(reports)} chunks complete"
              + (f"; failed: {','.join(map(str, failed))}" if failed else ""))
    return 0 if all(r.state == "complete" for r in reports) else 1


def run_resubmit(args: argparse.Namespace) -> int:
    job = load_job(args.out)
    reports = _reports(job)
    failed = [r.chunk.index for r in reports if r.state == "failed"]
    if not failed:
        active = [r.chunk.index for r in reports if r.state == "active"]
        print("nothing to resubmit: " + (f"chunks {active} still running" if active
                                          else "every chunk is complete"))
        return 0
    if job.manager == "slurm":
        from realtime.farm import slurm

        job_id = slurm.resubmit(job, failed, args.sbatch_arg)
    elif job.manager == "openjd":
        from realtime.farm import openjd

        try:
            job_id = openjd.run_chunks(job, failed)
        except openjd.LocalRunFailed as exc:
            job.submissions.append(Submission(exc.job_id, failed))
            job.save()
            raise
    else:
        raise RealtimeError("OpenCue retries its own frames (maxretries, or Retry in CueGUI "
                            f"and cueadmin); failed chunks here: {failed}")
    job.submissions.append(Submission(job_id, failed))
    job.save()
    print(f"resubmitted chunks {','.join(map(str, failed))} as job {job_id} on {job.manager}")
    return 0


def run(args: argparse.Namespace) -> int:
    return {"plan": run_plan, "submit": run_submit, "status": run_status,
            "resubmit": run_resubmit}[args.farm_command](args)
