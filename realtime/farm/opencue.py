"""OpenCue: an outline with one Shell layer over the shot's range, in chunks of N frames.

Built with OpenCue's own PyOutline (``opencue-pyoutline``) and serialised by its Cue
backend into the job spec XML that Cuebot accepts. The layer's command is our chunk
command with OpenCue's frame tokens ``#FRAME_START#`` and ``#FRAME_END#``, which RQD fills
in per chunk, so OpenCue's chunks are exactly our plan's (same start, same size).
Submitting (without ``--dry-run``) launches the outline through PyCue, which needs a
reachable Cuebot (``CUEBOT_HOSTS`` or opencue.yaml).
"""

from __future__ import annotations

from pathlib import Path

from realtime.errors import RealtimeError
from realtime.farm.job import Job, farm_dir

FRAME_START = "#FRAME_START#"
FRAME_END = "#FRAME_END#"


def _outline_modules():
    try:
        import outline
        import outline.cuerun
        import outline.modules.shell
    except ImportError as exc:
        raise RealtimeError(f"OpenCue's PyOutline is not installed ({exc}); install the "
                            "project's farm extra: pip install -e '.[farm]'") from None
    return outline


def launcher(job: Job, show: str | None = None, shot: str | None = None):
    """The PyOutline launcher of the job: one Shell layer, range and chunk from the plan."""
    outline = _outline_modules()
    # Outline's set-up writes a session folder; keep it beside the job, not in $HOME.
    sessions = farm_dir(job.plan.out) / "opencue" / "sessions"
    sessions.mkdir(parents=True, exist_ok=True)
    outline.config.set("outline", "session_dir", str(sessions))
    plan = job.plan
    kwargs = {"name": job.name}
    if show:
        kwargs["show"] = show
    if shot:
        kwargs["shot"] = shot
    ol = outline.Outline(**kwargs)
    layer = outline.modules.shell.Shell(
        plan.kind, command=plan.command(FRAME_START, FRAME_END),
        range=f"{plan.first}-{plan.last}", chunk=plan.chunk_size)
    ol.add_layer(layer)
    return outline.cuerun.OutlineLauncher(ol, nomail=True, maxretries=job.retries)


def spec(job: Job, show: str | None = None, shot: str | None = None) -> str:
    """The OpenCue job spec (XML) from the library's own serialiser."""
    return launcher(job, show, shot).serialize(use_pycuerun=False)


def submit(job: Job, dry_run: bool, emit: Path | None = None, show: str | None = None,
           shot: str | None = None) -> tuple[str, Path]:
    from realtime.model.atomic import write_atomic

    text = spec(job, show, shot)
    path = emit or farm_dir(job.plan.out) / "opencue" / f"{job.name}.xml"
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, text.encode())
    if dry_run:
        return "dry-run", path
    try:
        jobs = launcher(job, show, shot).launch(use_pycuerun=False)
    except Exception as exc:  # PyCue raises its own connection errors
        raise RealtimeError(f"OpenCue did not take the job ({exc}); is Cuebot reachable "
                            f"(CUEBOT_HOSTS)? The spec is in {path}") from None
    ids = [j.id() for j in (jobs if isinstance(jobs, list | tuple) else [jobs])]
    return ",".join(ids), path

