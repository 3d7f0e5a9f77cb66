"""The worksheet form editor in Chromium: an instructor changes Lab 1's form (a number's expected
value and tolerance, a new multiple-choice question), a bad value is shown next to its field, a
student's new worksheet has the change, and the paper's text is restored; an assistant may only
read the forms, a student gets the 403 page."""

from __future__ import annotations

from typing import Any

import httpx
import pytest
from playwright.sync_api import Browser, Locator, Page, expect

from tests.browser.helpers import log_in
from tests.support.api import bearer
from tests.support.live import LiveServer

pytestmark = pytest.mark.browser
PROMPT = "Is the angle gained proportional to the pulse's amplitude?"
PAPER_ANGLE = 410
"""The paper form's expected angle at t = 2.5 s (the paper's 417° is the pulse's total gain)."""


def _field(question: Locator, name: str) -> Locator:
    return question.locator(f'[data-field$=".{name}"]').first


def _error_of(page: Page, question: Locator, name: str) -> Locator:
    path = _field(question, name).get_attribute("data-field")
    return page.locator(f'[id="{path}-error"]')


def _lab1_template(server: LiveServer) -> Any:
    headers = bearer(server.base_url, "instructor", "instructor")
    courses = httpx.get(f"{server.base_url}/api/v1/courses", headers=headers).json()
    course_id = next(c["id"] for c in courses if c["code"] == "CTRL3")
    url = f"{server.base_url}/api/v1/courses/{course_id}/worksheet-templates"
    return next(t for t in httpx.get(url, headers=headers).json() if t["lab"] == 1)


def _open_editor(page: Page) -> None:
    log_in(page, "instructor", "instructor", then="/courses")
    page.get_by_role("link", name="CTRL3 · Control Engineering 3 (demo)").click()
    page.locator("#templates-link").click()
    expect(page.locator("#templates")).to_have_attribute("data-ready", "true")


def test_an_instructor_edits_lab_1s_form_and_a_student_sees_it(
    page: Page, browser: Browser, live_server: LiveServer
) -> None:
    """Bad values are refused beside their fields; the saved form survives a reload, is what a
    student's new worksheet shows, and the paper's text comes back on request."""
    _open_editor(page)
    expect(page.locator("#editor-title")).to_contain_text("Lab 1")
    angle = page.locator('fieldset[data-key="pulse_angle"]')
    expect(_field(angle, "expected")).to_have_value(str(PAPER_ANGLE))
    _field(angle, "expected").fill("420")
    _field(angle, "tolerance").fill("-0.1")
    observation = page.locator('[data-section="observation"]')
    observation.locator("select").last.select_option("choice")
    observation.get_by_role("button", name="Add question").click()
    added = page.locator('fieldset[data-key="choice_1"]')
    expect(added).to_have_attribute("data-kind", "choice")
    page.locator("#tpl-save").click()  # a negative tolerance and an empty prompt

    expect(_error_of(page, angle, "tolerance")).to_contain_text("greater than or equal to 0")
    expect(_field(angle, "tolerance")).to_have_attribute("aria-invalid", "true")
    expect(_error_of(page, added, "prompt")).to_contain_text("at least 1 character")
    unsaved = {q["key"]: q for s in _lab1_template(live_server)["sections"] for q in s["questions"]}
    assert unsaved["pulse_angle"]["expected"] == PAPER_ANGLE and "choice_1" not in unsaved

    _field(angle, "tolerance").fill("0.1")
    _field(added, "prompt").fill(PROMPT)
    added.locator('[data-field$=".options.0.label"]').fill(
        "Yes, twice the amplitude gives twice the angle"
    )
    added.locator('[data-field$=".options.1.label"]').fill("No")
    _field(added, "expected").select_option("a")
    page.locator("#tpl-save").click()
    expect(page.locator("#save-status")).to_contain_text("Saved: version")
    expect(_error_of(page, angle, "tolerance")).to_be_hidden()

    page.reload()
    expect(page.locator("#templates")).to_have_attribute("data-ready", "true")
    expect(_field(angle, "expected")).to_have_value("420")
    expect(_field(angle, "tolerance")).to_have_value("0.1")
    expect(_field(added, "prompt")).to_have_value(PROMPT)
    expect(_field(added, "expected")).to_have_value("a")
    saved = _lab1_template(live_server)
    questions = {q["key"]: q for s in saved["sections"] for q in s["questions"]}
    assert (questions["pulse_angle"]["expected"], questions["pulse_angle"]["tolerance"]) == (
        420,
        0.1,
    )
    assert questions["choice_1"]["options"][0]["key"] == "a"

    student = browser.new_page(base_url=live_server.base_url)
    log_in(student, "student3", "student", then="/labs/1/worksheet")
    expect(student.locator("#worksheet")).to_have_attribute("data-ready", "true")
    expect(student.get_by_text(PROMPT)).to_be_visible()
    expect(student.locator('label[for="q-choice_1-a"]')).to_contain_text("twice the angle")

    page.once("dialog", lambda dialog: dialog.accept())
    page.locator("#tpl-reset").click()
    expect(page.locator("#save-status")).to_contain_text("restored")
    expect(added).to_have_count(0)
    expect(_field(angle, "expected")).to_have_value(str(PAPER_ANGLE))
    student.reload()  # the worksheet already opened keeps its version
    expect(student.get_by_text(PROMPT)).to_be_visible()
    student.close()


def test_assistants_read_the_forms_and_students_are_refused(
    page: Page, browser: Browser, base_url: str
) -> None:
    """An assistant sees the forms without Save; a student gets the 403 page."""
    log_in(page, "assistant", "assistant", then="/courses")
    page.get_by_role("link", name="CTRL3 · Control Engineering 3 (demo)").click()
    page.locator("#templates-link").click()
    expect(page.locator("#templates")).to_have_attribute("data-ready", "true")
    expect(page.locator("#templates-readonly")).to_be_visible()
    expect(page.locator("#tpl-save")).to_be_disabled()
    expect(page.locator("#tpl-reset")).to_be_disabled()
    expect(page.locator("#template-list a")).to_have_count(3)
    url = page.url

    student = browser.new_page(base_url=base_url)
    log_in(student, "student1", "student", then="/courses")
    student.get_by_role("link", name="CTRL3 · Control Engineering 3 (demo)").click()
    expect(student.locator("#course-role")).to_have_text("You are a student of this course.")
    expect(student.locator("#templates-link")).to_be_hidden()
    response = student.goto(url)
    assert response is not None and response.status == 403
    expect(student.locator("#forbidden")).to_contain_text("403")
    student.close()
