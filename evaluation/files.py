"""Writing results: text, CSV and JSON files written atomically (temp file + ``os.replace``).

Results are what a reader of a report trusts, so a crash never leaves half a table: every
file is written beside its target under a temporary name and moved into place.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from simcore.atomic import atomic_write_text


def write_text(path: Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns ``path``."""
    return atomic_write_text(path, text)


def _cell(value: Any) -> Any:
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.6g}"
    return value


def write_csv(path: Path, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> Path:
    """Write a CSV table atomically (floats with 6 significant digits, NaN as empty)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        if len(row) != len(header):
            raise ValueError(f"row {list(row)!r} has {len(row)} cells for {len(header)} columns in {path}")
        writer.writerow([_cell(v) for v in row])
    return write_text(path, buffer.getvalue())


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if hasattr(value, "tolist"):  # numpy scalars and arrays
        return _jsonable(value.tolist())
    if isinstance(value, Path):
        return str(value)
    return value


def write_json(path: Path, data: Any) -> Path:
    """Write ``data`` as indented JSON atomically (NaN and inf become null)."""
    return write_text(path, json.dumps(_jsonable(data), indent=2, allow_nan=False) + "\n")


def read_csv_columns(path: Path) -> dict[str, list[str]]:
    """A CSV file as ``{column: [cells]}`` (the metrics CSVs are small; no pandas)."""
    with Path(path).open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            raise ValueError(f"{path} is empty (no header row)")
        columns: dict[str, list[str]] = {name: [] for name in header}
        for row in reader:
            for name, cell in zip(header, row, strict=False):
                columns[name].append(cell)
    return columns


def to_floats(cells: Sequence[str]) -> list[float]:
    """CSV cells as floats; empty or unparsable cells become NaN."""
    out = []
    for cell in cells:
        try:
            out.append(float(cell))
        except ValueError:
            out.append(float("nan"))
    return out
