"""The leader's grade poster posts a returned worksheet's grades by itself."""

from __future__ import annotations

import time

import pytest
from fastapi.testclient import TestClient

from app.core.settings import Settings
from tests.support.live import settings_for
from tests.support.lti_platform import TestPlatform
from tests.support.patience import patient


@pytest.fixture
def settings(db_url: str) -> Settings:
    """The poster ticking every 0.2 s."""
    return settings_for(db_url, lti_grade_interval_s=0.2)


def test_the_poster_posts_the_returned_grades(
    client: TestClient,
    platform: TestPlatform,
    returned: int,
) -> None:
    deadline = time.monotonic() + patient(30)
    while len(platform.scores) < 2:
        assert time.monotonic() < deadline, "the poster posted nothing"
        time.sleep(0.05)
    states = client.get(f"/api/v1/lti/worksheets/{returned}/scores").json()
    assert {s["state"] for s in states} == {"posted"}
