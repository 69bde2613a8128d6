"""Errors that reach the user: each names the file, the field and what is expected."""

from __future__ import annotations

from pathlib import Path


class RealtimeError(Exception):
    """Base class for errors the command line reports as one clear line."""


class FileFormatError(RealtimeError, ValueError):
    """A user file is missing, unreadable or holds a value that is not allowed.

    The message reads ``FILE: FIELD: PROBLEM`` so the user knows where to look and what
    to write instead.
    """

    def __init__(self, path: str | Path | None, field: str | None, problem: str) -> None:
        self.path = None if path is None else str(path)
        self.field = field
        self.problem = problem
        where = [p for p in (self.path, field) if p]
        super().__init__(": ".join([*where, problem]))


class InputError(RealtimeError, ValueError):
    """A value given through the Python API (or a command's option) that is not allowed."""


class SolveError(RealtimeError):
    """The solver could not produce a finite result for valid input (a bug to report)."""
