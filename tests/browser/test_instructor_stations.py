"""The instructor's Stations page in Chromium: every action on a station, its history with the
calibration's fit, and status pushed live to the page and to a student's station picker.

Only S12 and S13 are acted on (no other browser test uses them), and each test leaves its
station in service and idle, as the shared demo server had it.
"""

from __future__ import annotations

import re
from collections.abc import Iterator

import httpx
import pytest
from playwright.sync_api import Browser, Page, Request, expect

from tests.browser.course_steps import queued_run, station_ids, station_row
from tests.browser.helpers import accessibility_problems, log_in
from tests.support.api import bearer, read_run, wait_for_run
from tests.support.live import LiveServer

pytestmark = pytest.mark.browser
LONG_RUN = {
    "ts_ms": 10,
    "duration_s": 60.0,
    "label": "long pulse",
    "reference": {"kind": "pulse", "amplitude": 20, "width_s": 2.0, "period_s": 4.0},
    "controller": {"kind": "open_loop"},
}


def _open_stations(page: Page) -> None:
    log_in(page, "instructor", "instructor", then="/instructor")
    expect(page.locator("#ws-state")).to_have_attribute("data-state", "live")
    expect(page.locator("#stations tbody tr")).to_have_count(15)


@pytest.fixture
def in_service(live_server: LiveServer) -> Iterator[dict[str, int]]:
    """The station ids by name; afterwards S12 and S13 are back in service, whatever failed."""
    ids = station_ids(live_server)
    yield ids
    headers = bearer(live_server.base_url, "instructor", "instructor")
    for name in ("S12", "S13"):
        httpx.post(f"{live_server.base_url}/api/v1/stations/{ids[name]}/return", headers=headers)


def test_maintenance_reaches_the_page_and_a_students_picker_without_a_poll(
    page: Page, browser: Browser, live_server: LiveServer, in_service: dict[str, int]
) -> None:
    """Out of service with a reason and back: the instructor's row and a student's picker in
    another browser change at once, and the student's page asks no GET /api/v1/stations."""
    student = browser.new_context(base_url=live_server.base_url).new_page()
    log_in(student, "student1", "student", then="/labs/2")
    picker = student.locator(f'#station option[value="{in_service["S12"]}"]')
    expect(picker).to_have_text(re.compile(r"^S12 — idle"))
    asked: list[str] = []

    def listed(request: Request) -> None:
        if request.url.split("?")[0].endswith("/api/v1/stations"):
            asked.append(request.url)

    student.on("request", listed)

    _open_stations(page)
    row = station_row(page, "S12")
    expect(row).to_have_attribute("data-status", "idle")
    assert accessibility_problems(page) == []
    row.get_by_role("button", name="Maintenance…").click()
    dialog = page.locator("#maintenance-dialog")
    expect(dialog).to_be_visible()
    expect(dialog.get_by_role("heading")).to_have_text("Take S12 out of service")
    page.locator("#maintenance-submit").click()
    expect(page.locator("#reason-error")).to_contain_text("Say why")
    expect(page.get_by_label("Reason (shown with the station)")).to_have_attribute(
        "aria-invalid", "true"
    )
    page.get_by_label("Reason (shown with the station)").fill("belt slipping")
    page.locator("#maintenance-submit").click()
    expect(dialog).to_be_hidden()
    expect(row).to_have_attribute("data-status", "maintenance")
    expect(row.locator(".col-status")).to_contain_text("maintenance belt slipping")
    expect(row.locator(".station-note")).to_have_text("Out of service: belt slipping")
    expect(picker).to_have_text(re.compile(r"^S12 — maintenance"))

    row.get_by_role("button", name="Return to service").click()
    expect(row).to_have_attribute("data-status", "idle")
    expect(row.get_by_role("button", name="Return to service")).to_be_hidden()
    expect(picker).to_have_text(re.compile(r"^S12 — idle"))
    assert asked == [], f"the student's page polled: {asked}"
    student.context.close()


