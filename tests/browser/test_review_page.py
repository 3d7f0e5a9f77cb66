"""The review page in Chromium: an instructor grades three teams' Lab 1 worksheets with the
points the automatic checks suggest, one team at a time and one question across the teams,
with the keyboard, and downloads the gradebook; only the course's staff get the page."""

from __future__ import annotations

import csv
import io

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.browser.course_steps import points_field
from tests.browser.grading_course import make_assistant, make_course
from tests.browser.helpers import accessibility_problems, download, log_in
from tests.support.live import LiveServer

pytestmark = pytest.mark.browser


def test_grade_three_teams_with_suggested_points_and_the_keyboard(
    page: Page, live_server: LiveServer
) -> None:
    """Suggested points are pre-filled and marked until saved; j / n / Enter move on; one
    question is graded across the three teams; the gradebook holds every point."""
    course = make_course(live_server)
    page.set_viewport_size({"width": 1400, "height": 900})
    log_in(
        page, "instructor", "instructor", then=f"/worksheets/review?course_id={course.course_id}"
    )
    chosen = page.locator("#course option:checked")
    expect(chosen).to_have_text(f"{course.code} · Grading at speed")
    expect(page.locator("#review-state")).to_have_text("3 of 3 handed in")

    team1 = page.locator("article.submission")
    expect(team1.locator("h2")).to_have_text("Team 1")  # not "Team Team 1"
    k = team1.locator('.grade-inputs[data-key="k"]')
    expect(k.locator('[data-grade="points"]')).to_have_value("1")  # 8.3 is within 15 % of 8.34
    expect(k.locator(".suggested-tag")).to_be_visible()
    expect(team1.locator('.grade-inputs[data-key="zeta"] [data-grade="points"]')).to_have_value(
        "0"
    )  # unanswered
    text_points = team1.locator('.grade-inputs[data-key="why_integrator"] [data-grade="points"]')
    expect(text_points).to_have_value("")  # free text: the grader's call
    text_points.fill("2")
    text_points.press("Enter")  # on to the next points field
    next_points = team1.locator('.grade-inputs[data-key="why_refine"] [data-grade="points"]')
    expect(next_points).to_be_focused()
    team1.locator('[data-action="save"]').click()
    expect(page.locator("#review-note")).to_have_text("Grades saved.")
    expect(team1.locator(".summary")).to_have_text("Total: 4 / 16")  # k 1 + shape 1 + text 2
    expect(team1.locator(".suggested-tag:visible")).to_have_count(0)

    page.keyboard.press("Escape")
    page.keyboard.press("j")  # the next team
    expect(page.locator("article.submission h2")).to_have_text("Team 2")
    expect(points_field(page, "k")).to_have_value("0")  # 5.0 is wrong
    page.keyboard.press("n")  # the next question gets the focus
    expect(page.locator('.review-question[data-key="pulse_plot"]')).to_be_focused()

    page.locator("#mode-question").check()
    page.keyboard.press("n")  # from the radio button: the question after the first
    expect(page.locator(".by-question h2")).to_contain_text("Attach the plot of the angle")
    question = "11. Why does the model of the motor contain an integrator?"
    page.locator("#question-pick").select_option(label=question)
    rows = page.locator(".team-answer")
    expect(rows).to_have_count(3)
    expect(rows.nth(2)).to_contain_text("no idea")
    expect(points_field(page, "why_integrator", "Team 1")).to_have_value("2")  # saved before
    points_field(page, "why_integrator", "Team 2").fill("1.5")
    points_field(page, "why_integrator", "Team 3").fill("0")
    page.locator('[data-action="save-question"]').click()
    expect(page.locator("#review-note")).to_have_text("Saved for 3 teams.")
    assert accessibility_problems(page) == []
    page.keyboard.press("n")
    expect(page.locator(".by-question h2")).to_contain_text("Why is k/s not good enough")

    page.locator("#mode-team").check()
    page.locator("#team-pick").select_option(index=2)
    expect(page.locator("article.submission h2")).to_have_text("Team 3")
    page.locator('article.submission [data-action="save"]').click()  # the suggestions
    expect(page.locator("article.submission .summary")).to_have_text("Total: 0 / 16")

    data = download(page, page.get_by_role("link", name="Download the gradebook (CSV)"))
    rows_by_team = {r["team"]: r for r in csv.DictReader(io.StringIO(data.decode()))}
    assert rows_by_team["Team 1"]["total"] == "4" and rows_by_team["Team 1"]["k"] == "1"
    assert rows_by_team["Team 2"]["why_integrator"] == "1.5"
    assert rows_by_team["Team 2"]["k"] == ""  # never saved by team: only its question
    assert rows_by_team["Team 3"]["total"] == "0" and rows_by_team["Team 3"]["zeta"] == "0"
    assert accessibility_problems(page) == []


def test_only_course_staff_get_the_review_page(browser: Browser, live_server: LiveServer) -> None:
    """A student gets the 403 page; an assistant of one course gets the page with that course."""
    course = make_course(live_server, hand_in=False)
    student = browser.new_context(base_url=live_server.base_url).new_page()
    log_in(student, "student1", "student", then="/worksheets/review")
    expect(student.locator("#forbidden h1")).to_have_text("403 — Forbidden")
    expect(student.locator("#review-filters")).to_have_count(0)
    assert accessibility_problems(student) == []
    student.context.close()

    username, password = make_assistant(live_server, course)
    assistant = browser.new_context(base_url=live_server.base_url).new_page()
    log_in(assistant, username, password, then="/worksheets/review")
    expect(assistant.locator("#course option")).to_have_text([f"{course.code} · Grading at speed"])
    expect(assistant.locator("#review-state")).to_have_text("0 of 0 handed in")
    assistant.context.close()
