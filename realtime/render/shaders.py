"""Shader registry: GLSL programs loaded by name from ``shaders/``, with hot reload.

A program ``NAME`` is ``shaders/NAME.vert`` + ``shaders/NAME.frag`` (+ ``NAME.geom`` when
present). Sources may pull shared code in with ``#include "FILE.glsl"`` (relative to
the shaders folder). :meth:`ShaderRegistry.reload_changed` recompiles programs whose
files changed and swaps a program in only if it compiled: on failure the old program
keeps running and the error is kept in :attr:`ShaderRegistry.errors`.
"""

from __future__ import annotations

import re
from pathlib import Path

import moderngl

from realtime.errors import RealtimeError

SHADER_DIR = Path(__file__).resolve().parents[2] / "shaders"
_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$', re.MULTILINE)
STAGES = {"vertex_shader": ".vert", "fragment_shader": ".frag", "geometry_shader": ".geom"}


class ShaderError(RealtimeError):
    """A shader file is missing or does not compile."""


class ShaderRegistry:
    """Compiles and caches programs by name; ``release()`` frees them all."""

    def __init__(self, ctx: moderngl.Context, folder: Path = SHADER_DIR) -> None:
        self.ctx = ctx
        self.folder = Path(folder)
        self.programs: dict[str, moderngl.Program] = {}
        self.errors: dict[str, str] = {}
        self._files: dict[str, dict[Path, float]] = {}

    def get(self, name: str) -> moderngl.Program:
        """The compiled program ``name``; compiles it on first use (raises ShaderError)."""
        if name not in self.programs:
            program, files = self._compile(name)
            self.programs[name] = program
            self._files[name] = files
        return self.programs[name]

    __getitem__ = get

    def _read(self, path: Path, files: dict[Path, float], depth: int = 0) -> str:
        if depth > 8:
            raise ShaderError(f"{path}: #include nested too deeply")
        if not path.exists():
            raise ShaderError(f"{path}: shader file not found")
        files[path] = path.stat().st_mtime
        text = path.read_text(encoding="utf-8")
        return _INCLUDE.sub(lambda m: self._read(self.folder / m.group(1), files, depth + 1), text)

    def _compile(self, name: str) -> tuple[moderngl.Program, dict[Path, float]]:
        files: dict[Path, float] = {}
        sources = {}
        for stage, ext in STAGES.items():
            path = self.folder / f"{name}{ext}"
            if path.exists() or stage != "geometry_shader":
                sources[stage] = self._read(path, files)
        try:
            program = self.ctx.program(**sources)
        except Exception as exc:  # moderngl reports compile/link errors as plain Exception
            raise ShaderError(f"shader program {name!r} ({self.folder}) failed: {exc}") from None
        return program, files

    def changed(self) -> list[str]:
        """Names of loaded programs whose files (includes too) changed on disk."""
        out = []
        for name, files in self._files.items():
            for path, mtime in files.items():
                if not path.exists() or path.stat().st_mtime != mtime:
                    out.append(name)
                    break
        return out

    def reload_changed(self) -> list[str]:
        """Recompile changed programs; return those swapped in. Failures keep the old one."""
        swapped = []
        for name in self.changed():
            try:
                program, files = self._compile(name)
            except ShaderError as exc:
                self.errors[name] = str(exc)
                # Remember the broken files' times so we retry only after the next edit.
                self._files[name] = {p: (p.stat().st_mtime if p.exists() else -1.0)
                                     for p in self._files[name]}
                continue
            self.programs[name].release()
            self.programs[name] = program
            self._files[name] = files
            self.errors.pop(name, None)
            swapped.append(name)
        return swapped

    def release(self) -> None:
        for program in self.programs.values():
            program.release()
        self.programs.clear()
        self._files.clear()


_KEPT = (bytes, tuple, float, int, str)  # values compared to the last one written


def set_uniforms(program: moderngl.Program, **values: object) -> None:
    """Set uniforms that the program uses; GLSL drops unused ones, so skip those.

    A program keeps its uniforms' values, so one equal to the last value written to it
    here (kept in the program's ``extra``) is not written again: most of a frame's uniforms
    (colours, fog, textures) do not change, and each write is a few microseconds of Python.
    """
    written = program.extra
    if written is None:
        written = program.extra = {}
    for key, value in values.items():
        if type(value) in _KEPT and written.get(key) == value:
            continue
        if key not in program:
            continue
        member = program[key]
        if isinstance(value, bytes):
            member.write(value)
        else:
            member.value = value
        written[key] = value if type(value) in _KEPT else None
