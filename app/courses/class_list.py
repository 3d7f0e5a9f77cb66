"""Reading a class list: a CSV file with a header, one student per row.

The format (documented in the README)::

    username,display_name,email,group,team
    ann,Ann Smith,ann@uni.example,A,Team 1
    ben,Ben Jones,,A,Team 1

- The first non-blank line is the header; only ``username`` is required. Column names are
  case-insensitive; ``name`` is accepted for ``display_name`` and ``e-mail`` for ``email``.
- Cells are separated by ``,``, ``;`` (spreadsheets in many locales) or tabs, whichever the
  header uses; quote a cell that contains the separator (``"Smith, Ann"``).
- UTF-8, with or without a byte-order mark (Excel's "CSV UTF-8"). Blank lines are skipped.

:func:`parse` checks the file on its own (shape, fields, duplicates); what the rows mean for a
course (existing teams, sizes, groups) is :mod:`app.courses.class_import`'s business.
"""

from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass

from app.core.inputs import control_characters
from app.courses.schemas import GROUP_NAME, USERNAME

COLUMNS = ("username", "display_name", "email", "group", "team")
ALIASES = {"name": "display_name", "displayname": "display_name", "e_mail": "email"}
MAX_ROWS = 2000
_EMAIL = re.compile(r"^[^@\s]+@[^@\s]+\.[^@\s]+$")
_LIMITS = {"display_name": 128, "email": 254, "team": 64}


@dataclass(frozen=True)
class RowError:
    """Why a line of the file cannot be imported; ``field`` is a column (None: the whole row)."""

    line: int
    field: str | None
    reason: str
    kind: str
    """``malformed``, ``missing``, ``invalid``, ``duplicate``, ``conflict``, ``team_size`` or
    ``unknown_group``."""


@dataclass(frozen=True)
class ClassListRow:
    """One student as the file lists them (cells trimmed; empty optional cells are None)."""

    line: int
    username: str
    display_name: str | None
    email: str | None
    group: str | None
    team: str | None


def _decode(data: bytes) -> tuple[str | None, list[RowError]]:
    try:
        return data.decode("utf-8-sig"), []
    except UnicodeDecodeError as err:
        line = data[: err.start].count(b"\n") + 1
        reason = f"is not UTF-8 text (byte 0x{data[err.start]:02x}): save the file as CSV UTF-8"
        return None, [RowError(line, None, reason, "malformed")]


def _delimiter(header: str) -> str:
    counts = {d: header.count(d) for d in (",", ";", "\t")}
    best = max(counts, key=lambda d: counts[d])
    return best if counts[best] else ","


def _column(name: str) -> str:
    key = re.sub(r"[\s-]+", "_", name.strip().lower())
    return ALIASES.get(key, key)


def _header(cells: list[str], line: int) -> tuple[list[str], list[RowError]]:
    names = [_column(c) for c in cells]
    if not set(names) & set(COLUMNS):
        reason = "the first line must be a header naming the columns, e.g. " + ",".join(COLUMNS)
        return names, [RowError(line, None, reason, "missing")]
    errors = []
    for name in names:
        if name and name not in COLUMNS:
            known = ", ".join(COLUMNS)
            errors.append(RowError(line, name, f"unknown column (known: {known})", "malformed"))
        elif name and names.count(name) > 1:
            errors.append(RowError(line, name, "column named twice", "malformed"))
    if "username" not in names:
        reason = "the first line must be a header naming the columns, e.g. " + ",".join(COLUMNS)
        errors.append(RowError(line, "username", reason, "missing"))
    return names, errors


def _check(field: str, value: str, line: int) -> RowError | None:
    refused = control_characters(value)
    if refused:
        return RowError(line, field, refused, "invalid")
    limit = _LIMITS.get(field)
    if limit is not None and len(value) > limit:
        return RowError(line, field, f"is longer than {limit} characters", "invalid")
    if field == "username" and not re.match(USERNAME, value):
        reason = "must be 1-64 letters, digits or . _ @ - (no spaces), starting with a letter"
        return RowError(line, field, reason + " or digit", "invalid")
    if field == "email" and not _EMAIL.match(value):
        return RowError(line, field, f"{value!r} is not an e-mail address", "invalid")
    if field == "group" and not re.match(GROUP_NAME, value):
        reason = f"{value!r} is not a valid group name (1-32 letters, digits, spaces, _ . -)"
        return RowError(line, field, reason, "invalid")
    return None


def _row(
    names: list[str], cells: list[str], line: int
) -> tuple[ClassListRow | None, list[RowError]]:
    if len(cells) > len(names) and not any(c.strip() for c in cells[len(names) :]):
        cells = cells[: len(names)]  # spreadsheets write trailing separators
    if len(cells) != len(names):
        reason = f"has {len(cells)} cells but the header has {len(names)} columns"
        return None, [RowError(line, None, reason, "malformed")]
    values = {n: c.strip() for n, c in zip(names, cells, strict=True) if n}
    if not values.get("username"):
        return None, [RowError(line, "username", "is empty", "missing")]
    errors = [e for f, v in values.items() if v and (e := _check(f, v, line)) is not None]
    row = ClassListRow(
        line=line,
        username=values["username"],
        display_name=values.get("display_name") or None,
        email=values.get("email") or None,
        group=values.get("group") or None,
        team=values.get("team") or None,
    )
    return (None if errors else row), errors


def _duplicates(rows: list[ClassListRow]) -> list[RowError]:
    first: dict[str, int] = {}
    errors = []
    for row in rows:
        key = row.username.lower()
        if key in first:
            reason = f"{row.username!r} is listed twice (also on line {first[key]})"
            errors.append(RowError(row.line, "username", reason, "duplicate"))
        else:
            first[key] = row.line
    return errors


def parse(data: bytes) -> tuple[list[ClassListRow], list[RowError]]:
    """The good rows of a class list and every problem found in the file on its own.

    Line numbers count the file's physical lines from 1 (the header is usually line 1); a row
    with a quoted line break is reported at its first line.
    """
    text, errors = _decode(data)
    if text is None:
        return [], errors
    lines = io.StringIO(text, newline="")
    first = next((line for line in text.splitlines() if line.strip()), "")
    reader = csv.reader(lines, delimiter=_delimiter(first), strict=True)
    names: list[str] | None = None
    rows: list[ClassListRow] = []
    line = header_line = 1
    try:
        for cells in reader:
            start, line = line, reader.line_num + 1
            if not any(c.strip() for c in cells):
                continue
            if names is None:
                header_line = start
                names, errors = _header(cells, start)
                if errors:
                    return [], errors
                continue
            row, problems = _row(names, cells, start)
            errors += problems
            rows += [row] if row else []
    except csv.Error as err:
        errors.append(RowError(reader.line_num, None, f"is not valid CSV: {err}", "malformed"))
    if names is None:
        reason = "the file is empty: it needs a header line, e.g. " + ",".join(COLUMNS)
        return [], [RowError(1, None, reason, "missing")]
    if len(rows) + len(errors) > MAX_ROWS:
        return [], [RowError(line, None, f"more than {MAX_ROWS} students in one file", "invalid")]
    if not rows and not errors:
        reason = "the header is followed by no students"
        return [], [RowError(header_line, None, reason, "missing")]
    errors += _duplicates(rows)
    bad = {e.line for e in errors}
    return [r for r in rows if r.line not in bad], errors
