"""A whole course run by its instructor in the browser alone (issue 14's "Done means"): create the
course, import the class list, edit a team, plan the paper's term (18 h over 6 weeks) and import
it, assign stations, take a station into maintenance and back, identify it, calibrate it and
check its health, watch the wall during a session on now while a student's run streams, abort
that run, grade three teams' Lab 1 worksheets with the suggested points and download the
gradebook.

Only the students' own work goes through the REST API as those students (a run, their
worksheets). The course (WALK14, a term in 2033) and its 118 students are the walk's own; of the
shared demo stations only S10 and S11 change state (S11 keeps the baseline its calibration
stores), and the session on now, which reserves every station while the walk watches the wall,
is deleted at the end whatever happens. Set
``NXTLAB_SHOTS`` to a folder to save each page at 1400 and 390 px wide."""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from zoneinfo import ZoneInfo

import httpx
import pytest
from playwright.sync_api import Browser, Page, expect

from tests.browser.course_steps import (
    check_class_list,
    download_passwords,
    group_section,
    hand_in_lab1,
    move_select,
    open_editor,
    page_weight_kb,
    plan_the_papers_term,
    points_field,
    queued_run,
    session_block,
    shoot,
    station_ids,
    station_row,
    team_tile,
    wall_tile,
)
from tests.browser.grading_course import ANSWERS
from tests.browser.helpers import accessibility_problems, download, log_in
from tests.support.api import bearer, read_run, wait_for_run
from tests.support.live import LiveServer

pytestmark = pytest.mark.browser
CODE, TITLE = "WALK14", "Control Engineering 3, a whole course"
TERM_START = "2033-09-05"  # a Monday, far from every other test's sessions
GROUPS = "ABCD"
SHORT = ("A14", "A15")  # each lost a partner: the walk pairs their students up
LONG_RUN = {
    "ts_ms": 10,
    "duration_s": 60.0,
    "label": "pulse for the wall",
    "reference": {"kind": "pulse", "amplitude": 20, "width_s": 2.0, "period_s": 4.0},
    "controller": {"kind": "open_loop"},
}
MAX_PAGE_KB = 150
INSIDE_ITS_WRAP = "(el) => el.scrollWidth <= el.parentElement.clientWidth"
FITS_ITS_FORM = "(el) => el.getBoundingClientRect().right <= el.form.getBoundingClientRect().right"
GRADED = {"A01": "Team 1", "A02": "Team 2", "Rotors": "Team 3"}  # team → its answers' author


def _class_list() -> bytes:
    """The paper's class: four groups of 15 pairs, but two teams of group A with one student."""
    rows = ["username,display_name,email,group,team"]
    for group in GROUPS:
        for n in range(1, 16):
            team = f"{group}{n:02d}"
            for who in "ab"[: 1 if team in SHORT else 2]:
                user = f"wk_{team.lower()}{who}"
                rows.append(f"{user},Walker {team}{who.upper()},,{group},{team}")
    return ("\n".join(rows) + "\n").encode()


def _look(page: Page, name: str) -> None:
    """The page as it is now: within the transfer budget, no serious accessibility problem, and
    its screenshots when asked for."""
    assert page_weight_kb(page) <= MAX_PAGE_KB, f"{name}: {page_weight_kb(page):.0f} kB"
    assert accessibility_problems(page) == [], name
    shoot(page, name)


def _noon_zone() -> tuple[str, ZoneInfo]:
    """A fixed-offset time zone where it is about noon now: a session "on now" never crosses
    midnight, whenever the walk runs."""
    offset = 12 - datetime.now(UTC).hour  # -11 … +12
    name = "Etc/UTC" if offset == 0 else f"Etc/GMT{'-' if offset > 0 else '+'}{abs(offset)}"
    return name, ZoneInfo(name)


@dataclass
class Walk:
    """The instructor's page and what the walk learns as it goes: the course's id, the
    students' passwords, the session on now, the stations' ids and the console's errors."""

    server: LiveServer
    page: Page
    zone: ZoneInfo
    console_errors: list[str] = field(default_factory=list)
    course_id: int = 0
    passwords: dict[str, str] = field(default_factory=dict)
    session_id: int = 0
    stations: dict[str, int] = field(default_factory=dict)

    def student(self, username: str) -> dict[str, str]:
        """Bearer headers of one of the course's students."""
        return bearer(self.server.base_url, username, self.passwords[username])


