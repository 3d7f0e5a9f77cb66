"""The staff card of a course's page in Chromium: an instructor adds an assistant by username,
sees them listed and removes them; an unknown username is refused beside its field; an
assistant trying to change the staff is shown the API's refusal."""

from __future__ import annotations

import httpx
import pytest
from playwright.sync_api import Page, expect

from tests.browser.helpers import log_in
from tests.support.api import bearer
from tests.support.live import LiveServer

pytestmark = pytest.mark.browser


def test_an_instructor_adds_and_removes_an_assistant(page: Page, live_server: LiveServer) -> None:
    """On a new course: refused for an unknown user, listed once added, gone once removed."""
    headers = bearer(live_server.base_url, "instructor", "instructor")
    body = {"code": "STAFF-UI", "title": "Staff page course"}
    reply = httpx.post(f"{live_server.base_url}/api/v1/courses", json=body, headers=headers)
    assert reply.status_code == 201, reply.text
    course_id = reply.json()["id"]

    log_in(page, "instructor", "instructor", then=f"/courses/{course_id}")
    expect(page.locator("#course-title")).to_have_text("STAFF-UI · Staff page course")
    rows = page.locator("#staff tbody tr")
    expect(rows).to_have_count(0)
    page.locator("#staff-username").fill("nobody_here")
    page.locator("#staff-add").click()
    expect(page.locator('[id="username-error"]')).to_contain_text("no user 'nobody_here'")
    expect(page.locator("#staff-username")).to_have_attribute("aria-invalid", "true")

    page.locator("#staff-username").fill("assistant")
    page.locator("#staff-role").select_option("assistant")
    page.locator("#staff-add").click()
    expect(page.locator("#staff-status")).to_contain_text("assistant is now an assistant")
    expect(page.locator('[id="username-error"]')).to_be_hidden()
    expect(rows).to_have_count(1)
    expect(page.locator('#staff tr[data-username="assistant"]')).to_contain_text("Assistant")
    page.reload()
    expect(rows).to_have_count(1)
    staff = httpx.get(f"{live_server.base_url}/api/v1/courses/{course_id}/staff", headers=headers)
    assert [(s["username"], s["role"]) for s in staff.json()] == [("assistant", "assistant")]

    page.once("dialog", lambda dialog: dialog.accept())
    page.locator('#staff tr[data-username="assistant"]').get_by_role(
        "button", name="Remove"
    ).click()
    expect(page.locator("#staff-status")).to_contain_text("no longer on the staff")
    expect(rows).to_have_count(0)
    staff = httpx.get(f"{live_server.base_url}/api/v1/courses/{course_id}/staff", headers=headers)
    assert staff.json() == []


def test_an_assistant_is_shown_the_apis_refusal(page: Page) -> None:
    """The demo course lists its staff; an assistant adding someone gets the 403's message."""
    log_in(page, "assistant", "assistant", then="/courses")
    page.get_by_role("link", name="CTRL3 · Control Engineering 3 (demo)").click()
    expect(page.locator('#staff tr[data-username="assistant"]')).to_contain_text("Assistant")
    page.locator("#staff-username").fill("student1")
    page.locator("#staff-add").click()
    expect(page.locator("#staff-error")).to_have_text("only the course's instructors may change it")
    expect(page.locator('#staff tr[data-username="student1"]')).to_have_count(0)
