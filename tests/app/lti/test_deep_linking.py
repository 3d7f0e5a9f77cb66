"""Deep linking: an instructor adding nxtlab in the LMS picks a lab; the LMS receives a link to
that lab's page, signed with the tool's published key."""

from __future__ import annotations

import re

import httpx
import httpx2
from fastapi.testclient import TestClient
from sqlalchemy.orm import Session

from tests.app.lti.conftest import counts, post_launch
from tests.support.lti_platform import DEEP_LINKING_SETTINGS, LTI, Forgery, TestPlatform

DL = "https://purl.imsglobal.org/spec/lti-dl/claim/"
HIDDEN = re.compile(r'name="(\w+)" value="([^"]*)"')


def _deep_linking_launch(client: TestClient, lms: TestPlatform, login_hint: str) -> httpx2.Response:
    params = lms.initiation(login_hint, deep_linking=True)
    start = client.get("/lti/login", params=params, follow_redirects=False)
    assert start.status_code == 302, start.text
    answer = httpx.get(start.headers["location"], timeout=30)
    return post_launch(client, TestPlatform.parse_form(answer.text))


def test_an_instructor_picks_lab_2_and_the_lms_gets_a_signed_link_to_it(
    client: TestClient, platform: TestPlatform
) -> None:
    reply = _deep_linking_launch(client, platform, "ian")
    assert reply.status_code == 303, reply.text
    assert reply.headers["location"] == "/lti/deep-link"
    pick = client.get("/lti/deep-link")
    assert pick.status_code == 200
    assert all(f"Lab {n}" in pick.text for n in (1, 2, 3))
    csrf = dict(HIDDEN.findall(pick.text))["csrf_token"]

    answer = client.post("/lti/deep-link", data={"lab": "2", "csrf_token": csrf})
    assert answer.status_code == 200, answer.text
    assert f"form-action 'self' {platform.base_url}" in answer.headers["content-security-policy"]
    action = re.search(r'<form method="post" action="([^"]+)"', answer.text)
    assert action is not None and action.group(1) == f"{platform.base_url}/deep-link-return"
    token = dict(HIDDEN.findall(answer.text))["JWT"]

    platform.tool_jwks = client.get("/lti/jwks").json()
    posted = httpx.post(action.group(1), data={"JWT": token}, timeout=30)
    assert posted.status_code == 200, posted.text
    [link] = platform.deep_links
    assert link[LTI + "message_type"] == "LtiDeepLinkingResponse"
    assert link[LTI + "deployment_id"] == platform.deployment_id
    assert link[DL + "data"] == "opaque-data-42"
    [item] = link[DL + "content_items"]
    assert item["type"] == "ltiResourceLink"
    assert item["url"] == "http://testserver/labs/2"
    assert item["title"].startswith("Lab 2")

    again = client.post("/lti/deep-link", data={"lab": "1", "csrf_token": csrf})
    assert again.status_code == 400  # one answer per request
    assert "no lab choice to send back" in again.text


def test_a_learner_cannot_choose_what_the_course_links_to(
    client: TestClient, platform: TestPlatform, db: Session
) -> None:
    before = counts(db)
    reply = _deep_linking_launch(client, platform, "lena")
    assert reply.status_code == 403
    assert "Only the course&#39;s instructors and assistants add" in reply.text
    assert counts(db) == before
    assert client.get("/lti/deep-link", follow_redirects=False).status_code == 303  # no session


def test_a_content_selection_that_accepts_no_links_is_refused(
    client: TestClient, platform: TestPlatform, db: Session
) -> None:
    before = counts(db)
    settings = {"deep_link_return_url": f"{platform.base_url}/deep-link-return"}
    platform.forge = Forgery(claims={DEEP_LINKING_SETTINGS: {**settings, "accept_types": ["file"]}})
    reply = _deep_linking_launch(client, platform, "ian")
    assert reply.status_code == 400
    assert "does not accept links (ltiResourceLink)" in reply.text
    assert counts(db) == before
