"""Rows of numbers from a CSV file, each checked, with errors naming the file, line and column."""

from __future__ import annotations

import csv
import math
from collections.abc import Iterator, Sequence
from pathlib import Path

from realtime.errors import FileFormatError


def number_rows(reader: csv.reader, columns: Sequence[str], path: str | Path, max_rows: int,
                largest: float = math.inf) -> Iterator[tuple[int, list[float]]]:
    """``(line, values)`` for every non-blank row after the header: one finite number per
    column, at most ``largest`` in size, at most ``max_rows`` rows."""
    count = 0
    for row in reader:
        line = reader.line_num
        if not row or all(not c.strip() for c in row):
            continue
        if count >= max_rows:
            raise FileFormatError(path, f"line {line}", f"more than {max_rows} rows")
        if len(row) != len(columns):
            raise FileFormatError(path, f"line {line}",
                                  f"expected {len(columns)} values, got {len(row)}")
        values = []
        for name, cell in zip(columns, row, strict=True):
            try:
                value = float(cell)
            except ValueError:
                raise FileFormatError(path, f"line {line}: {name}",
                                      f"expected a number, got {cell.strip()!r}") from None
            if not math.isfinite(value) or abs(value) > largest:
                bound = "" if math.isinf(largest) else f" of at most {largest:g}"
                raise FileFormatError(path, f"line {line}: {name}",
                                      f"expected a finite number{bound}, got {cell.strip()}")
            values.append(value)
        count += 1
        yield line, values
