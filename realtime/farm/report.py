"""What is done: per frame from the output's manifest, per chunk with the manager's state.

A chunk is ``complete`` when every frame in it is (the manager's word alone is not
enough: a task can end well and leave a frame damaged), ``active`` while the manager still
runs or queues it, and ``failed`` otherwise (failed, cancelled, timed out, forgotten by the
manager, or ended with frames missing); ``farm resubmit`` sends the failed chunks again.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path

from realtime.farm.manifest import FrameState, FrameStore
from realtime.farm.plan import Chunk, FarmPlan

COMPLETE, ACTIVE, FAILED = "complete", "active", "failed"


def render_store(scene, out: str | Path, options: list[str] | tuple[str, ...]) -> FrameStore:
    """The frame store a render of ``scene`` with these command-line options writes."""
    from realtime.commands import render
    from realtime.farm.manifest import render_key
    from realtime.render.offscreen import parse_size

    parser = argparse.ArgumentParser(add_help=False)
    render.add_arguments(parser)
    args, _ = parser.parse_known_args(["scene", *options])
    width, height = parse_size(args.size)
    settings = render.render_settings(width, height, args.camera, args.samples)
    return FrameStore(out, render_key(scene, settings))


@dataclass
class ChunkReport:
    chunk: Chunk
    state: str
    manager_state: str | None = None
    frames: list[FrameState] = field(default_factory=list)

    @property
    def incomplete(self) -> list[FrameState]:
        return [f for f in self.frames if not f.complete]

    def line(self) -> str:
        done = len(self.frames) - len(self.incomplete)
        where = f" ({self.manager_state})" if self.manager_state else ""
        return (f"chunk {self.chunk.index} frames {self.chunk.label}: {self.state}{where}, "
                f"{done}/{len(self.frames)} frames complete")

    def to_dict(self) -> dict:
        return {"index": self.chunk.index, "first": self.chunk.first, "last": self.chunk.last,
                "state": self.state, "manager_state": self.manager_state,
                "incomplete": [{"frame": f.frame, "state": f.state, "detail": f.detail}
                               for f in self.incomplete]}


def export_states(plan: FarmPlan, chunk: Chunk) -> list[FrameState]:
    """An export chunk is one file (or folder), written atomically by the exporter."""
    path = Path(plan.export_path(str(chunk.first), str(chunk.last)))
    done = path.is_dir() and any(path.iterdir()) if path.suffix == "" else path.is_file()
    state = "complete" if done else "missing"
    return [FrameState(f, state, "" if done else f"{path.name} not written")
            for f in chunk.frames]


def chunk_reports(plan: FarmPlan, manager_states: dict[int, str] | None = None,
                  active: set[str] = frozenset()) -> list[ChunkReport]:
    from realtime.model.scene import load_scene

    store = None
    if plan.kind == "render":
        store = render_store(load_scene(plan.scene), plan.out, plan.options)
    reports = []
    for chunk in plan.chunks:
        frames = store.states(chunk.frames) if store else export_states(plan, chunk)
        manager = (manager_states or {}).get(chunk.index)
        if all(f.complete for f in frames):
            state = COMPLETE
        elif manager in active:
            state = ACTIVE
        else:
            state = FAILED
        reports.append(ChunkReport(chunk, state, manager, frames))
    return reports
