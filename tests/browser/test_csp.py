"""Every main page under the strict Content-Security-Policy: nothing refused, no page error."""

from __future__ import annotations

import pytest
from playwright.sync_api import ConsoleMessage, Page, Request, expect

from tests.browser.helpers import log_in
from tests.support.live import LiveServer

pytestmark = pytest.mark.browser
PAGES = [
    "/lab",
    "/labs/1",
    "/labs/2",
    "/labs/3",
    "/labs/1/worksheet",
    "/lab/wall",
    "/instructor",
    "/courses",
    "/courses/1",
    "/courses/1/worksheets",
    "/courses/1/calendar",
    "/worksheets/review",
    "/settings",
]
DOCS = {"/docs": ".swagger-ui .info .title", "/redoc": "h1"}
# ReDoc's "API docs by Redocly" badge always asks a CDN for its logo (no option turns it off):
# the policy must block it, and ReDoc then hides the image.
REDOC_LOGO = "https://cdn.redoc.ly/redoc/logo-mini.svg"
BLOCKED = {"/redoc": [f"img-src {REDOC_LOGO}"]}
# Reported by the page itself, so that a violation with no console line is still seen.
LISTEN = """document.addEventListener("securitypolicyviolation", (e) => {
  (window.__violations ||= []).push(`${e.violatedDirective} ${e.blockedURI}`);
});"""


class Watch:
    """What goes wrong in a page: CSP violations, console errors, uncaught errors, requests
    to another host."""

    def __init__(self, page: Page, base_url: str) -> None:
        self.page, self.base_url = page, base_url
        self.console: list[str] = []
        self.errors: list[str] = []
        self.foreign: list[str] = []
        page.add_init_script(LISTEN)
        page.on("console", self._console)
        page.on("pageerror", lambda err: self.errors.append(str(err)))
        page.on("request", self._request)

    def _console(self, message: ConsoleMessage) -> None:
        # The app's own API refusals (a 422 for a page's optional data) are not this test's.
        if message.type == "error" and not message.text.startswith("Failed to load resource"):
            self.console.append(message.text)

    def _request(self, request: Request) -> None:
        if not request.url.startswith((self.base_url, "data:", "blob:")):
            self.foreign.append(request.url)

    def visit(self, path: str, ready: str = "body") -> None:
        """Open ``path``, let its scripts start, and fail on anything that went wrong (but the
        violations ``BLOCKED`` expects)."""
        self.console.clear()
        self.page.goto(path)
        self.page.wait_for_load_state("networkidle")
        expect(self.page.locator(ready).first).to_be_visible()
        expected = BLOCKED.get(path, [])
        violations = self.page.evaluate("window.__violations || []")
        assert violations == expected, f"{path}: {violations}"
        reported = [m for m in self.console if "Content Security Policy" in m]
        assert len(reported) == len(expected), f"{path}: {self.console}"
        assert [m for m in self.console if m not in reported] == [], f"{path}: {self.console}"
        assert self.errors == [], f"{path}: {self.errors}"
        assert [u for u in self.foreign if f"img-src {u}" not in expected] == [], path
        self.foreign.clear()


def test_every_page_runs_under_the_policy(page: Page, live_server: LiveServer) -> None:
    """The login page, then each main page as the instructor: no violation, no page error."""
    watch = Watch(page, live_server.base_url)
    watch.visit("/login", "#login")
    log_in(page, "instructor", "instructor", then="/lab")
    for path in PAGES:
        watch.visit(path)


@pytest.mark.parametrize("path", sorted(DOCS))
def test_the_api_docs_render_offline_under_the_policy(
    page: Page, live_server: LiveServer, path: str
) -> None:
    """Swagger UI and ReDoc render from the vendored files, nothing fetched from elsewhere."""
    watch = Watch(page, live_server.base_url)
    watch.visit(path, DOCS[path])
    expect(page.locator(DOCS[path]).first).to_contain_text("nxtlab")
