"""End to end in headless Chromium: an instructor imports a class list and resets a password."""

from __future__ import annotations

import httpx
import pytest
from playwright.sync_api import Page, expect

from tests.browser.course_steps import check_class_list, download_passwords
from tests.browser.helpers import log_in
from tests.support.live import LiveServer

pytestmark = pytest.mark.browser
CLASS = b"""username;display_name;email;group;team
pp_anna;Anna Page;anna@uni.example;C;Team 7
pp_bert;Bert Page;;C;Team 7
pp_cleo;Cleo Page;;D;
"""


def _token_status(base_url: str, username: str, password: str) -> int:
    body = {"username": username, "password": password}
    return httpx.post(f"{base_url}/api/v1/auth/token", json=body).status_code


def test_an_instructor_imports_a_class_list_and_resets_a_password(
    page: Page, live_server: LiveServer
) -> None:
    """Bad rows are listed by line; a good file is previewed, imported, its passwords downloaded
    and working; a reset gives a new password and retires the old one."""
    log_in(page, "instructor", "instructor", then="/courses")
    page.get_by_role("link", name="CTRL3 · Control Engineering 3 (demo)").click()
    expect(page.locator("#students tbody tr")).to_have_count(4)

    check_class_list(page, CLASS + b"student1;;;A;Team 7\npp_bad name;;;C;\n")
    errors = page.locator("#import-errors tbody tr")
    expect(errors).to_have_count(2)
    expect(errors.nth(0).locator("td").nth(0)).to_have_text("5")
    expect(errors.nth(0)).to_contain_text("already in team 'Team 1'")
    expect(errors.nth(1).locator("td").nth(0)).to_have_text("6")
    expect(errors.nth(1).locator("td").nth(1)).to_have_text("username")
    expect(page.locator("#import-confirm")).to_be_hidden()

    check_class_list(page, CLASS)
    expect(page.locator('#import-preview tr[data-action="create"]')).to_have_count(3)
    expect(page.locator("#import-summary")).to_contain_text("Would create 3 account(s)")
    expect(page.locator("#students tbody tr")).to_have_count(4)  # a dry run changes nothing
    page.locator("#import-confirm").click()
    expect(page.locator("#import-summary")).to_contain_text("Created 3 account(s)")
    expect(page.locator("#students tbody tr")).to_have_count(7)
    expect(page.locator('#teams .team-tile[data-team="Team 7"]')).to_contain_text(
        "Anna Page (pp_anna)"
    )

    passwords = download_passwords(page)
    assert sorted(passwords) == ["pp_anna", "pp_bert", "pp_cleo"]
    assert _token_status(live_server.base_url, "pp_anna", passwords["pp_anna"]) == 201

    page.once("dialog", lambda dialog: dialog.accept())
    row = page.locator('#students tr[data-username="pp_anna"]')
    row.get_by_role("button", name="Reset password").click()
    expect(page.locator("#reset-user")).to_have_text("pp_anna")
    new_password = page.locator("#reset-password").inner_text()
    assert new_password and new_password != passwords["pp_anna"]
    assert _token_status(live_server.base_url, "pp_anna", passwords["pp_anna"]) == 401
    assert _token_status(live_server.base_url, "pp_anna", new_password) == 201


def test_a_student_sees_only_their_team_on_the_course_page(page: Page) -> None:
    """No class list, no import, and no other team for a student."""
    log_in(page, "student2", "student", then="/courses")
    page.get_by_role("link", name="CTRL3 · Control Engineering 3 (demo)").click()
    expect(page.locator("#course-role")).to_have_text("You are a student of this course.")
    expect(page.locator("#teams .team-tile")).to_have_count(1)
    expect(page.locator('#teams .team-tile[data-team="Team 1"]')).to_be_visible()
    expect(page.locator("#students-card")).to_be_hidden()
    expect(page.locator("#import-card")).to_be_hidden()
