"""The site menu: on a phone a "Menu" button that opens and closes it from the keyboard; on a
wide screen every link in one row; the pages of this part pass axe-core as a student and as an
instructor."""

from __future__ import annotations

import pytest
from playwright.sync_api import Page, expect

from tests.browser.helpers import accessibility_problems, log_in

pytestmark = pytest.mark.browser

INSTRUCTOR_LINKS = ["#nav-lab1", "#nav-lab2", "#nav-lab3", "#nav-review", "#nav-instructor"]
MORE_LINKS = ["#nav-courses", "#nav-settings", "#logout"]


def _inside_the_viewport(page: Page, selector: str, width: int) -> bool:
    box = page.locator(selector).bounding_box()
    return box is not None and box["x"] >= 0 and box["x"] + box["width"] <= width


def test_the_instructor_menu_fits_a_phone_and_works_from_the_keyboard(page: Page) -> None:
    """At 390 px the links hide behind "Menu"; Enter opens it with every link inside the
    screen, Escape closes it and returns to the button; the page never scrolls sideways."""
    page.set_viewport_size({"width": 390, "height": 800})
    log_in(page, "instructor", "instructor", then="/settings")
    toggle = page.get_by_role("button", name="Menu")
    expect(toggle).to_be_visible()
    expect(toggle).to_have_attribute("aria-expanded", "false")
    expect(page.locator("#nav-instructor")).to_be_hidden()
    assert page.evaluate("document.documentElement.scrollWidth") <= 390

    page.keyboard.press("Tab")  # the skip link
    page.keyboard.press("Tab")  # the brand
    page.keyboard.press("Tab")
    expect(toggle).to_be_focused()
    page.keyboard.press("Enter")
    expect(toggle).to_have_attribute("aria-expanded", "true")
    for link in INSTRUCTOR_LINKS + MORE_LINKS:
        expect(page.locator(link)).to_be_visible()
        assert _inside_the_viewport(page, link, 390), link
    assert page.evaluate("document.documentElement.scrollWidth") <= 390
    assert accessibility_problems(page) == []
    page.keyboard.press("Tab")
    expect(page.locator("#nav-lab1")).to_be_focused()  # the links follow the button
    page.keyboard.press("Escape")
    expect(toggle).to_have_attribute("aria-expanded", "false")
    expect(toggle).to_be_focused()
    expect(page.locator("#nav-lab1")).to_be_hidden()


def test_on_a_wide_screen_every_link_shows_without_a_button(page: Page) -> None:
    """At 1400 px: no Menu button, every link in one header row."""
    page.set_viewport_size({"width": 1400, "height": 800})
    log_in(page, "instructor", "instructor", then="/settings")
    expect(page.get_by_role("button", name="Menu")).to_be_hidden()
    tops = set()
    for link in INSTRUCTOR_LINKS + MORE_LINKS:
        expect(page.locator(link)).to_be_visible()
        box = page.locator(link).bounding_box()
        assert box is not None
        tops.add(round(box["y"] + box["height"] / 2))
    assert max(tops) - min(tops) <= 4, tops  # one row


PAGES = ["/labs/1", "/settings"]


@pytest.mark.parametrize("width", [1400, 390])
@pytest.mark.parametrize("path", PAGES)
@pytest.mark.parametrize(
    ("username", "password"), [("student3", "student"), ("instructor", "instructor")]
)
def test_the_pages_pass_axe(
    page: Page, path: str, width: int, username: str, password: str
) -> None:
    """No serious or critical axe-core violation, menu closed and (on a phone) open."""
    page.set_viewport_size({"width": width, "height": 900})
    log_in(page, username, password, then=path)
    page.wait_for_load_state("networkidle")
    assert accessibility_problems(page) == []
    if width == 390:
        page.get_by_role("button", name="Menu").click()
        assert accessibility_problems(page) == []


def test_the_lab1_page_loads_without_console_errors_for_an_instructor(page: Page) -> None:
    """An instructor has no team: the page does not ask for the team's model (a 422)."""
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    log_in(page, "instructor", "instructor", then="/labs/1")
    expect(page.locator("#team-model")).to_contain_text("you have no team")
    page.wait_for_load_state("networkidle")
    assert errors == []


def test_the_login_and_forbidden_pages_pass_axe(page: Page) -> None:
    """The login page, logged out, and the 403 page a student gets, at phone width."""
    page.set_viewport_size({"width": 390, "height": 800})
    page.goto("/login")
    assert accessibility_problems(page) == []
    log_in(page, "student3", "student", then="/instructor")
    expect(page.locator("#forbidden h1")).to_contain_text("403")
    assert accessibility_problems(page) == []
    assert page.evaluate("document.documentElement.scrollWidth") <= 390
