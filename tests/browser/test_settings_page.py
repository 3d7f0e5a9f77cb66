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


def test_every_password_problem_is_shown_at_once(page: Page) -> None:
    """A wrong current password and a too short new one: both fields say why, in one go."""
    log_in(page, "student4", "student", then="/settings")
    page.get_by_label("Current password").fill("not my password")
    page.get_by_label("New password").fill("short")
    page.locator("#password-change").click()
    expect(page.locator("#current_password-error")).to_have_text("is not your current password")
    expect(page.locator("#new_password-error")).to_have_text("needs at least 8 characters")
    expect(page.locator("#new-password")).to_have_attribute("aria-invalid", "true")
    expect(page.locator("#current-password")).to_have_attribute("aria-invalid", "true")
    expect(page.locator("#password-done")).to_be_hidden()


LONG_NAME = "a-token-for-the-nightly-identification-script-of-team-seven-"  # 60, no break


@pytest.mark.parametrize("width", [1400, 390])
def test_a_long_token_name_stays_inside_its_card(page: Page, width: int) -> None:
    """A 64-character name wraps in its cell: the table stays on the card, the page does not
    scroll sideways, and the name is all there."""
    page.set_viewport_size({"width": width, "height": 900})
    log_in(page, "student2", "student", then="/settings")
    name_typed = f"{LONG_NAME}{width:04d}"  # 64 characters, the longest name there is
    page.get_by_label("Name").fill(name_typed)
    page.locator("#token-create").click()
    row = page.locator("#tokens tbody tr", has_text=name_typed)
    expect(row).to_have_attribute("data-state", "active")
    card = page.locator("#tokens-card").bounding_box()
    wrap = page.locator("#tokens-card .table-wrap").bounding_box()
    assert card and wrap
    assert wrap["x"] + wrap["width"] <= card["x"] + card["width"]
    assert page.evaluate("document.documentElement.scrollWidth") <= width
    if width == 1400:  # room enough: the whole table shows, nothing to scroll
        table = page.locator("#tokens").bounding_box()
        assert table and table["x"] + table["width"] <= card["x"] + card["width"]
    expect(row.locator("td.name")).to_have_text(name_typed)
    page.once("dialog", lambda dialog: dialog.accept())
    row.get_by_role("button", name="Revoke").click()  # leave the user's tokens as they were
    expect(row).to_have_attribute("data-state", "revoked")
