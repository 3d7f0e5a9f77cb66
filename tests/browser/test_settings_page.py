"""End to end in headless Chromium: the settings page's API tokens, used by a script."""

from __future__ import annotations

import re

import httpx
import pytest
from playwright.sync_api import Page, expect

from tests.browser.helpers import log_in
from tests.support.live import LiveServer

pytestmark = pytest.mark.browser


def test_a_student_creates_uses_and_revokes_a_token(page: Page, live_server: LiveServer) -> None:
    """The token is shown once with a curl example; it authenticates a script until revoked."""
    log_in(page, "student3", "student", then="/settings")
    page.get_by_label("Name").fill("browser-test")
    page.locator("#token-create").click()
    secret = page.locator("#token-secret")
    expect(secret).to_have_text(re.compile(r"^nxt_\S{20,}$"))
    token = secret.inner_text()
    expect(page.locator("#token-curl")).to_contain_text(f"Bearer {token}")
    expect(page.locator("#token-curl")).to_contain_text(f"{live_server.base_url}/api/v1/me")
    page.context.grant_permissions(["clipboard-read", "clipboard-write"])
    page.locator("#token-copy").click()
    expect(page.locator("#token-copied")).to_have_text("Copied.")
    assert page.evaluate("navigator.clipboard.readText()") == token

    url, bearer = f"{live_server.base_url}/api/v1/me", {"Authorization": f"Bearer {token}"}
    assert httpx.get(url, headers=bearer).json()["username"] == "student3"
    row = page.locator("#tokens tbody tr", has_text="browser-test")
    expect(row).to_have_attribute("data-state", "active")

    page.once("dialog", lambda dialog: dialog.accept())
    row.get_by_role("button", name="Revoke").click()
    expect(row).to_have_attribute("data-state", "revoked")
    assert httpx.get(url, headers=bearer).status_code == 401
    page.reload()  # the secret is never shown again
    expect(page.locator("#token-new")).to_be_hidden()
    expect(page.locator("#tokens tbody tr", has_text="browser-test")).to_have_attribute(
        "data-state", "revoked"
    )


def test_a_wrong_current_password_is_shown_at_its_field(page: Page) -> None:
    """The password form names the field the server refused, and changes nothing."""
    log_in(page, "student4", "student", then="/settings")
    page.get_by_label("Current password").fill("not my password")
    page.get_by_label("New password").fill("a new secret")
    page.locator("#password-change").click()
    expect(page.locator("#current_password-error")).to_have_text("is not your current password")
    expect(page.locator("#password-done")).to_be_hidden()
