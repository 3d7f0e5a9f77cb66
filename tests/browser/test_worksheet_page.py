"""A Lab 1 worksheet in Chromium: a student fills it in with an attached run, loses the
connection mid-typing (and closes the tab while offline) without losing a word, submits after
a confirmation listing what is unanswered; the instructor reviews it beside its evidence plot,
grades and returns it. Staff in no team pick a team's worksheet and see it read-only; the run
pickers offer the runs that fit the question, in words."""

from __future__ import annotations

from typing import Any

import httpx
import pytest
from playwright.sync_api import Browser, Page, expect

from tests.browser.grading_course import PID_RAMP_RUN, PULSE_RUN, make_course
from tests.browser.helpers import accessibility_problems, log_in
from tests.support.api import bearer, wait_for_run
from tests.support.live import LiveServer

pytestmark = pytest.mark.browser
STEP_RUN = {
    "ts_ms": 10,
    "duration_s": 1.0,
    "reference": {"kind": "pulse", "amplitude": 20, "width_s": 0.5, "period_s": 1.0},
    "controller": {"kind": "open_loop"},
    "label": "worksheet evidence",
}


def _team_run(server: LiveServer, headers: dict[str, str]) -> int:
    """A completed run of student1's team on a simulated station."""
    reply = httpx.post(f"{server.base_url}/api/v1/runs", json=STEP_RUN, headers=headers)
    assert reply.status_code == 201, reply.text
    run_id = int(reply.json()["id"])
    wait_for_run(server.base_url, headers, run_id, {"completed"}, timeout_s=30)
    return run_id


def _worksheet(server: LiveServer, headers: dict[str, str], ws_id: int) -> Any:
    return httpx.get(f"{server.base_url}/api/v1/worksheets/{ws_id}", headers=headers).json()


def _console_errors(page: Page) -> list[str]:
    """The console's errors from now on (a refused request logs one too)."""
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    return errors


def _saved(page: Page) -> None:
    expect(page.locator("#save-state")).to_have_attribute("data-state", "saved", timeout=60_000)


def test_fill_go_offline_submit_and_grade(
    page: Page, browser: Browser, live_server: LiveServer
) -> None:
    """The whole worksheet round trip, as a student and an instructor see it."""
    student2 = bearer(live_server.base_url, "student2", "student")
    run_id = _team_run(live_server, student2)

    log_in(page, "student1", "student", then="/labs/1")
    page.locator("#worksheet-link").click()
    expect(page.locator("#worksheet")).to_have_attribute("data-ready", "true")
    ws_id = int(page.locator("#worksheet").get_attribute("data-worksheet-id") or 0)
    expect(page.locator("#ws-title")).to_have_text("Lab 1 — modelling the LEGO motor")
    expect(page.locator('[data-section="instruction"] .steps li').first).to_contain_text("pulse")

    page.locator(f"#q-pulse_run-{run_id}").check()
    page.locator("#q-pulse_plot").select_option(str(run_id))
    expect(page.locator("#q-pulse_plot-preview")).to_have_attribute("data-ready", "true")
    expect(page.locator("#q-pulse_plot-preview .u-legend")).to_contain_text("angle y")
    page.locator("#q-k").fill("8.3")
    page.locator("#q-output_shape-ramp").check()
    page.locator("#q-why_integrator").fill("A constant input gives a ramp: the angle integrates")
    _saved(page)

    page.context.set_offline(True)
    page.locator("#q-why_refine").press_sequentially("k/s ignores the lag", delay=5)
    expect(page.locator("#save-state")).to_have_attribute("data-state", "offline", timeout=60_000)
    expect(page.locator("#save-state")).to_contain_text("1 unsaved change")
    assert accessibility_problems(page) == []  # the badge's warning colours are legible
    page.context.set_offline(False)
    _saved(page)
    server_view = _worksheet(live_server, student2, ws_id)
    assert server_view["answers"]["why_refine"]["value"] == "k/s ignores the lag"

    page.context.set_offline(True)  # typing, then the tab closes before the connection is back
    page.locator("#q-model_issues").fill("Bluetooth packet loss")
    expect(page.locator("#save-state")).to_have_attribute("data-state", "offline", timeout=60_000)
    context = page.context
    page.close()
    context.set_offline(False)
    page = context.new_page()
    page.goto("/labs/1/worksheet")
    expect(page.locator("#q-model_issues")).to_have_value("Bluetooth packet loss")
    _saved(page)
    expect(page.locator("#q-why_refine")).to_have_value("k/s ignores the lag")
    answers = _worksheet(live_server, student2, ws_id)["answers"]
    assert answers["model_issues"]["value"] == "Bluetooth packet loss"
    assert answers["pulse_run"]["value"] == [run_id] and answers["k"]["value"] == 8.3

    page.locator("#submit").click()
    expect(page.locator("#submit-dialog")).to_be_visible()
    expect(page.locator("#unanswered")).to_contain_text("Attach the model you saved")
    page.locator("#submit-confirm").click()
    expect(page.locator("#ws-status")).to_have_text("submitted")
    expect(page.locator("#q-k")).to_be_disabled()

    staff = browser.new_context(base_url=live_server.base_url)
    review = staff.new_page()
    course_id = server_view["course_id"]
    log_in(review, "instructor", "instructor", then=f"/worksheets/review?course_id={course_id}")
    review.locator("#team-pick").select_option(label="Team 1 · submitted · not graded")
    submission = review.locator(f'article.submission[data-worksheet="{ws_id}"]')
    expect(submission.locator(".status")).to_have_text("submitted")
    k_cell = submission.locator('.review-question[data-key="k"]')
    expect(k_cell.locator(".answer")).to_contain_text("8.3 °/s per power unit")
    expect(k_cell.locator(".check")).to_have_attribute("data-correct", "true")
    plot = submission.locator(
        f'.review-question[data-key="pulse_run"] [data-evidence-run="{run_id}"]'
    )
    expect(plot).to_have_attribute("data-ready", "true")
    expect(plot.locator("canvas")).to_be_visible()
    k_cell.locator('[data-grade="points"]').fill("1")
    k_cell.locator('[data-grade="comment"]').fill("Right: 8.3 against the paper's 8.34")
    text_cell = submission.locator('.review-question[data-key="why_integrator"]')
    text_cell.locator('[data-grade="points"]').fill("2")
    text_cell.locator('[data-grade="matched"]').check()
    submission.locator('[data-action="save"]').click()
    expect(submission.locator(".summary")).to_have_text("Total: 4 / 16")  # + the check's 1
    submission.locator('[data-action="return"]').click()
    expect(submission.locator(".status")).to_have_text("returned")
    gradebook = f"/api/v1/courses/{course_id}/gradebook.csv?lab=1"
    expect(review.locator("#gradebook")).to_have_attribute("href", gradebook)
    rows = staff.request.get(gradebook).text().splitlines()  # the link, with the staff's cookie
    assert any(
        r.startswith("Team 1,A,student1 student2,1,returned,") and ",4,16" in r for r in rows
    )
    staff.close()

    page.reload()
    k_block = page.locator('.question[data-key="k"]')
    expect(k_block.locator(".grade")).to_contain_text("Right: 8.3 against the paper's 8.34")
    expect(k_block.locator(".expected")).to_contain_text("Expected: 8.34")
    expect(page.locator("#ws-total")).to_have_text("Total: 4 / 16 points")