@pytest.fixture(scope="module")
def walk(browser: Browser, live_server: LiveServer) -> Iterator[Walk]:
    """The instructor's own browser (in the noon time zone, 1400 px wide); afterwards the session
    on now is gone, S10 runs nothing and S10 and S11 are in service, whatever failed."""
    name, zone = _noon_zone()
    context = browser.new_context(
        base_url=live_server.base_url,
        timezone_id=name,
        viewport={"width": 1400, "height": 900},
        accept_downloads=True,
    )
    page = context.new_page()
    state = Walk(live_server, page, zone, stations=station_ids(live_server))
    page.on("console", lambda m: state.console_errors.append(m.text) if m.type == "error" else None)
    yield state
    context.close()
    staff = bearer(live_server.base_url, "instructor", "instructor")
    if state.session_id:
        url = f"{live_server.base_url}/api/v1/sessions/{state.session_id}"
        assert httpx.delete(url, headers=staff).status_code == 200, "the session on now stays"
    stations = f"{live_server.base_url}/api/v1/stations"
    httpx.post(f"{stations}/{state.stations['S10']}/abort", headers=staff)  # if still running
    for station in ("S10", "S11"):
        httpx.post(f"{stations}/{state.stations[station]}/return", headers=staff)


def _step_1_create_the_course_and_import_the_class_list(walk: Walk) -> None:
    """The Courses page makes the course; the course page imports 118 students in 60 teams and
    hands out their passwords."""
    page = walk.page
    log_in(page, "instructor", "instructor", then="/courses")
    page.locator("#course-code").fill(CODE)
    page.locator("#course-title").fill(TITLE)
    _look(page, "01-courses")
    page.locator("#course-create").click()
    expect(page.locator("#course-title")).to_contain_text(CODE)
    walk.course_id = int(page.url.rstrip("/").rsplit("/", 1)[-1])

    check_class_list(page, _class_list())
    expect(page.locator("#import-summary")).to_contain_text("Would create 118 account(s)")
    page.locator("#import-confirm").click()
    expect(page.locator("#import-summary")).to_contain_text("Created 118 account(s)")
    expect(page.locator("#teams-count")).to_have_text("4 groups · 60 teams")
    walk.passwords = download_passwords(page)
    assert len(walk.passwords) == 118
    _look(page, "02-course-imported")


def _step_2_edit_a_team(walk: Walk) -> None:
    """A15's student joins A14 (the class list's move); A03 is renamed Rotors; a reload keeps
    both."""
    page = walk.page
    expect(page.locator("#teams .team-tiles").first).to_have_css("display", "grid")  # styled
    move = move_select(page, "wk_a15a")
    move.select_option(label="A14 (A) · 1/2")
    page.get_by_role("button", name="Move wk_a15a", exact=True).click()
    expect(page.locator("#students-status")).to_have_text("wk_a15a is now in A14.")
    expect(team_tile(page, "A14").locator(".badge")).to_have_text("2/2")
    editor = open_editor(page, "Edit A03")
    editor.get_by_label("Name").fill("Rotors")
    editor.get_by_role("button", name="Rename").click()
    expect(page.locator("#teams-status")).to_have_text("A03 is now called Rotors.")
    page.reload()
    expect(team_tile(page, "Rotors")).to_contain_text("Walker A03A (wk_a03a)")
    expect(team_tile(page, "A14")).to_contain_text("Walker A15A (wk_a15a)")
    expect(team_tile(page, "A15")).to_contain_text("no members yet")
    expect(group_section(page, "Group A").locator(".team-tile")).to_have_count(15)
    _look(page, "03-course-edited")


def _step_3_plan_the_term_import_it_and_assign_stations(walk: Walk) -> None:
    """The paper's case on the Calendar page: 18 h over 6 weeks, imported in one click; the
    first session's stations auto-assigned, the empty team A15 left without one."""
    page = walk.page
    page.locator("#calendar-link").click()
    expect(page.locator("#calendar-title")).to_have_text(f"{CODE} · Calendar")
    expect(page.locator("#plan-groups .plan-row")).to_have_count(4)
    expect(page.locator("#plan-stations")).to_have_value("15")
    plan_the_papers_term(page, TERM_START)
    _look(page, "04-calendar-plan")
    page.locator("#plan-import").click()
    expect(page.locator("#import-status")).to_contain_text("Imported 12 sessions")
    expect(page.locator("#week-title")).to_contain_text("Week of Mon 5 Sept")

    session_block(page, "A").click()
    expect(page.locator("#session-title")).to_contain_text("Lab 1 · Group A")
    page.locator("#assign-auto").click()
    expect(page.locator("#assign-status")).to_have_text(
        "Assigned 14 teams to the free stations in service; no station for A15: nobody is in it."
    )
    empty = page.get_by_label("Station of A15")
    expect(empty.locator("option:checked")).to_have_text("— no station —")
    expect(page.locator("#assign-count")).to_have_text("14 of 15 teams at a station")
    expect(session_block(page, "A")).to_contain_text("14 stations assigned")
    _look(page, "05-calendar-session")


