"""The bounded input types every request shares: ids, pages and text.

An id is a database key: a positive signed 64-bit integer (SQLite's INTEGER, PostgreSQL's
BIGINT). Anything beyond would reach the driver and fail there as a 500; refused here, it is a
422 naming the parameter. Text refuses NUL and other control characters, which no name or
label needs and which PostgreSQL cannot store (NUL) or terminals and spreadsheets misread.
"""

from __future__ import annotations

import re
from typing import Annotated

from pydantic import AfterValidator, Field

MAX_ID = 2**63 - 1
"""The largest signed 64-bit integer: the largest key a database column can hold."""
MAX_PAGE = 500
"""The most rows one page of a listing returns."""

Id = Annotated[int, Field(ge=1, le=MAX_ID)]
"""A database id (path, query or body): 1 … 2⁶³ − 1."""
Offset = Annotated[int, Field(ge=0, le=MAX_ID)]
"""Rows to skip in a listing: 0 … 2⁶³ − 1."""
Limit = Annotated[int, Field(ge=1, le=MAX_PAGE)]
"""Rows in one page of a listing: 1 … ``MAX_PAGE``."""

_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f]")
_CONTROL_MULTILINE = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def control_characters(value: str, *, multiline: bool = False) -> str | None:
    """Why ``value`` is refused (it holds a control character; tab and newline are allowed
    when ``multiline``), or None when it is fine."""
    found = (_CONTROL_MULTILINE if multiline else _CONTROL).search(value)
    if found is None:
        return None
    return f"must not contain control characters (found U+{ord(found.group()):04X})"


def _single_line(value: str) -> str:
    reason = control_characters(value)
    if reason:
        raise ValueError(reason)
    return value


def _multiline(value: str) -> str:
    reason = control_characters(value, multiline=True)
    if reason:
        raise ValueError(reason)
    return value


Text = Annotated[str, AfterValidator(_single_line)]
"""One line of text (a name, a label): no control characters, not even tab or newline."""
MultilineText = Annotated[str, AfterValidator(_multiline)]
"""Free text over several lines: tab and newline allowed, other control characters refused."""
