"""The browser's own CSV export (plot-export.js): what a student typed stays text in a
spreadsheet, as in every server-side export (app/core/csv_export.py)."""

from __future__ import annotations

import csv
import io

import pytest
from playwright.sync_api import Page

from tests.browser.helpers import log_in

pytestmark = pytest.mark.browser

CSV_OF = """async ([names, columns]) => {
  const module = await import("/static/js/plot-export.js");
  return module.csvText(names, columns);
}"""


def test_labels_typed_as_formulas_stay_text_and_numbers_stay_numbers(page: Page) -> None:
    """A gain set labelled ``=HYPERLINK(…)`` or ``@SUM(…)`` is written with a leading ``'``; a
    label with a comma is quoted; negative samples stay numbers."""
    log_in(page, "student1", "student", then="/labs/2")
    names = ["t_s", '=HYPERLINK("http://x.example","win")', "@SUM(A1:A9)", "kp=2, ki=0"]
    columns = [[0, 0.01], [-12.5, 3], ["+cmd", "ok"], [1, 2]]
    text = page.evaluate(CSV_OF, [names, columns])
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0] == ["t_s", "'" + names[1], "'" + names[2], "kp=2, ki=0"]
    assert rows[1] == ["0", "-12.5", "'+cmd", "1"]
    assert rows[2] == ["0.01", "3", "ok", "2"]
