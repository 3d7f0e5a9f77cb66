"""The one CSV writer of every export: text cells cannot become spreadsheet formulas.

Excel, LibreOffice and Google Sheets run a cell that starts with ``=``, ``+``, ``-`` or ``@``
as a formula (tab and carriage return hide such a start), so a team called
``=HYPERLINK("http://x","y")`` would put a link in a grader's gradebook (OWASP "CSV
injection"). Such text cells get a leading ``'``, which spreadsheets show as text. Numbers are
written as numbers: a negative angle of the run data stays ``-12.5``.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable
from typing import TextIO

FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")
"""First characters that make a spreadsheet read a cell as a formula."""


def neutralise(cell: object) -> object:
    """``cell`` with a ``'`` in front when it is text a spreadsheet would run as a formula;
    anything that is not a ``str`` (an int, a float, None) unchanged."""
    if isinstance(cell, str) and cell.startswith(FORMULA_STARTS):
        return "'" + cell
    return cell


class Writer:
    """``csv.writer`` (``\\n`` line ends) that neutralises every text cell it writes."""

    def __init__(self, out: TextIO) -> None:
        self._writer = csv.writer(out, lineterminator="\n")

    def writerow(self, row: Iterable[object]) -> None:
        """Write one row."""
        self._writer.writerow([neutralise(cell) for cell in row])

    def writerows(self, rows: Iterable[Iterable[object]]) -> None:
        """Write every row of ``rows``."""
        for row in rows:
            self.writerow(row)


def to_text(rows: Iterable[Iterable[object]]) -> str:
    """``rows`` as CSV text."""
    out = io.StringIO()
    Writer(out).writerows(rows)
    return out.getvalue()
