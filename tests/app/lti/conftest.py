"""A test LMS (tests/support/lti_platform.py) registered in the tool, and launches from it."""

from __future__ import annotations

from collections.abc import Iterator
from urllib.parse import urlsplit

import httpx
import httpx2
import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.courses import service as courses
from app.courses.models import Course, CourseStaff, CourseStudent
from app.lti.models import LtiContext, LtiUser
from app.users import service as users
from app.users.models import BrowserSession, User
from tests.conftest import api_token
from tests.support.forms import PAGE_CSRF
from tests.support.lti_platform import Authorization, Forgery, TestPlatform

TOOL = "http://testserver"
WORKSHEETS = "/api/v1/worksheets"


@pytest.fixture
def staff(client: TestClient) -> dict[str, str]:
    """Headers of the lab's instructor (lab staff)."""
    return api_token(client, "instructor", "instructor")


@pytest.fixture
def platform(client: TestClient, staff: dict[str, str]) -> Iterator[TestPlatform]:
    """A running test LMS, registered in the tool by lab staff, with a learner (lena), an
    instructor (ian) and a teaching assistant (tara)."""
    lms = TestPlatform(tool_redirect_url=f"{TOOL}/lti/launch", tool_url=f"{TOOL}/labs/1")
    lms.add_user("lena", role="learner", name="Lena Learner")
    lms.add_user("ian", role="instructor", name="Ian Instructor")
    lms.add_user("tara", role="assistant", name="Tara Assistant")
    with lms.running():
        reply = client.post("/api/v1/lti/platforms", json=lms.registration(), headers=staff)
        assert reply.status_code == 201, reply.text
        yield lms


def authorize(
    client: TestClient, lms: TestPlatform, login_hint: str, *, forge: Forgery | None = None
) -> Authorization:
    """A login initiation at the tool, then the browser's visit to the LMS's authorization
    endpoint (over HTTP): the form the LMS would post to the tool."""
    lms.forge = forge
    start = client.get("/lti/login", params=lms.initiation(login_hint), follow_redirects=False)
    assert start.status_code == 302, start.text
    answer = httpx.get(start.headers["location"], timeout=30)
    assert answer.status_code == 200, answer.text
    return TestPlatform.parse_form(answer.text)


def post_launch(client: TestClient, form: Authorization) -> httpx2.Response:
    """The browser posting the LMS's form to the tool (redirects not followed)."""
    return client.post(urlsplit(form.action).path, data=form.form, follow_redirects=False)


def launch(
    client: TestClient, lms: TestPlatform, login_hint: str, *, forge: Forgery | None = None
) -> httpx2.Response:
    """A whole launch of ``login_hint`` (the tool's reply to the launch itself)."""
    return post_launch(client, authorize(client, lms, login_hint, forge=forge))


def counts(db: Session) -> dict[str, int]:
    """How many rows a launch may make, by table."""
    db.expire_all()
    tables = (User, Course, CourseStudent, CourseStaff, BrowserSession, LtiUser, LtiContext)
    return {t.__tablename__: db.scalar(select(func.count()).select_from(t)) or 0 for t in tables}


def csrf(client: TestClient) -> dict[str, str]:
    found = PAGE_CSRF.search(client.get("/settings").text)
    assert found is not None
    return {"X-CSRF-Token": found.group(1)}


@pytest.fixture
def returned(app: FastAPI, client: TestClient, platform: TestPlatform, db: Session) -> int:
    """Lena and Lou (LMS learners) hand in Lab 1 as a team; Ian (the LMS instructor, signed in
    on ``client``) gives 3 points and returns it. The worksheet's id."""
    platform.add_user("lou", role="learner", name="Lou Student")
    lena, lou = TestClient(app), TestClient(app)  # browsers of their own (one lifespan)
    assert launch(lena, platform, "lena").status_code == 303
    assert launch(lou, platform, "lou").status_code == 303
    course = db.scalars(select(Course).where(Course.code == "CTRL301")).one()
    members = [users.get_by_username(db, username=n) for n in ("lena", "lou")]
    courses.create_team(db, course=course, name="A", group=None, members=members)  # type: ignore[arg-type]
    db.commit()
    opened = lena.post(WORKSHEETS, json={"lab": 1}, headers=csrf(lena))
    assert opened.status_code in (200, 201), opened.text
    ws_id = opened.json()["id"]
    body = {"base_revision": 0, "client_id": "p", "answers": {"k": 8.3}}
    saved = lena.put(f"{WORKSHEETS}/{ws_id}/answers", json=body, headers=csrf(lena))
    assert saved.status_code == 200, saved.text
    assert lou.post(f"{WORKSHEETS}/{ws_id}/submit", headers=csrf(lou)).status_code == 200
    assert launch(client, platform, "ian").status_code == 303
    platform.tool_jwks = client.get("/lti/jwks").json()
    graded = {"grades": {"k": {"points": 1}, "why_integrator": {"points": 2}}}
    staff = csrf(client)
    assert client.put(f"{WORKSHEETS}/{ws_id}/grades", json=graded, headers=staff).status_code == 200
    assert client.post(f"{WORKSHEETS}/{ws_id}/return", headers=staff).status_code == 200
    return int(ws_id)
