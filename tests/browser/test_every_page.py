"""Every page as a student and as an instructor: accessible (axe-core: no serious or critical
violation), usable with the keyboard (every focus visible), light (≤ 150 kB transferred) and
quiet (no console error, no page error on a normal load)."""

from __future__ import annotations

import pytest
from playwright.sync_api import ConsoleMessage, Page, Response

from tests.browser.helpers import accessibility_problems, log_in

pytestmark = pytest.mark.browser
MAX_TRANSFER = 150_000
STUDENT_PAGES = [
    "/lab",
    "/labs/2",
    "/labs/3",
    "/labs/1/worksheet",
    "/labs/2/worksheet",
    "/labs/3/worksheet",
    "/courses",
    "/courses/1",
    "/settings",
]
STAFF_PAGES = [
    *STUDENT_PAGES,
    "/instructor",
    "/lab/wall",
    "/courses/1/calendar",
    "/courses/1/worksheets",
    "/worksheets/review",
    "/worksheets/paper-notes",
    "/lti",
]
# Pages a student may not see: the 403 page, itself checked.
FORBIDDEN = [
    "/instructor",
    "/lab/wall",
    "/worksheets/review",
    "/courses/1/worksheets",
    "/courses/1/calendar",
    "/worksheets/paper-notes",
    "/lti",
]
USERS = {
    "student": ("student1", "student", STUDENT_PAGES + FORBIDDEN),
    "instructor": ("instructor", "instructor", STAFF_PAGES),
}
# What the focused element shows: an outline or a shadow ring (a computed style, not a class).
FOCUS_SHOWN = """() => {
  const el = document.activeElement;
  if (!el || el === document.body) return null;
  const style = getComputedStyle(el);
  const box = el.getBoundingClientRect();
  const ring = (style.outlineStyle !== "none" && parseFloat(style.outlineWidth) > 0)
    || style.boxShadow !== "none";
  return {tag: el.tagName, id: el.id, text: (el.textContent || "").trim().slice(0, 40),
          ring, seen: box.width > 0 && box.height > 0};
}"""


class Load:
    """What one page load cost and said: bytes transferred, console errors, page errors."""

    def __init__(self, page: Page) -> None:
        self.bytes = 0
        self.errors: list[str] = []
        page.on("console", self._console)
        page.on("pageerror", lambda err: self.errors.append(f"page error: {err}"))
        page.on("response", self._response)

    def _console(self, message: ConsoleMessage) -> None:
        if message.type == "error":
            self.errors.append(f"console: {message.text} at {message.location.get('url')}")

    def _response(self, response: Response) -> None:
        if response.url.startswith("data:"):
            return
        sizes = response.request.sizes()
        self.bytes += sizes["responseBodySize"] + sizes["responseHeadersSize"]

    def reset(self) -> None:
        self.bytes, self.errors = 0, []


def _open(page: Page, load: Load, path: str) -> None:
    load.reset()
    page.goto(path)
    page.wait_for_load_state("networkidle")


def _focus_walk(page: Page, presses: int = 25) -> list[str]:
    """Tab through the page: every element that takes the focus is on screen and shows it."""
    problems = []
    for _ in range(presses):
        page.keyboard.press("Tab")
        shown = page.evaluate(FOCUS_SHOWN)
        if shown is None:
            break
        if not (shown["ring"] and shown["seen"]):
            problems.append(f"{shown['tag']}#{shown['id']} '{shown['text']}': {shown}")
    return problems


@pytest.mark.parametrize("who", sorted(USERS))
def test_every_page_is_accessible_light_and_quiet(page: Page, who: str) -> None:
    """Each page: no serious/critical axe violation, a visible focus on everything Tab reaches,
    at most 150 kB transferred, no console or page error."""
    username, password, paths = USERS[who]
    log_in(page, username, password, then="/settings")
    load = Load(page)
    found: dict[str, list[str]] = {}
    for path in paths:
        _open(page, load, path)
        # A refused page's own 403 is logged by the browser like any failed load: expected.
        own_refusal = f"status of 403 (Forbidden) at {page.url}"
        errors = [e for e in load.errors if not (path in FORBIDDEN and e.endswith(own_refusal))]
        problems = accessibility_problems(page) + errors
        if load.bytes > MAX_TRANSFER:
            problems.append(f"{load.bytes} bytes transferred (at most {MAX_TRANSFER})")
        problems += _focus_walk(page)
        if problems:
            found[path] = problems
    assert found == {}