def test_staff_pick_a_team_and_see_its_worksheet_read_only(
    page: Page, live_server: LiveServer
) -> None:
    """An instructor in no team gets a team picker (no error, no Submit), then the chosen
    team's answers, read-only, under its own name."""
    course = make_course(live_server)
    log_in(page, "instructor", "instructor", then="/courses")
    errors = _console_errors(page)
    page.goto("/labs/1/worksheet")
    expect(page.locator("#save-state")).to_have_attribute("data-state", "pick")
    expect(page.locator("#staff-note")).to_have_text(
        "You are not in a team: choose a team to see its worksheet."
    )
    expect(page.locator("#ws-error")).to_be_hidden()
    expect(page.locator("#submit")).to_be_hidden()
    assert accessibility_problems(page) == []

    page.locator("#ws-team-pick").select_option(label=f"{course.code} · Team 1 (submitted)")
    expect(page.locator("#worksheet")).to_have_attribute("data-ready", "true")
    expect(page.locator("#ws-team")).to_have_text("Team 1")  # not "Team Team 1"
    expect(page.locator("#q-k")).to_have_value("8.3")
    expect(page.locator("#q-k")).to_be_disabled()
    expect(page.locator("#save-state")).to_have_attribute("data-state", "readonly")
    expect(page.locator("#submit")).to_be_hidden()
    expect(page.locator("#ws-error")).to_be_hidden()
    assert accessibility_problems(page) == []
    assert errors == []


def test_pickers_offer_the_runs_that_fit_and_submit_asks_first(
    page: Page, live_server: LiveServer
) -> None:
    """The pulse question lists the pulse run in words, not the PID ramp (until asked); Submit
    lists the unanswered questions and waits for a second click."""
    course = make_course(live_server, hand_in=False)
    pulse = course.run("Team 1", PULSE_RUN)
    ramp = course.run("Team 1", PID_RAMP_RUN)
    username, password = course.logins["Team 1"]
    log_in(page, username, password, then="/courses")
    errors = _console_errors(page)
    page.goto("/labs/1/worksheet")
    expect(page.locator("#worksheet")).to_have_attribute("data-ready", "true")
    expect(page.locator("#ws-team")).to_have_text("Team 1")
    picker = page.locator("#q-pulse_run")
    expect(picker.locator("input")).to_have_count(1)
    label = picker.locator(f'label[for="q-pulse_run-{pulse}"]')
    expect(label).to_contain_text("pulse 20 (0.5 s on, period 1 s) · open loop · 1 s at Ts 10 ms")
    expect(label).to_contain_text(f"run #{pulse}")
    assert "S" in (label.text_content() or "").split(" · ")[3]  # the station's name
    expect(page.locator("#q-pulse_plot option")).to_have_count(2)  # "Choose a run…" + the pulse
    page.locator('.question[data-key="pulse_run"] [data-show-all]').click()
    expect(picker.locator(f"#q-pulse_run-{ramp}")).to_be_visible()
    expect(picker.locator(f'label[for="q-pulse_run-{ramp}"]')).to_contain_text("PID kp 0.5")
    page.locator(f"#q-pulse_run-{pulse}").check()
    page.locator("#q-k").fill("8.3")
    _saved(page)
    assert accessibility_problems(page) == []
    assert errors == []

    page.locator("#submit").click()
    dialog = page.locator("#submit-dialog")
    expect(dialog).to_be_visible()
    expect(page.locator("#submit-dialog-text")).to_have_text("12 questions are still unanswered:")
    expect(page.locator("#unanswered li")).to_have_count(12)
    expect(page.locator("#unanswered")).not_to_contain_text("k from the area method")
    page.locator("#submit-cancel").click()
    expect(dialog).to_be_hidden()
    expect(page.locator("#ws-status")).to_have_text("open")
    page.locator("#submit").click()
    page.locator("#submit-confirm").click()
    expect(page.locator("#ws-status")).to_have_text("submitted")
