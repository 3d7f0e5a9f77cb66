"""A course's calendar in Chromium: an instructor plans the paper's term (18 h over 6 weeks),
imports it, edits, moves and deletes sessions (a clash's 409 beside the field) and sets the
stations (auto-assign, a hand edit, a refusal beside its picker); others are kept out.

The test course is made here with its own groups and teams, far in the future, so the demo's
sessions and the other tests' stations are never in the way."""

from __future__ import annotations

import httpx
import pytest
from playwright.sync_api import Page, expect

from tests.browser.course_steps import plan_the_papers_term, session_block
from tests.browser.helpers import accessibility_problems, log_in
from tests.support.api import bearer
from tests.support.live import LiveServer

pytestmark = pytest.mark.browser
TERM_START = "2031-09-01"  # a Monday; week 1's Tuesday is 2 September


def _paper_course(server: LiveServer) -> int:
    """Course CAL14 with groups A–D of 15 teams each (the paper's 120 students in pairs); group
    B's teams have their two students (auto-assign gives a team nobody is in no station)."""
    url, headers = server.base_url, bearer(server.base_url, "instructor", "instructor")
    with httpx.Client(base_url=url, headers=headers) as api:
        course = api.post("/api/v1/courses", json={"code": "CAL14", "title": "Calendar walk"})
        assert course.status_code == 201, course.text
        course_id: int = course.json()["id"]
        for name in "ABCD":
            group = api.post(f"/api/v1/courses/{course_id}/groups", json={"name": name}).json()
            for n in range(1, 16):
                body = {"name": f"{name}{n:02d}", "group_id": group["id"]}
                team = api.post(f"/api/v1/courses/{course_id}/teams", json=body)
                assert team.status_code == 201, team.text
        rows = [f"cal_b{n:02d}{x},B{n:02d} {x},,B,B{n:02d}" for n in range(1, 16) for x in "xy"]
        csv = "username,display_name,email,group,team\n" + "\n".join(rows) + "\n"
        imported = api.post(
            f"/api/v1/courses/{course_id}/import",
            content=csv.encode(),
            headers={"Content-Type": "text/csv"},
        )
        assert imported.status_code == 200, imported.text
    return course_id


