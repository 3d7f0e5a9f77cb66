"""Behind HTTPS a launch works inside the LMS's frame: the state and session cookies are
``SameSite=None; Secure; Partitioned``, and the pages may be framed by that LMS only."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from app.services import services_of
from tests.app.lti.conftest import authorize, post_launch
from tests.conftest import api_token
from tests.support.factories import make_lab
from tests.support.live import settings_for
from tests.support.lti_platform import TestPlatform

TOOL = "https://testserver"


@pytest.fixture
def https_client(db_url: str) -> Iterator[TestClient]:
    """The tool as served behind HTTPS (``NXTLAB_SECURE_COOKIES=true``)."""
    app = create_app(settings_for(db_url, secure_cookies=True))
    with services_of(app).sessions() as db:
        make_lab(db)
    with TestClient(app, base_url=TOOL) as client:
        yield client


def test_the_cookies_of_a_launch_work_in_another_sites_frame(https_client: TestClient) -> None:
    lms = TestPlatform(tool_redirect_url=f"{TOOL}/lti/launch", tool_url=f"{TOOL}/labs/2")
    lms.add_user("lena", role="learner")
    with lms.running():
        staff = api_token(https_client, "instructor", "instructor")
        made = https_client.post("/api/v1/lti/platforms", json=lms.registration(), headers=staff)
        assert made.status_code == 201, made.text
        start = https_client.get(
            "/lti/login", params=lms.initiation("lena"), follow_redirects=False
        )
        state_cookie = start.headers["set-cookie"].lower()
        for flag in ("samesite=none", "secure", "partitioned", "httponly", "path=/lti"):
            assert flag in state_cookie
        https_client.cookies.clear()
        form = authorize(https_client, lms, "lena")
        reply = post_launch(https_client, form)
        assert reply.status_code == 303, reply.text
        assert reply.headers["location"] == "/labs/2"
        session_cookie = next(
            c.lower()
            for c in reply.headers.get_list("set-cookie")
            if c.startswith("nxtlab_session=")
        )
        for flag in ("samesite=none", "secure", "partitioned", "httponly"):
            assert flag in session_cookie
        page = https_client.get("/labs/2")
        assert page.status_code == 200
        assert f"frame-ancestors 'self' {lms.base_url}" in page.headers["content-security-policy"]


def test_a_password_login_keeps_the_strict_cookie(https_client: TestClient) -> None:
    from tests.support.forms import form_csrf

    csrf = form_csrf(https_client.get("/login").text)
    reply = https_client.post(
        "/login",
        data={"username": "alice", "password": "pw-alice", "csrf_token": csrf},
        follow_redirects=False,
    )
    assert reply.status_code == 303
    cookie = next(
        c.lower() for c in reply.headers.get_list("set-cookie") if c.startswith("nxtlab_session=")
    )
    assert "samesite=lax" in cookie and "partitioned" not in cookie
    page = https_client.get("/labs/1")
    assert "frame-ancestors 'none'" in page.headers["content-security-policy"]
    assert page.headers["x-frame-options"] == "DENY"
