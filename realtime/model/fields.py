"""Reading and checking fields of user files (writing them: :mod:`realtime.model.atomic`).

Every check raises :class:`FileFormatError` naming the file, the dotted field and what
is expected, so loaders stay short and their messages stay consistent.
"""

from __future__ import annotations

import math
import stat
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from realtime.errors import FileFormatError
from realtime.model.bounds import MAX_BINARY_BYTES, MAX_NESTING, MAX_TEXT_BYTES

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
        try:
            value = float(value)
        except OverflowError:
            raise self.fail(key, "number too large (expected a finite number)") from None
        if not math.isfinite(value):
            raise self.fail(key, f"expected a finite number, got {value}")
        if positive and value <= 0:
            raise self.fail(key, f"must be greater than zero, got {value:g}")
        if non_negative and value < 0:
            raise self.fail(key, f"must not be negative, got {value:g}")
        if low is not None and value < low or high is not None and value > high:
            if low is None:
                raise self.fail(key, f"must be at most {high:g}, got {value:g}")
            if high is None:
                raise self.fail(key, f"must be at least {low:g}, got {value:g}")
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
            if not bad and isinstance(item, int) and abs(item) > 1e300:
                bad = True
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


def open_regular(path: str | Path, limit: int) -> tuple[Path, int]:
    """Check that ``path`` names a regular file of at most ``limit`` bytes; return it and
    its size. Devices, FIFOs and sockets (``/dev/zero``, a pipe) are refused before they
    are opened: reading them never ends or blocks. Symlink loops, NUL bytes and
    over-long names give the same kind of one-line error."""
    from realtime.model.atomic import check_path

    path = check_path(path)
    try:
        info = path.stat()
    except FileNotFoundError:
        raise FileFormatError(path, None, "file not found") from None
    except OSError as exc:
        raise FileFormatError(path, None, f"cannot read: {exc.strerror or exc}") from None
    if stat.S_ISDIR(info.st_mode):
        raise FileFormatError(path, None, "is a folder, expected a file")
    if not stat.S_ISREG(info.st_mode):
        raise FileFormatError(path, None, "is a device, FIFO or socket; expected a regular file")
    if info.st_size > limit:
        raise FileFormatError(path, None, f"file is {info.st_size / 1e6:.1f} MB; files of at "
                              f"most {limit / 1e6:.0f} MB are read")
    return path, info.st_size


def read_bytes(path: str | Path, limit: int = MAX_BINARY_BYTES) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes (see :func:`open_regular`)."""
    path, _size = open_regular(path, limit)
    try:
        with open(path, "rb") as f:
            data = f.read(limit + 1)
    except OSError as exc:
        raise FileFormatError(path, None, f"cannot read: {exc.strerror or exc}") from None
    if len(data) > limit:
        raise FileFormatError(path, None, f"file grew past {limit / 1e6:.0f} MB while read")
    return data


def read_text(path: str | Path, limit: int = MAX_TEXT_BYTES) -> str:
    """The UTF-8 text of a regular file of at most ``limit`` bytes."""
    data = read_bytes(path, limit)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FileFormatError(path, None, f"cannot read: not UTF-8 text ({exc.reason} at "
                              f"byte {exc.start})") from None


def parse_document(path: str | Path, text: str, kind: str) -> Any:
    """Parse ``text`` as ``"json"`` or ``"toml"``: a clear error for broken syntax, numbers
    too long to convert, and nesting deeper than :data:`MAX_NESTING` (checked first)."""
    import json
    import tomllib

    depth = _nesting(text)
    if depth > MAX_NESTING:
        raise FileFormatError(path, None, f"nested {depth} levels deep; at most {MAX_NESTING}")
    try:
        return json.loads(text) if kind == "json" else tomllib.loads(text)
    except (ValueError, RecursionError) as exc:  # JSONDecodeError, TOMLDecodeError, digits
        name = "JSON" if kind == "json" else "TOML"
        raise FileFormatError(path, None, f"not valid {name}: {exc}") from None


def _nesting(text: str) -> int:
    """An upper bound of the bracket nesting depth (brackets in strings count too)."""
    import numpy as np

    raw = np.frombuffer(text.encode("utf-8", "surrogatepass"), dtype=np.uint8)
    if raw.size == 0:
        return 0
    step = (np.isin(raw, (0x5B, 0x7B)).astype(np.int64)
            - np.isin(raw, (0x5D, 0x7D)).astype(np.int64))
    return int(np.cumsum(step).max(initial=0))
