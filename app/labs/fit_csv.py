"""Samples for a fit from CSV text (``POST /api/v1/fits/csv``, body ``text/csv``).

Accepted: comma-, semicolon- or tab-separated numbers, one sample per line; lines starting with
``#`` are comments (a simulated-twin run's export says so in its first line).

- With a header line: columns named ``u`` and ``y_deg`` (any order, any case), optionally
  ``t_s``; other columns (a run export's ``r``, states) are ignored. A run's CSV export
  (``GET /api/v1/runs/{id}/data?format=csv``) is accepted as it is.
- Without a header: two columns ``u, y_deg``, or three ``t_s, u, y_deg`` — what MATLAB's
  ``writematrix([u y], 'run.csv')`` or ``writematrix([t u y], 'run.csv')`` writes.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np

from app.labs.errors import LabInputError
from app.labs.fit_schemas import MAX_UPLOAD
from app.labs.validate import FloatArray

MAX_BYTES = 16 * 1024 * 1024
DELIMITERS = (",", ";", "\t")


@dataclass(frozen=True)
class CsvSamples:
    """The columns found: ``u``, ``y_deg`` and ``t_s`` (None when absent)."""

    u: FloatArray
    y_deg: FloatArray
    t_s: FloatArray | None


def _delimiter(line: str) -> str:
    return next((d for d in DELIMITERS if d in line), ",")


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _columns(header: list[str] | None, width: int) -> dict[str, int]:
    if header is None:
        if width == 2:
            return {"u": 0, "y_deg": 1}
        if width == 3:
            return {"t_s": 0, "u": 1, "y_deg": 2}
        raise LabInputError(
            "csv", f"without a header needs 2 (u, y_deg) or 3 (t_s, u, y_deg) columns, got {width}"
        )
    names = [h.strip().strip('"').strip("'").lower() for h in header]
    missing = [n for n in ("u", "y_deg") if n not in names]
    if missing:
        raise LabInputError("csv", f"has no column {missing[0]!r} (columns: {', '.join(names)})")
    return {n: names.index(n) for n in ("t_s", "u", "y_deg") if n in names}


def parse(raw: bytes) -> CsvSamples:
    """Parse CSV bytes (UTF-8); raises ``LabInputError`` (field ``csv``) saying what is wrong."""
    if len(raw) > MAX_BYTES:
        raise LabInputError("csv", f"is larger than {MAX_BYTES // (1024 * 1024)} MB")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise LabInputError("csv", "must be UTF-8 text") from err
    lines = [line for line in text.splitlines() if line.strip() and not line.startswith("#")]
    if not lines:
        raise LabInputError("csv", "is empty")
    delimiter = _delimiter(lines[0])
    first = lines[0].split(delimiter)
    header = None if all(_is_number(c) for c in first) else first
    body = lines[1:] if header is not None else lines
    if len(body) > MAX_UPLOAD:
        raise LabInputError("csv", f"has more than {MAX_UPLOAD} samples")
    columns = _columns(header, len(first))
    table = _table(body, delimiter, len(first))
    return CsvSamples(
        u=table[:, columns["u"]],
        y_deg=table[:, columns["y_deg"]],
        t_s=table[:, columns["t_s"]] if "t_s" in columns else None,
    )


def _table(body: list[str], delimiter: str, width: int) -> FloatArray:
    if not body:
        raise LabInputError("csv", "has a header but no samples")
    try:
        table = np.loadtxt(io.StringIO("\n".join(body)), delimiter=delimiter, ndmin=2)
    except ValueError as err:
        raise LabInputError("csv", f"has a line that is not {width} numbers: {err}") from err
    if table.shape[1] != width:
        raise LabInputError("csv", f"lines must all have {width} columns")
    if not np.all(np.isfinite(table)):
        raise LabInputError("csv", "must contain only finite numbers")
    return np.asarray(table, dtype=np.float64)