def test_identify_beeps_and_a_refusal_shows_beside_the_station(
    page: Page, in_service: dict[str, int]
) -> None:
    """Identify says the brick beeped; a health check of an uncalibrated station is refused
    with the API's reason, written beside that station only."""
    _open_stations(page)
    row = station_row(page, "S12")
    row.get_by_role("button", name="Identify").click()
    expect(row.locator(".station-note")).to_have_text("S12 beeped")
    other = station_row(page, "S13")
    other.get_by_role("button", name="Health check").click()
    note = other.locator(".station-note")
    expect(note).to_have_text("Health check: station S13 has no baseline yet: calibrate it first")
    expect(note).to_have_class(re.compile(r"\berror\b"))
    expect(row.locator(".station-note")).to_have_text("S12 beeped")


def test_abort_asks_first_then_stops_the_students_run(
    page: Page, live_server: LiveServer, in_service: dict[str, int]
) -> None:
    """A student's long run on S12: Abort names the team and waits for a yes; "Keep it
    running" keeps it; the yes cancels it and the station is idle again."""
    alice = bearer(live_server.base_url, "student3", "student")
    created = httpx.post(
        f"{live_server.base_url}/api/v1/runs",
        json={**LONG_RUN, "station_id": in_service["S12"]},
        headers=alice,
    )
    assert created.status_code == 201, created.text
    run_id = created.json()["id"]
    _open_stations(page)
    row = station_row(page, "S12")
    expect(row).to_have_attribute("data-status", "busy", timeout=60_000)
    expect(row.locator(".col-run")).to_have_text(f"#{run_id}")
    row.get_by_role("button", name="Abort run").click()
    confirm = page.locator("#confirm-dialog")
    expect(confirm).to_be_visible()
    expect(confirm.get_by_role("heading")).to_have_text(f"Abort run #{run_id} on S12?")
    expect(confirm).to_contain_text("The run stops now; the samples so far are kept.")
    page.get_by_role("button", name="Keep it running").click()
    expect(confirm).to_be_hidden()
    assert read_run(live_server.base_url, alice, run_id)["status"] == "running"
    row.get_by_role("button", name="Abort run").click()
    page.get_by_role("button", name="Abort the run").click()
    expect(row.locator(".station-note")).to_contain_text(f"Run #{run_id}: ")
    wait_for_run(live_server.base_url, alice, run_id, {"cancelled"}, 30)
    expect(row).to_have_attribute("data-status", "idle")
    expect(row.get_by_role("button", name="Abort run")).to_be_disabled()


def test_calibrate_then_a_health_check_and_the_history_plots_the_fit(
    page: Page, live_server: LiveServer, in_service: dict[str, int]
) -> None:
    """Calibrate S13 and check its health from the page: the verdict shows in the row; the
    history lists both verdicts and plots the measured run against the fitted model."""
    teacher = bearer(live_server.base_url, "instructor", "instructor")
    _open_stations(page)
    row = station_row(page, "S13")
    row.get_by_role("button", name="Calibrate").click()
    calibration = queued_run(row, "Calibration")
    wait_for_run(live_server.base_url, teacher, calibration, {"completed"}, 60)
    expect(row.locator(".col-baseline")).to_contain_text("k 8.")
    row.get_by_role("button", name="Health check").click()
    check = queued_run(row, "Health check")
    wait_for_run(live_server.base_url, teacher, check, {"completed"}, 60)
    expect(row.locator(".col-health")).to_contain_text("passed")

    row.get_by_role("button", name="History").click()
    dialog = page.locator("#history-dialog")
    expect(dialog.get_by_role("heading", name="S13 · history")).to_be_visible()
    verdicts = page.locator("#history-checks tbody tr")
    expect(verdicts.first).to_contain_text("health check")
    expect(verdicts.first).to_contain_text("passed")
    expect(verdicts.nth(1)).to_contain_text("calibration")
    expect(verdicts.nth(1)).to_contain_text("calibrated: k = 8.")
    expect(page.locator("#history-calibrations tbody tr")).to_have_count(1)
    plot = page.locator("#history-plot")
    expect(plot).to_have_attribute("data-points", "500")
    expect(plot.locator("canvas")).to_have_count(1)
    expect(plot.locator(".u-legend")).to_contain_text("fitted model")
    expect(page.locator("#history-plot-note")).to_contain_text(f"Run #{calibration}")
    assert accessibility_problems(page) == []
    page.keyboard.press("Escape")
    expect(dialog).to_be_hidden()
