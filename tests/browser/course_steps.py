"""Steps an instructor takes through a course in the browser, shared by the page tests and the
whole-course walk (``test_whole_course.py``): the class list's import, the team editors, the
term planner, the station rows and wall tiles, the review page's points; and the screenshots a
walk saves when ``NXTLAB_SHOTS`` names a folder."""

from __future__ import annotations

import csv
import io
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import httpx
from playwright.sync_api import FilePayload, Locator, Page, expect

from tests.browser.helpers import download
from tests.support.api import bearer
from tests.support.live import LiveServer

SHOT_WIDTHS = (1400, 390)


def shoot(page: Page, name: str) -> None:
    """With ``NXTLAB_SHOTS`` set to a folder, a full-page screenshot of the page as it is now at
    each width of ``SHOT_WIDTHS`` (``<name>-1400.png``…); without it, nothing."""
    folder = os.environ.get("NXTLAB_SHOTS")
    if not folder:
        return
    Path(folder).mkdir(parents=True, exist_ok=True)
    before = page.viewport_size or {"width": SHOT_WIDTHS[0], "height": 900}
    for width in SHOT_WIDTHS:
        page.set_viewport_size({"width": width, "height": before["height"]})
        page.wait_for_timeout(300)  # let the layout and the plots follow the new width
        page.screenshot(path=str(Path(folder) / f"{name}-{width}.png"), full_page=True)
    page.set_viewport_size(before)


PAGE_WEIGHT = """() => performance.getEntriesByType("navigation")
    .concat(performance.getEntriesByType("resource"))
    .reduce((sum, e) => sum + (e.encodedBodySize || 0), 0)"""


def page_weight_kb(page: Page) -> float:
    """What the page has fetched since it was loaded (the document, its files and its API
    calls, as sent: compressed, cached or not), in kB."""
    return float(page.evaluate(PAGE_WEIGHT)) / 1000


def station_ids(server: LiveServer) -> dict[str, int]:
    """The demo stations' ids by name (read as the instructor)."""
    headers = bearer(server.base_url, "instructor", "instructor")
    listed = httpx.get(f"{server.base_url}/api/v1/stations", headers=headers).json()
    return {s["name"]: s["id"] for s in listed}


# -- the course page -------------------------------------------------------------------------


def csv_file(data: bytes) -> FilePayload:
    """``data`` as the CSV file a user picks for the class-list import."""
    return {"name": "class.csv", "mimeType": "text/csv", "buffer": data}


def check_class_list(page: Page, data: bytes) -> None:
    """Pick the class list ``data`` on the course page and ask for the dry run."""
    page.set_input_files("#import-file", csv_file(data))
    page.locator("#import-check").click()


def download_passwords(page: Page) -> dict[str, str]:
    """After an import: the downloaded initial passwords, by username."""
    saved = download(page, page.locator("#import-download")).decode()
    return {r["username"]: r["initial_password"] for r in csv.DictReader(io.StringIO(saved))}


def team_tile(page: Page, name: str) -> Locator:
    """The course page's tile of team ``name``."""
    return page.locator(f'#teams .team-tile[data-team="{name}"]')


def group_section(page: Page, title: str) -> Locator:
    """The course page's section of a group, by its heading ("Group A")."""
    return page.locator("#teams .team-group").filter(has=page.get_by_role("heading", name=title))


def open_editor(page: Page, summary: str) -> Locator:
    """Open the editor whose summary reads ``summary`` (an open one stays open); returns it."""
    editor = page.locator("details.editor").filter(has=page.locator("summary", has_text=summary))
    if editor.get_attribute("open") is None:
        editor.locator("summary").click()
    expect(editor).to_have_attribute("open", "")
    return editor


def move_select(page: Page, username: str) -> Locator:
    """The class list's "move to team" select of ``username``."""
    return page.locator(f'#students tr[data-username="{username}"] select')


# -- the calendar page -----------------------------------------------------------------------


def plan_the_papers_term(page: Page, term_start: str) -> None:
    """On the Calendar page of a course with the paper's groups (four of 15 teams) and 15
    stations: plan the term from ``term_start`` in the paper's weekly window; 18 h, 6 weeks."""
    page.locator("#plan-term-start").fill(term_start)
    page.get_by_label("Window 1 Minutes").fill("180")
    page.locator("#plan-run").click()
    expect(page.locator("#plan-hours")).to_have_text("18 h")
    expect(page.locator("#plan-weeks")).to_have_text("6 weeks")
    expect(page.locator("#plan-bound")).to_have_text("6 weeks")
    expect(page.locator("#plan-timetable tbody tr")).to_have_count(12)


def session_block(page: Page, group: str) -> Locator:
    """The week view's session block(s) of ``group``."""
    return page.locator(f'.cal-session[data-group="{group}"]')


# -- the stations page and the wall ----------------------------------------------------------


def station_row(page: Page, name: str) -> Locator:
    """The Stations page's row of station ``name``."""
    return page.locator(f'#stations tbody tr[data-name="{name}"]')


def wall_tile(page: Page, name: str) -> Locator:
    """The lab wall's tile of station ``name``."""
    return page.locator(f'#tiles .tile:has(.tile-name:text-is("{name}"))')


def queued_run(row: Locator, what: str) -> int:
    """The id of the run a station action (``what``: "Calibration", "Health check") queued, as
    the row's note tells it."""
    note = row.locator(".station-note")
    expect(note).to_contain_text(f"{what} queued as run #")
    found = re.search(r"#(\d+)", note.text_content() or "")
    assert found is not None
    return int(found.group(1))


# -- worksheets and grading ------------------------------------------------------------------


def hand_in_lab1(base_url: str, headers: dict[str, str], answers: Mapping[str, object]) -> int:
    """As a student (``headers``): open the team's Lab 1 worksheet, save ``answers`` and hand it
    in, through the REST API; returns the worksheet's id."""

    def call(method: str, path: str, **kw: Any) -> Any:
        reply = httpx.request(method, f"{base_url}{path}", headers=headers, **kw)
        assert reply.status_code < 300, f"{method} {path}: {reply.status_code} {reply.text}"
        return reply.json() if reply.content else None

    sheet = call("POST", "/api/v1/worksheets", json={"lab": 1})
    save = {"base_revision": sheet["revision"], "answers": answers}
    call("PUT", f"/api/v1/worksheets/{sheet['id']}/answers", json=save)
    call("POST", f"/api/v1/worksheets/{sheet['id']}/submit")
    return int(sheet["id"])


def points_field(page: Page, key: str, team: str | None = None) -> Locator:
    """The review page's points field of question ``key`` (of ``team``'s row when grading by
    question)."""
    scope = page.locator(f'.team-answer[data-team="{team}"]') if team else page
    return scope.locator(f'.grade-inputs[data-key="{key}"] [data-grade="points"]')