def _step_4_a_session_on_now_with_its_stations(walk: Walk) -> None:
    """Back to this week: a new Lab 1 session for group A that started ten minutes ago, its
    stations auto-assigned."""
    page = walk.page
    page.locator("#session-close").click()
    page.locator("#week-today").click()
    page.locator("#session-new").click()
    start = (datetime.now(walk.zone) - timedelta(minutes=10)).replace(second=0, microsecond=0)
    page.locator("#session-group").select_option(label="Group A")
    page.locator("#session-lab").select_option(label="Lab 1 · Modelling")
    page.locator("#session-day").fill(start.date().isoformat())
    page.locator("#session-start").fill(start.strftime("%H:%M"))
    page.locator("#session-end").fill((start + timedelta(minutes=90)).strftime("%H:%M"))
    page.locator("#session-title-input").fill("Walk: identification")
    with page.expect_response(lambda r: r.url.endswith("/api/v1/sessions")) as created:
        page.locator("#session-save").click()
    assert created.value.status == 201, created.value.text()
    walk.session_id = int(created.value.json()["id"])
    expect(page.locator("#session-status")).to_have_text("Session created.")
    page.locator("#assign-auto").click()
    expect(page.locator("#assign-count")).to_have_text("14 of 15 teams at a station")
    # teams with members in name order at S01…S14: A03, renamed Rotors, comes last (A15, empty,
    # gets none), so A11 is at S10
    expect(page.get_by_label("Station of A11").locator("option:checked")).to_have_text("S10")
    expect(page.get_by_label("Station of Rotors").locator("option:checked")).to_have_text("S14")
    _look(page, "06-calendar-now")


def _step_5_the_wall_during_the_session(walk: Walk) -> None:
    """A11's student starts a long run on S10 (their station); the wall shows the session's
    line and the run's samples arriving on S10's tile."""
    page = walk.page
    headers = walk.student("wk_a11a")
    body = {**LONG_RUN, "station_id": walk.stations["S10"]}
    made = httpx.post(f"{walk.server.base_url}/api/v1/runs", json=body, headers=headers)
    assert made.status_code == 201, made.text
    run_id = made.json()["id"]

    page.locator("#nav-instructor").click()
    page.locator("#open-wall").click()
    line = page.locator("#wall-sessions .wall-session").filter(has_text=f"{CODE} A")
    expect(line).to_contain_text(f"{CODE} A · lab 1")
    expect(line.locator(".wall-team")).to_have_count(14)  # the teams at a station (A15: none)
    expect(line.locator(".wall-team").filter(has_text="A11@S10")).to_have_count(1)
    tile = wall_tile(page, "S10")
    expect(tile).to_have_attribute("data-status", "busy", timeout=60_000)
    expect(tile.locator(".tile-run")).to_contain_text(f"A11 · #{run_id} pulse for the wall")
    page.wait_for_function(
        "(el) => Number(el.dataset.points) >= 20", arg=tile.element_handle(), timeout=60_000
    )
    expect(line).to_contain_text("ran 1/14")
    _look(page, "07-wall")


