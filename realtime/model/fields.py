"""Reading and checking fields of user files (writing them: :mod:`realtime.model.atomic`).

Every check raises :class:`FileFormatError` naming the file, the dotted field and what
is expected, so loaders stay short and their messages stay consistent.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from realtime.errors import FileFormatError

FORMAT_VERSION = 1


class FieldReader:
    """Validated access to one table of a parsed file.

    ``FieldReader(path, data, "limits").number("max_accel", positive=True)`` reads
    ``limits.max_accel`` and fails with ``path: limits.max_accel: ...`` when it is wrong.
    """

    def __init__(self, path: str | Path, data: Any, prefix: str = "") -> None:
        self.path = path
        self.prefix = prefix
        if not isinstance(data, Mapping):
            raise FileFormatError(path, prefix or None, f"expected a table, got {_kind(data)}")
        self.data = data

    def name(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def fail(self, key: str, problem: str) -> FileFormatError:
        return FileFormatError(self.path, self.name(key), problem)

    def has(self, key: str) -> bool:
        return key in self.data and self.data[key] is not None

    def table(self, key: str, required: bool = False) -> FieldReader | None:
        if not self.has(key):
            if required:
                raise self.fail(key, "missing table")
            return None
        return FieldReader(self.path, self.data[key], self.name(key))

    def number(
        self,
        key: str,
        default: float | None = None,
        *,
        required: bool = False,
        positive: bool = False,
        non_negative: bool = False,
        low: float | None = None,
        high: float | None = None,
    ) -> float | None:
        if not self.has(key):
            if required:
                raise self.fail(key, "missing field (expected a number)")
            return default
        value = self.data[key]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(key, f"expected a number, got {_kind(value)}")
        value = float(value)
        if not math.isfinite(value):
            raise self.fail(key, f"expected a finite number, got {value}")
        if positive and value <= 0:
            raise self.fail(key, f"must be greater than zero, got {value:g}")
        if non_negative and value < 0:
            raise self.fail(key, f"must not be negative, got {value:g}")
        if low is not None and value < low or high is not None and value > high:
            raise self.fail(key, f"must lie in [{low:g}, {high:g}], got {value:g}")
        return value

    def string(self, key: str, default: str | None = None, *, required: bool = False,
               choices: tuple[str, ...] | None = None) -> str | None:
        if not self.has(key):
            if required:
                raise self.fail(key, "missing field (expected a string)")
            return default
        value = self.data[key]
        if not isinstance(value, str) or not value:
            raise self.fail(key, f"expected a non-empty string, got {_kind(value)}")
        if choices is not None and value not in choices:
            raise self.fail(key, f"expected one of {', '.join(choices)}, got {value!r}")
        return value

    def boolean(self, key: str, default: bool = False) -> bool:
        if not self.has(key):
            return default
        value = self.data[key]
        if not isinstance(value, bool):
            raise self.fail(key, f"expected true or false, got {_kind(value)}")
        return value

    def vector(self, key: str, size: int, default: tuple[float, ...] | None = None,
               *, required: bool = False) -> tuple[float, ...] | None:
        if not self.has(key):
            if required:
                raise self.fail(key, f"missing field (expected {size} numbers)")
            return default
        value = self.data[key]
        if not isinstance(value, list | tuple) or len(value) != size:
            raise self.fail(key, f"expected a list of {size} numbers, got {_kind(value)}")
        out = []
        for item in value:
            bad = isinstance(item, bool) or not isinstance(item, int | float)
            if bad or not math.isfinite(item):
                raise self.fail(key, f"expected {size} finite numbers, got {value!r}")
            out.append(float(item))
        return tuple(out)

    def format_version(self) -> None:
        if not self.has("format"):
            raise self.fail("format", f"missing field (expected format = {FORMAT_VERSION})")
        value = self.data["format"]
        if isinstance(value, bool) or value != FORMAT_VERSION:
            raise self.fail(
                "format", f"unknown format {value!r}; this version reads format {FORMAT_VERSION}"
            )

    def reject_unknown(self, known: set[str]) -> None:
        """Fail on misspelt keys: a silently ignored ``max_sped_kmh`` costs a day."""
        unknown = sorted(set(self.data) - known)
        if unknown:
            expected = ", ".join(sorted(known))
            raise self.fail(unknown[0], f"unknown field; expected one of {expected}")


def _kind(value: Any) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, str):
        return f"a string ({value!r})"
    if isinstance(value, list | tuple):
        return f"a list of {len(value)}"
    if isinstance(value, Mapping):
        return "a table"
    return f"{type(value).__name__} ({value!r})"


def read_text(path: str | Path) -> str:
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FileFormatError(path, None, "file not found") from None
    except IsADirectoryError:
        raise FileFormatError(path, None, "is a folder, expected a file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise FileFormatError(path, None, f"cannot read: {exc}") from None
