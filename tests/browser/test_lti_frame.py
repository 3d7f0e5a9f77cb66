"""A launch from a minimal LMS page into the tool's frame, in Chromium: the learner arrives
signed in on the linked lab page inside the LMS's page (the tool on another origin)."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest
from playwright.sync_api import Page, expect

from app.core.db import make_engine, make_sessionmaker
from tests.support.factories import make_lab
from tests.support.live import LiveServer, serve, settings_for
from tests.support.lti_platform import TestPlatform

pytestmark = pytest.mark.browser


@pytest.fixture
def tool(sqlite_url: str) -> Iterator[LiveServer]:
    """A tool server of this test's own, with the small lab (instructor/instructor)."""
    engine = make_engine(sqlite_url)
    with make_sessionmaker(engine)() as db:
        make_lab(db)
    engine.dispose()
    with serve(settings_for(sqlite_url)) as server:
        yield server


def test_a_learner_launches_into_the_tools_frame(page: Page, tool: LiveServer) -> None:
    lms = TestPlatform(
        tool_redirect_url=f"{tool.base_url}/lti/launch", tool_url=f"{tool.base_url}/labs/2"
    )
    lms.add_user("lena", role="learner", name="Lena Learner")
    with lms.running(), httpx.Client(base_url=tool.base_url, timeout=60) as api:
        login = api.post(
            "/api/v1/auth/token", json={"username": "instructor", "password": "instructor"}
        )
        staff = {"Authorization": f"Bearer {login.json()['token']}"}
        made = api.post("/api/v1/lti/platforms", json=lms.registration(), headers=staff)
        assert made.status_code == 201, made.text

        page.goto(f"{lms.base_url}/lms?login_hint=lena")
        frame = page.frame_locator("iframe[title=nxtlab]")
        expect(frame.locator("#user-name")).to_have_text("Lena Learner", timeout=30_000)
        expect(frame.locator("#nav-lab2")).to_be_visible()
        framed = next(f for f in page.frames if f.url.startswith(tool.base_url))
        assert framed.url == f"{tool.base_url}/labs/2"
        assert page.url.startswith(lms.base_url)  # still the LMS's page around it