def _step_6_the_stations_page(walk: Walk) -> None:
    """The run on S10 aborted after a yes; S11 taken out of service with a reason and back,
    identified, calibrated and its health checked."""
    page, base = walk.page, walk.server.base_url
    staff = bearer(base, "instructor", "instructor")
    page.locator("#nav-instructor").click()
    expect(page.locator("#ws-state")).to_have_attribute("data-state", "live")
    busy = station_row(page, "S10")
    expect(busy).to_have_attribute("data-status", "busy")
    run_id = int((busy.locator(".col-run").text_content() or "").strip().lstrip("#"))
    busy.get_by_role("button", name="Abort run").click()
    expect(page.locator("#confirm-dialog").get_by_role("heading")).to_have_text(
        f"Abort run #{run_id} on S10?"
    )
    page.get_by_role("button", name="Abort the run").click()
    wait_for_run(base, staff, run_id, {"cancelled"}, 30)
    expect(busy).to_have_attribute("data-status", "idle")
    expect(busy.locator(".station-note")).to_have_text(f"Run #{run_id}: stopped")  # not "stopping…"
    assert read_run(base, staff, run_id)["status"] == "cancelled"

    row = station_row(page, "S11")
    row.get_by_role("button", name="Maintenance…").click()
    page.get_by_label("Reason (shown with the station)").fill("gear wheel worn")
    page.locator("#maintenance-submit").click()
    expect(row).to_have_attribute("data-status", "maintenance")
    expect(row.locator(".station-note")).to_have_text("Out of service: gear wheel worn")
    _look(page, "08-stations-maintenance")
    row.get_by_role("button", name="Return to service").click()
    expect(row).to_have_attribute("data-status", "idle")
    row.get_by_role("button", name="Identify").click()
    expect(row.locator(".station-note")).to_have_text("S11 beeped")

    row.get_by_role("button", name="Calibrate").click()
    wait_for_run(base, staff, queued_run(row, "Calibration"), {"completed"}, 60)
    expect(row.locator(".col-baseline")).to_contain_text("k ")
    row.get_by_role("button", name="Health check").click()
    wait_for_run(base, staff, queued_run(row, "Health check"), {"completed"}, 60)
    expect(row.locator(".col-health")).to_contain_text("passed")
    assert page.locator("#stations").evaluate(INSIDE_ITS_WRAP), "the table overflows its card"
    _look(page, "09-stations")


def _step_7_grade_three_teams_and_download_the_gradebook(walk: Walk) -> None:
    """Three teams hand in Lab 1 (as their students); the instructor grades them one after the
    other with the suggested points and a mark for the free text, then downloads the
    gradebook."""
    page, base = walk.page, walk.server.base_url
    for team, answers in GRADED.items():
        student = "wk_a03a" if team == "Rotors" else f"wk_{team.lower()}a"
        hand_in_lab1(base, walk.student(student), ANSWERS[answers])

    page.locator("#nav-review").click()
    page.locator("#course").select_option(label=f"{CODE} · {TITLE}")
    expect(page.locator("#review-state")).to_have_text("3 of 3 handed in")
    page.set_viewport_size({"width": 390, "height": 900})  # the long title fits a phone too
    assert page.locator("#course").evaluate(FITS_ITS_FORM), "the course picker overflows"
    page.set_viewport_size({"width": 1400, "height": 900})
    given = {"A01": "2", "A02": "1.5", "Rotors": "0"}
    for n, (team, mark) in enumerate(given.items()):
        sheet = page.locator("article.submission")
        expect(sheet.locator("h2")).to_have_text(f"Team {team}")  # named as people do
        if n == 0:
            k = sheet.locator('.grade-inputs[data-key="k"]')
            expect(k.locator('[data-grade="points"]')).to_have_value("1")
            expect(k.locator(".suggested-tag")).to_be_visible()
            _look(page, "10-review")
        points_field(page, "why_integrator").fill(mark)
        sheet.locator('[data-action="save"]').click()
        expect(page.locator("#review-note")).to_have_text("Grades saved.")
        page.keyboard.press("Escape")
        page.keyboard.press("j")
    expect(page.locator("article.submission h2")).to_have_text("Team Rotors")  # the last one

    data = download(page, page.get_by_role("link", name="Download the gradebook (CSV)"))
    rows = {r["team"]: r for r in csv.DictReader(io.StringIO(data.decode()))}
    assert rows["A01"]["k"] == "1" and rows["A01"]["why_integrator"] == "2"
    assert rows["A01"]["total"] == "4"  # k 1 + the output's shape 1 + the free text 2
    assert rows["A02"]["k"] == "0" and rows["A02"]["total"] == "2.5"
    assert rows["Rotors"]["total"] == "0" and rows["Rotors"]["k"] == "0"
    assert walk.console_errors == []  # on none of the pages the walk went through


@pytest.mark.timeout(600)  # seven pages' worth of steps in one test: 2–3 min on a loaded machine
def test_an_instructor_runs_a_whole_course_in_the_browser(walk: Walk) -> None:
    """The steps in order, as one test: each needs what the ones before it made (pytest-xdist
    would otherwise hand them to different workers, each with its own live server)."""
    _step_1_create_the_course_and_import_the_class_list(walk)
    _step_2_edit_a_team(walk)
    _step_3_plan_the_term_import_it_and_assign_stations(walk)
    _step_4_a_session_on_now_with_its_stations(walk)
    _step_5_the_wall_during_the_session(walk)
    _step_6_the_stations_page(walk)
    _step_7_grade_three_teams_and_download_the_gradebook(walk)
