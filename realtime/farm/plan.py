"""Chunk planning: a shot's frame range cut into chunks, and the command each chunk runs.

The plan is ours, not the manager's, so every manager renders the same chunks and
``farm status``, ``resubmit`` and ``verify`` speak of the same numbers. Planning has no
side effects: it reads the scene to learn its frame range and returns data.

A chunk's command is ``run.py render SCENE --frames A-B --out DIR --skip-complete ...``
(or ``run.py export ...``), with A and B given as tokens so each manager can put in its
own frame variables (Slurm: shell variables, OpenCue: ``#FRAME_START#``/``#FRAME_END#``,
OpenJD: task parameters).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from realtime.errors import RealtimeError
from realtime.model.bounds import MAX_FRAMES

REPO = Path(__file__).resolve().parents[2]
KINDS = ("render", "export")
EXPORT_SUFFIX = {"usd": ".usdc", "gltf": ".glb", "csv": ".csv", "chan": ""}


@dataclass(frozen=True)
class Chunk:
    index: int
    first: int
    last: int

    @property
    def frames(self) -> range:
        return range(self.first, self.last + 1)

    @property
    def label(self) -> str:
        return f"{self.first}-{self.last}"


def plan_chunks(first: int, last: int, size: int) -> tuple[Chunk, ...]:
    """``first..last`` (inclusive) in chunks of ``size`` frames; the last may be shorter."""
    if size < 1:
        raise RealtimeError(f"--chunk {size}: expected a whole number of frames, 1 or more")
    if last < first:
        raise RealtimeError(f"frames {first}-{last}: the first frame is after the last")
    if last - first + 1 > MAX_FRAMES:
        raise RealtimeError(f"frames {first}-{last}: at most {MAX_FRAMES} frames in one job")
    starts = range(first, last + 1, size)
    return tuple(Chunk(i, a, min(a + size - 1, last)) for i, a in enumerate(starts))


@dataclass(frozen=True)
class FarmPlan:
    """What a farm job runs: the scene, the kind, the chunks and the command's options."""

    scene: str  # absolute scene folder
    kind: str
    first: int
    last: int
    chunk_size: int
    out: str  # absolute output folder
    options: tuple[str, ...] = ()  # extra command-line options for every chunk
    python: str = sys.executable
    run_py: str = str(REPO / "run.py")

    @property
    def chunks(self) -> tuple[Chunk, ...]:
        return plan_chunks(self.first, self.last, self.chunk_size)

    def command(self, first: str, last: str) -> list[str]:
        """The chunk command with ``first``/``last`` as the manager's frame tokens."""
        head = [self.python, self.run_py, self.kind, self.scene, "--frames", f"{first}-{last}"]
        if self.kind == "render":
            return [*head, "--out", self.out, "--skip-complete", *self.options]
        return [*head, "--out", self.export_path(first, last), *self.options]

    def chunk_command(self, chunk: Chunk) -> list[str]:
        return self.command(str(chunk.first), str(chunk.last))

    def export_path(self, first: str, last: str) -> str:
        fmt = self.options[self.options.index("--format") + 1]
        name = Path(self.scene).name
        return str(Path(self.out) / f"{name}_{first}-{last}{EXPORT_SUFFIX[fmt]}")

    def to_dict(self) -> dict[str, Any]:
        return {"scene": self.scene, "kind": self.kind, "frames": f"{self.first}-{self.last}",
                "chunk_size": self.chunk_size, "out": self.out, "options": list(self.options),
                "python": self.python, "run_py": self.run_py,
                "chunks": [{"index": c.index, "first": c.first, "last": c.last,
                            "command": self.chunk_command(c)} for c in self.chunks]}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FarmPlan:
        first, _, last = str(data["frames"]).partition("-")
        return cls(scene=data["scene"], kind=data["kind"], first=int(first), last=int(last),
                   chunk_size=int(data["chunk_size"]), out=data["out"],
                   options=tuple(data.get("options", ())),
                   python=data.get("python", sys.executable),
                   run_py=data.get("run_py", str(REPO / "run.py")))


def make_plan(scene: str | Path, frames: str | None, chunk: int, out: str | Path, *,
              kind: str = "render", options: tuple[str, ...] = (),
              python: str | None = None) -> FarmPlan:
    """Check the scene and the range (default: until every vehicle rests) and cut it into chunks."""
    from realtime.model.frame_range import parse_frame_range
    from realtime.model.scene import load_scene, resolve_scene_file
    from realtime.solver.scene import default_frame_count

    if kind not in KINDS:
        raise RealtimeError(f"--kind {kind!r}: expected one of {', '.join(KINDS)}")
    if kind == "export" and "--format" not in options:
        raise RealtimeError("--kind export needs --format usd|gltf|chan|csv")
    folder = resolve_scene_file(scene).parent.resolve()
    loaded = load_scene(folder)
    frame_range = parse_frame_range(frames, default_frame_count(loaded))
    plan_chunks(frame_range.start, frame_range.stop - 1, chunk)  # check the chunk size
    return FarmPlan(scene=str(folder), kind=kind, first=frame_range.start,
                    last=frame_range.stop - 1, chunk_size=chunk,
                    out=str(Path(out).resolve()), options=tuple(options),
                    python=python or sys.executable)
