"""The review page in Chromium shows a returned worksheet's grades on their way to the LMS:
waiting while the LMS is down (with its error), then in the LMS after "Post again"."""

from __future__ import annotations

import re
import time
from collections.abc import Iterator
from urllib.parse import urlsplit

import httpx
import pytest
from playwright.sync_api import Page, expect
from sqlalchemy import select

from app.core.db import make_engine, make_sessionmaker
from app.courses import service as courses
from app.courses.models import Course
from app.users import service as users
from tests.support.factories import make_lab
from tests.support.forms import PAGE_CSRF
from tests.support.live import LiveServer, serve, settings_for
from tests.support.lti_platform import TestPlatform
from tests.support.patience import patient

pytestmark = pytest.mark.browser
WORKSHEETS = "/api/v1/worksheets"


@pytest.fixture
def tool(sqlite_url: str) -> Iterator[LiveServer]:
    """A tool server of this test's own whose leader posts due grades every 0.2 s."""
    engine = make_engine(sqlite_url)
    with make_sessionmaker(engine)() as db:
        make_lab(db)
    engine.dispose()
    with serve(settings_for(sqlite_url, lti_grade_interval_s=0.2)) as server:
        yield server


def _launch(browser: httpx.Client, lms: TestPlatform, login_hint: str) -> dict[str, str]:
    """A launch by a browser without frames (httpx); its CSRF header for the API."""
    start = browser.get("/lti/login", params=lms.initiation(login_hint))
    assert start.status_code == 302, start.text
    form = TestPlatform.parse_form(httpx.get(start.headers["location"], timeout=60).text)
    landed = browser.post(urlsplit(form.action).path, data=form.form)
    assert landed.status_code == 303, landed.text
    found = PAGE_CSRF.search(browser.get("/settings").text)
    assert found is not None
    return {"X-CSRF-Token": found.group(1)}


def _handed_in(tool: LiveServer, lms: TestPlatform) -> int:
    """Lena and Lou (LMS learners, team A of the LMS course) hand in Lab 1; its id."""
    with (
        httpx.Client(base_url=tool.base_url, timeout=60) as lena,
        httpx.Client(base_url=tool.base_url, timeout=60) as lou,
    ):
        lena_csrf, lou_csrf = _launch(lena, lms, "lena"), _launch(lou, lms, "lou")
        engine = make_engine(tool.settings.database_url)
        with make_sessionmaker(engine)() as db:
            course = db.scalars(select(Course).where(Course.code == "CTRL301")).one()
            members = [users.get_by_username(db, username=n) for n in ("lena", "lou")]
            courses.create_team(db, course=course, name="A", group=None, members=members)  # type: ignore[arg-type]
            db.commit()
        engine.dispose()
        ws = lena.post(WORKSHEETS, json={"lab": 1}, headers=lena_csrf).json()
        body = {"base_revision": 0, "client_id": "p", "answers": {"k": 8.3}}
        assert lena.put(f"{WORKSHEETS}/{ws['id']}/answers", json=body, headers=lena_csrf).is_success
        assert lou.post(f"{WORKSHEETS}/{ws['id']}/submit", headers=lou_csrf).is_success
        return int(ws["id"])


def test_the_review_page_shows_the_lms_gradebook(page: Page, tool: LiveServer) -> None:
    lms = TestPlatform(
        tool_redirect_url=f"{tool.base_url}/lti/launch", tool_url=f"{tool.base_url}/labs/1"
    )
    for hint, role in (("lena", "learner"), ("lou", "learner"), ("ian", "instructor")):
        lms.add_user(hint, role=role, name=f"{hint.title()} {role.title()}")
    with lms.running(), httpx.Client(base_url=tool.base_url, timeout=60) as api:
        token = api.post(
            "/api/v1/auth/token", json={"username": "instructor", "password": "instructor"}
        ).json()["token"]
        registered = api.post(
            "/api/v1/lti/platforms",
            json=lms.registration(),
            headers={"Authorization": f"Bearer {token}"},
        )
        assert registered.status_code == 201, registered.text
        _handed_in(tool, lms)
        lms.tool_jwks = api.get("/lti/jwks").json()
        lms.down = True

        page.goto(f"{lms.base_url}/lms?login_hint=ian")  # Ian launches inside the LMS
        expect(page.frame_locator("iframe").locator("#user-name")).to_have_text("Ian Instructor")
        page.goto(f"{tool.base_url}/worksheets/review")
        team = page.locator("article.submission")
        expect(team.locator("h2")).to_have_text("Team A")
        team.locator('[data-action="save"]').click()
        expect(page.locator("#review-note")).to_have_text("Grades saved.")
        page.locator('article.submission [data-action="return"]').click()
        expect(page.locator("#review-note")).to_have_text("Returned to the team.")
        box = page.locator("article.submission .lms-grades")
        expect(box.locator("h3")).to_have_text("LMS gradebook")
        expect(box.locator("li")).to_have_count(2)

        page.reload()  # the poster has tried meanwhile: the LMS answered 503
        lena = page.locator('.lms-grades li[data-username="lena"]')
        expect(lena).to_have_attribute("data-lms-state", "pending")
        expect(lena).to_contain_text(re.compile(r"waiting to be posted · attempt \d+ at"))
        expect(lena).to_contain_text("Test LMS refused")

        lms.down = False
        page.locator('[data-action="lms-retry"]').click()
        deadline = time.monotonic() + patient(30)
        while len(lms.scores) < 2:  # the retry made them due: the poster's next tick posts
            assert time.monotonic() < deadline, "nothing posted after Post again"
            time.sleep(0.05)
        page.reload()
        expect(page.locator('.lms-grades li[data-lms-state="posted"]')).to_have_count(2)
        expect(lena).to_contain_text("in the LMS")
        expect(page.locator('[data-action="lms-retry"]')).to_be_hidden()
        assert {s["userId"] for _, s in lms.scores} == {"sub-lena", "sub-lou"}
