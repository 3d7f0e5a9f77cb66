"""The lab staff's LTI page in Chromium: the values to paste into the LMS, a platform
registered through the form (a bad URL named at its field first), and the key rotated."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from playwright.sync_api import Page, expect

from app.core.db import make_engine, make_sessionmaker
from tests.support.factories import make_lab
from tests.support.live import LiveServer, serve, settings_for

pytestmark = pytest.mark.browser
FORM = {
    "name": "University Moodle",
    "issuer": "https://moodle.example.edu",
    "client_id": "abc123",
    "auth_login_url": "https://moodle.example.edu/mod/lti/auth.php",
    "auth_token_url": "https://moodle.example.edu/mod/lti/token.php",
    "jwks_url": "http://moodle.example.edu/mod/lti/certs.php",  # not https: refused
    "deployment_ids": "1, 2",
}


@pytest.fixture
def tool(sqlite_url: str) -> Iterator[LiveServer]:
    """A tool server of this test's own, with the small lab (instructor/instructor)."""
    engine = make_engine(sqlite_url)
    with make_sessionmaker(engine)() as db:
        make_lab(db)
    engine.dispose()
    with serve(settings_for(sqlite_url)) as server:
        yield server


def test_staff_register_a_platform_and_rotate_the_key(page: Page, tool: LiveServer) -> None:
    page.goto(f"{tool.base_url}/login")
    page.get_by_label("Username").fill("instructor")
    page.get_by_label("Password").fill("instructor")
    page.locator("#login").click()
    expect(page.locator("#user-name")).to_have_text("instructor")
    page.goto(f"{tool.base_url}/lti")
    expect(page.locator('[data-config="login_url"]')).to_have_text(f"{tool.base_url}/lti/login")
    expect(page.locator('[data-config="jwks_url"]')).to_have_text(f"{tool.base_url}/lti/jwks")
    expect(page.locator("#platforms-empty")).to_be_visible()

    for field, value in FORM.items():
        page.fill(f"#platform-{field}", value)
    page.click("#platform-create")
    expect(page.locator("#jwks_url-error")).to_contain_text("https://")
    page.fill("#platform-jwks_url", "https://moodle.example.edu/mod/lti/certs.php")
    page.click("#platform-create")
    row = page.locator("#platforms tbody tr")
    expect(row).to_have_count(1)
    expect(row).to_contain_text("University Moodle")
    expect(row).to_contain_text("1, 2")

    old = page.locator("#key-id").inner_text()
    page.once("dialog", lambda dialog: dialog.accept())
    page.click("#key-rotate")
    expect(page.locator("#key-status")).to_have_text("Rotated.")
    assert page.locator("#key-id").inner_text() != old
