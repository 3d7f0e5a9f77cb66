"""Two partners edit the same Lab 2 answer at once: the second sees both versions side by side
and chooses; an answer only one of them edited merges without a word."""

from __future__ import annotations

import httpx
import pytest
from playwright.sync_api import Browser, Page, expect

from tests.browser.helpers import log_in
from tests.support.api import bearer
from tests.support.live import LiveServer

pytestmark = pytest.mark.browser


def _open(browser: Browser, server: LiveServer, username: str, *, fake_clock: bool) -> Page:
    page = browser.new_context(base_url=server.base_url).new_page()
    log_in(page, username, "student", then="/labs/2")
    if fake_clock:  # no periodic refresh and no debounce unless the test lets time pass
        page.clock.install()
    page.goto("/labs/2/worksheet")
    expect(page.locator("#worksheet")).to_have_attribute("data-ready", "true")
    return page


def test_same_answer_edited_by_both_partners(browser: Browser, live_server: LiveServer) -> None:
    """student3 saves first; student4's stale edit is shown beside hers and kept on request."""
    first = _open(browser, live_server, "student3", fake_clock=False)
    second = _open(browser, live_server, "student4", fake_clock=True)
    first.locator("#q-effect_kp").fill("Larger kp: smaller ramp error")
    first.locator("#q-effect_ki").fill("No steady-state error")
    expect(first.locator("#save-state")).to_have_attribute("data-state", "saved", timeout=60_000)

    second.locator("#q-effect_kp").fill("Too large a kp is unstable")
    second.clock.run_for(1000)  # the debounce elapses: the save goes and meets her change
    conflict = second.locator('.question[data-key="effect_kp"] .conflict')
    expect(conflict).to_be_visible(timeout=60_000)
    expect(conflict.locator(".yours")).to_have_text("Too large a kp is unstable")
    expect(conflict.locator(".theirs")).to_have_text("Larger kp: smaller ramp error")
    expect(second.locator("#save-state")).to_have_attribute("data-state", "conflict")
    conflict.get_by_role("button", name="Keep mine").click()
    expect(second.locator("#save-state")).to_have_attribute("data-state", "saved", timeout=60_000)
    expect(conflict).to_be_hidden()

    headers = bearer(live_server.base_url, "student3", "student")
    ws_id = second.locator("#worksheet").get_attribute("data-worksheet-id")
    body = httpx.get(f"{live_server.base_url}/api/v1/worksheets/{ws_id}", headers=headers).json()
    assert body["answers"]["effect_kp"]["value"] == "Too large a kp is unstable"
    assert body["answers"]["effect_kp"]["updated_by"] == "student4"
    assert body["answers"]["effect_ki"]["value"] == "No steady-state error"  # merged
    for page in (first, second):
        page.context.close()
