"""Assignment and grades: a worksheet returned to a team of LMS students is posted to the test
LMS's gradebook for each member (one line item per lab), once, and again after the LMS was
down, on the backoff's schedule."""

from __future__ import annotations

from datetime import timedelta

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from app.core.db import utcnow
from app.core.settings import Settings
from app.lti import grades
from app.services import services_of
from tests.app.lti.conftest import WORKSHEETS, csrf
from tests.support.live import settings_for
from tests.support.lti_platform import TestPlatform


@pytest.fixture
def settings(db_url: str) -> Settings:
    """The app's grade poster off: each test posts with ``grades.post_due`` when it means to."""
    return settings_for(db_url, lti_grade_interval_s=0)


def _states(client: TestClient, ws_id: int) -> dict[str, tuple[str, int]]:
    reply = client.get(f"/api/v1/lti/worksheets/{ws_id}/scores")
    assert reply.status_code == 200, reply.text
    return {s["username"]: (s["state"], s["attempts"]) for s in reply.json()}


def test_a_returned_worksheet_is_posted_once_for_each_member(
    app: FastAPI, client: TestClient, platform: TestPlatform, returned: int
) -> None:
    assert _states(client, returned) == {"lena": ("pending", 0), "lou": ("pending", 0)}
    factory = services_of(app).sessions
    assert grades.post_due(factory) == 2
    [item] = platform.line_items
    assert item["resourceId"] == "nxtlab-lab-1" and item["label"] == "Lab 1 · Modelling"
    assert item["scoreMaximum"] == 16.0
    posted = {score["userId"]: (url, score) for url, score in platform.scores}
    assert set(posted) == {"sub-lena", "sub-lou"}
    url, score = posted["sub-lena"]
    assert url == item["id"]
    assert (score["scoreGiven"], score["scoreMaximum"]) == (3.0, 16.0)
    assert score["gradingProgress"] == "FullyGraded" and "3 of 16 points" in score["comment"]
    assert score["timestamp"]
    assert _states(client, returned) == {"lena": ("posted", 1), "lou": ("posted", 1)}

    assert grades.post_due(factory) == 0  # nothing twice
    again = client.post(f"{WORKSHEETS}/{returned}/return", headers=csrf(client))
    assert again.status_code == 200  # returned again: a new return, posted anew
    assert grades.post_due(factory) == 2
    assert len(platform.scores) == 4 and len(platform.line_items) == 1  # the same column


def test_a_grade_waits_while_the_lms_is_down_and_is_posted_after(
    app: FastAPI, client: TestClient, platform: TestPlatform, returned: int
) -> None:
    factory = services_of(app).sessions
    platform.down = True
    assert grades.post_due(factory) == 0
    assert _states(client, returned) == {"lena": ("pending", 1), "lou": ("pending", 1)}
    [first, *_] = client.get(f"/api/v1/lti/worksheets/{returned}/scores").json()
    assert "Test LMS refused" in first["last_error"]
    assert grades.post_due(factory) == 0  # not due yet: no attempt
    assert _states(client, returned)["lena"] == ("pending", 1)
    later = utcnow() + grades.backoff(1) + timedelta(seconds=1)
    assert grades.post_due(factory, now=later) == 0  # still down: the wait doubles
    assert _states(client, returned)["lena"] == ("pending", 2)
    assert grades.backoff(2) == 2 * grades.backoff(1)
    platform.down = False
    assert grades.post_due(factory, now=later + grades.backoff(2)) == 2
    assert _states(client, returned) == {"lena": ("posted", 3), "lou": ("posted", 3)}
    assert len(platform.scores) == 2


def test_staff_post_a_failed_grade_again(
    app: FastAPI, client: TestClient, platform: TestPlatform, returned: int
) -> None:
    factory = services_of(app).sessions
    platform.down = True
    moment = utcnow()
    for _ in range(grades.MAX_ATTEMPTS):
        grades.post_due(factory, now=moment)
        moment += grades.LAST_RETRY
    assert _states(client, returned)["lena"] == ("failed", grades.MAX_ATTEMPTS)
    platform.down = False
    assert grades.post_due(factory, now=moment + grades.LAST_RETRY) == 0  # failed: given up
    retried = client.post(f"/api/v1/lti/worksheets/{returned}/scores/retry", headers=csrf(client))
    assert retried.status_code == 200
    assert grades.post_due(factory) == 2
    assert _states(client, returned)["lou"][0] == "posted"