def test_an_instructor_plans_the_papers_term_and_edits_its_sessions(
    page: Page, live_server: LiveServer
) -> None:
    """Plan (a bad window is named beside it), 18 h and 6 weeks, import, the week view, a move
    refused by a clash and one accepted, a delete, a new session (a bad end time named beside
    it), auto-assign and a station changed by hand."""
    course_id = _paper_course(live_server)
    log_in(page, "instructor", "instructor", then=f"/courses/{course_id}")
    page.locator("#calendar-link").click()
    expect(page.locator("#calendar-title")).to_have_text("CAL14 · Calendar")
    expect(page.locator("#plan-groups .plan-row")).to_have_count(4)
    expect(page.get_by_label("Group 4 Name")).to_have_value("D")
    expect(page.get_by_label("Group 4 Teams")).to_have_value("15")
    expect(page.locator("#plan-stations")).to_have_value("15")

    page.locator("#plan-term-start").fill(TERM_START)
    page.get_by_label("Window 1 Minutes").fill("60")
    page.locator("#plan-run").click()
    error = page.locator('[id="windows.0.length_min-error"]')
    expect(error).to_have_text("60 min is shorter than a session (90 min)")
    expect(page.locator("#plan-result")).to_be_hidden()

    plan_the_papers_term(page, TERM_START)
    expect(page.locator("#plan-shortest")).to_have_text("as short as possible")
    expect(error).to_be_hidden()
    timetable = page.locator("#plan-timetable tbody tr")
    expect(timetable.first).to_contain_text("Tue 2 Sept 2031")
    expect(timetable.first).to_contain_text("14:00–15:30")

    page.locator("#plan-import").click()
    expect(page.locator("#import-status")).to_contain_text("Imported 12 sessions")
    expect(page.locator("#week-title")).to_contain_text("Week of Mon 1 Sept")
    expect(page.locator(".cal-session")).to_have_count(2)
    expect(session_block(page, "A")).to_contain_text("14:00–15:30")
    expect(session_block(page, "A")).to_contain_text("15 stations assigned")
    page.locator("#week-next").click()
    expect(page.locator(".cal-session")).to_have_count(2)
    expect(session_block(page, "C")).to_be_visible()
    page.locator("#week-prev").click()

    session_block(page, "B").click()
    expect(page.locator("#session-title")).to_contain_text("Lab 1 · Group B")
    expect(page.locator("#session-start")).to_have_value("15:30")
    page.locator("#session-start").fill("14:00")
    page.locator("#session-end").fill("15:30")
    page.locator("#session-save").click()
    clash = page.locator('[id="starts_at-error"]')
    expect(clash).to_contain_text("station S01 is taken by session")
    expect(page.locator("#session-start")).to_have_attribute("aria-invalid", "true")

    page.locator("#session-day").fill("2031-09-03")
    page.locator("#session-save").click()
    expect(page.locator("#session-status")).to_have_text("Changes saved.")
    expect(clash).to_be_hidden()
    expect(page.locator('.cal-day[data-day="2031-09-03"] .cal-session')).to_contain_text("Group B")

    session_block(page, "A").click()
    page.once("dialog", lambda dialog: dialog.accept())
    page.locator("#session-delete").click()
    expect(page.locator("#session-card")).to_be_hidden()
    expect(page.locator(".cal-session")).to_have_count(1)

    page.locator("#session-new").click()
    page.locator("#session-group").select_option(label="Group A")
    page.locator("#session-day").fill("2031-09-04")
    page.locator("#session-start").fill("09:00")
    page.locator("#session-end").fill("08:30")
    page.locator("#session-save").click()
    expect(page.locator('[id="ends_at-error"]')).to_have_text("must be after starts_at")
    page.locator("#session-end").fill("10:30")
    page.locator("#session-save").click()
    expect(page.locator("#session-status")).to_have_text("Session created.")
    expect(page.locator("#assign-count")).to_have_text("0 of 15 teams at a station")
    thursday = page.locator('.cal-day[data-day="2031-09-04"] .cal-session')
    expect(thursday).to_contain_text("09:00–10:30")
    expect(thursday).to_contain_text("no stations yet")

    session_block(page, "B").focus()  # by keyboard: Enter opens it, Close returns to it
    page.keyboard.press("Enter")
    expect(page.locator("#session-title")).to_be_focused()
    expect(page.locator("#session-title")).to_contain_text("Group B")
    page.locator("#session-close").press("Enter")
    expect(session_block(page, "B")).to_be_focused()
    page.keyboard.press("Enter")
    rows = page.locator("#assignments li")
    expect(rows).to_have_count(15)
    expect(page.locator("#assign-count")).to_have_text("15 of 15 teams at a station")
    page.locator("#assign-auto").click()
    expect(page.locator("#assign-status")).to_have_text(
        "Assigned 15 teams to the free stations in service."
    )
    first = page.get_by_label("Station of B01")
    expect(first.locator("option:checked")).to_have_text("S01")
    first.select_option(label="S02")
    refusal = page.locator("#assignments li[data-team=B01] .field-error")
    expect(refusal).to_contain_text("station S02 is given to two teams in this session")
    expect(first).to_have_attribute("aria-invalid", "true")
    expect(first.locator("option:checked")).to_have_text("S01")

    first.select_option(label="— no station —")
    expect(page.locator("#assign-status")).to_have_text("B01 has no station now.")
    expect(page.locator("#assign-count")).to_have_text("14 of 15 teams at a station")
    expect(session_block(page, "B")).to_contain_text("14 stations assigned")
    page.get_by_label("Station of B01").select_option(label="S01")
    expect(page.locator("#assign-status")).to_have_text("B01 is at S01.")
    assert accessibility_problems(page) == []


def test_assistants_read_the_calendar_and_students_are_refused(page: Page) -> None:
    """The demo course's assistant sees no planner and cannot save; a student gets the 403 page."""
    log_in(page, "assistant", "assistant", then="/courses")
    page.get_by_role("link", name="CTRL3 · Control Engineering 3 (demo)").click()
    page.locator("#calendar-link").click()
    expect(page.locator("#calendar-readonly")).to_be_visible()
    expect(page.locator("#planner-card")).to_be_hidden()
    expect(page.locator("#session-new")).to_be_hidden()
    url = page.url
    page.locator("#logout").click()
    log_in(page, "student1", "student", then="/courses")
    response = page.goto(url)
    assert response is not None and response.status == 403
    expect(page.locator("#forbidden")).to_contain_text("403")
