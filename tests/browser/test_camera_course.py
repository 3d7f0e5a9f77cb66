"""Camera recording in Chromium: the course page's setting (instructors change it, off by
default; the students read it) and the recorded run's "Video (AVI)" download beside its data on
the Lab 1 page, present only for a run whose video is kept."""

from __future__ import annotations

import time
from collections.abc import Iterator

import httpx
import pytest
from playwright.sync_api import Page, expect

from app.core.db import make_engine, make_sessionmaker
from tests.support.api import bearer, wait_for_run
from tests.support.camera import CameraAgent
from tests.support.factories import PULSE_RUN, Lab, make_lab
from tests.support.live import LiveServer, serve, settings_for, wait_online

pytestmark = pytest.mark.browser
RUN_S = 2.0


@pytest.fixture
def recording_server(
    sqlite_url: str, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[tuple[LiveServer, Lab, int]]:
    """A live server (its own var dir), a small lab with S01 filming; the course's id."""
    engine = make_engine(sqlite_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db)
    engine.dispose()
    with serve(settings_for(sqlite_url, var_dir=tmp_path_factory.mktemp("var"))) as server:
        agent = CameraAgent(server.ws_url, lab.station_tokens["S01"])
        try:
            wait_online(server, 1)
            staff = bearer(server.base_url, "instructor", "instructor")
            courses = httpx.get(f"{server.base_url}/api/v1/courses", headers=staff).json()
            yield server, lab, int(courses[0]["id"])
        finally:
            agent.stop()


def _log_in(page: Page, server: LiveServer, username: str, password: str) -> None:
    page.goto(f"{server.base_url}/login")
    page.get_by_label("Username").fill(username)
    page.get_by_label("Password").fill(password)
    page.locator("#login").click()
    expect(page.locator("#user-name")).to_have_text(username)


def _run(server: LiveServer, lab: Lab, headers: dict[str, str]) -> int:
    body = {**PULSE_RUN, "duration_s": RUN_S, "station_id": lab.station_ids["S01"]}
    reply = httpx.post(f"{server.base_url}/api/v1/runs", json=body, headers=headers)
    assert reply.status_code == 201, reply.text
    run_id = int(reply.json()["id"])
    wait_for_run(server.base_url, headers, run_id, {"completed"}, 30)
    return run_id


def _kept(server: LiveServer, run_id: int, headers: dict[str, str]) -> bool:
    """Whether the run's video is kept, once its file is closed (a moment after the run)."""
    url = f"{server.base_url}/api/v1/runs/{run_id}/video/info"
    deadline = time.monotonic() + 10
    while True:
        info = httpx.get(url, headers=headers).json()
        if info["recorded"] or time.monotonic() > deadline:
            return bool(info["recorded"])
        time.sleep(0.2)


def test_recording_is_set_on_the_course_page_and_a_recorded_run_offers_its_video(
    page: Page, recording_server: tuple[LiveServer, Lab, int]
) -> None:
    server, lab, course_id = recording_server
    alice = bearer(server.base_url, "alice", "pw-alice")
    before = _run(server, lab, alice)  # recording is off: nothing kept

    _log_in(page, server, "instructor", "instructor")
    page.goto(f"{server.base_url}/courses/{course_id}")
    card = page.locator("#video-card")
    expect(card).to_be_visible()
    expect(page.locator("#video-summary")).to_contain_text("not kept (recording is off)")
    expect(page.locator("#video-recording")).not_to_be_checked()
    expect(page.locator("#video-retention")).to_have_value("7")
    page.locator("#video-recording").check()
    page.locator("#video-retention").fill("0")
    page.locator("#video-save").click()
    expect(page.locator("#retention_days-error")).to_be_visible()
    expect(page.locator("#video-retention")).to_have_attribute("aria-invalid", "true")
    expect(card).to_have_attribute("data-recording", "false")  # refused: nothing changed
    page.locator("#video-retention").fill("3")
    page.locator("#video-save").click()
    expect(page.locator("#video-status")).to_have_text("Saved.")
    expect(page.locator("#video-summary")).to_contain_text("kept with the run for 3 days")
    policy = httpx.get(f"{server.base_url}/api/v1/courses/{course_id}/video", headers=alice)
    assert policy.json() == {"recording": True, "retention_days": 3}

    # A student reads the setting (she is recorded) but may not change it.
    refused = httpx.put(
        f"{server.base_url}/api/v1/courses/{course_id}/video",
        json={"recording": False},
        headers=alice,
    )
    assert refused.status_code == 404, refused.text
    recorded = _run(server, lab, alice)
    assert _kept(server, recorded, alice)
    assert not _kept(server, before, alice)
    carol = bearer(server.base_url, "carol", "pw-carol")  # team B: not her run
    info = httpx.get(f"{server.base_url}/api/v1/runs/{recorded}/video/info", headers=carol)
    assert info.status_code == 404

    page.context.clear_cookies()
    _log_in(page, server, "alice", "pw-alice")
    page.goto(f"{server.base_url}/courses/{course_id}")
    expect(page.locator("#video-summary")).to_contain_text("kept with the run for 3 days")
    expect(page.locator("#video-form")).to_be_hidden()
    page.goto(f"{server.base_url}/lab")
    with_video = page.locator(f'#runs tr[data-run-id="{recorded}"]')
    without = page.locator(f'#runs tr[data-run-id="{before}"]')
    expect(without).to_contain_text("CSV")
    link = with_video.locator('a[data-role="video"]')
    expect(link).to_have_text("Video (AVI)")
    expect(with_video).to_contain_text("CSV")
    expect(without.locator('a[data-role="video"]')).to_have_count(0)
    href = link.get_attribute("href")
    assert href == f"/api/v1/runs/{recorded}/video"
    with page.expect_download() as download:
        link.click()
    assert download.value.suggested_filename == f"nxtlab-run-{recorded}.avi"
    with open(download.value.path(), "rb") as handle:
        head = handle.read(12)
    assert head[:4] == b"RIFF" and head[8:12] == b"AVI "
