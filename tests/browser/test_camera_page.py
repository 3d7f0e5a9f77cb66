"""The station's camera on the Lab 1 page and the Lab 2 motor panel, from a virtual camera through
the agent's video link, the server and the browser (Chromium), against a server of its own (one
station films)."""

from __future__ import annotations

import re
from collections.abc import Iterator

import httpx
import numpy as np
import pytest
from playwright.sync_api import Page, expect

from app.core.db import make_engine, make_sessionmaker
from hardware.station.camera_frames import VideoFrame
from tests.browser.helpers import numbers, use_the_papers_plant
from tests.support.api import bearer
from tests.support.camera import CameraAgent, angle_error
from tests.support.factories import Lab, make_lab
from tests.support.live import LiveServer, serve, settings_for, wait_online

pytestmark = pytest.mark.browser
RUN_S = 3.0
LAB2_RUN_S = 8.0  # time to spare for taking a picture off the page before the unplugging
PERIOD_S = 0.1  # the virtual camera's 10 frames/s
SHOWN = """() => {
  const root = document.getElementById('camera');
  return [Number(root.dataset.frameT), Number(root.dataset.frameSeq)];
}"""
SOCKET_CLOSE = """(path) => new Promise((resolve) => {
  const ws = new WebSocket(`ws://${location.host}${path}`);
  ws.onclose = (event) => resolve([event.code, event.reason]);
})"""


@pytest.fixture
def camera_server(sqlite_url: str) -> Iterator[tuple[LiveServer, Lab, CameraAgent]]:
    engine = make_engine(sqlite_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db)
    engine.dispose()
    with serve(settings_for(sqlite_url)) as server:
        agent = CameraAgent(server.ws_url, lab.station_tokens["S01"])
        try:
            wait_online(server, 1)
            yield server, lab, agent
        finally:
            agent.stop()


def _log_in(page: Page, server: LiveServer, username: str) -> None:
    page.goto(f"{server.base_url}/login")
    page.get_by_label("Username").fill(username)
    page.get_by_label("Password").fill(f"pw-{username}")
    page.locator("#login").click()
    expect(page.locator("#user-name")).to_have_text(username)


def _start(page: Page, server: LiveServer, lab: Lab) -> int:
    page.goto(f"{server.base_url}/lab")
    page.wait_for_function("() => document.querySelectorAll('#station option').length > 1")
    page.select_option("#station", str(lab.station_ids["S01"]))
    page.locator("#duration_s").fill(str(RUN_S))
    page.locator("#start").click()
    expect(page.locator("#run-status")).to_have_attribute("data-status", "running")
    return int(page.locator("#run-id").inner_text().lstrip("#"))


def test_the_picture_shown_is_the_one_taken_at_the_cursor_time(
    page: Page, camera_server: tuple[LiveServer, Lab, CameraAgent]
) -> None:
    """During the run the camera shows up beside the plot; once it is over, moving the cursor
    along the plot shows the picture taken at the cursor's time (within one frame period), whose
    pointer stands at the plotted angle of that time."""
    server, lab, agent = camera_server
    _log_in(page, server, "alice")
    run_id = _start(page, server, lab)
    camera = page.locator("#camera")
    expect(camera).to_be_visible()
    expect(camera).to_have_attribute("data-state", "live")
    expect(camera.locator(".camera-caption")).to_contain_text("Camera, live: picture at t = ")
    expect(page.locator("#run-status")).to_have_attribute("data-status", "completed")
    expect(page.locator("#sample-count")).to_have_text(str(round(RUN_S / 0.01)))
    alice = bearer(server.base_url, "alice", "pw-alice")
    data = httpx.get(
        f"{server.base_url}/api/v1/runs/{run_id}/data?format=json", headers=alice
    ).json()["data"]
    t, y = np.asarray(data["t_s"]), np.asarray(data["y_deg"])

    picture = camera.locator("img")
    over = page.locator("#plot .u-over")
    box = over.bounding_box()
    assert box is not None
    seen: list[tuple[float, float, float]] = []
    for fraction in (0.2, 0.45, 0.7):
        page.mouse.move(box["x"] + box["width"] * fraction, box["y"] + box["height"] / 2)
        expect(camera.locator(".camera-caption")).to_contain_text("at the cursor")
        cursor_t = numbers(page.locator("#plot .u-legend .u-series").first.inner_text())[0]
        frame_t, seq = page.evaluate(SHOWN)
        # What the page shows, as the student sees it (scaled to the panel's width).
        shown = picture.screenshot(animations="disabled")
        scale = picture.bounding_box()["width"] / agent.camera.settings.width  # type: ignore[index]
        frame = VideoFrame(lab.station_ids["S01"], run_id, seq, 0.0, frame_t, 320, 240, shown)
        assert cursor_t - PERIOD_S - 0.02 <= frame_t <= cursor_t + 0.005, (cursor_t, frame_t)
        seen.append((cursor_t, frame_t, angle_error(frame, agent.camera, t, y, scale)))
    assert max(error for _, _, error in seen) < 3.0, seen
    assert len({frame_t for _, frame_t, _ in seen}) == 3  # three different pictures
    moved = np.interp([s[1] for s in seen], t, y)
    assert np.ptp(moved) > 30, seen  # the motor turned between them
    page.mouse.move(box["x"] - 30, box["y"] - 30)
    expect(camera.locator(".camera-caption")).to_contain_text("Camera, recorded: picture at")


def test_a_camera_unplugged_mid_run_says_so_and_the_run_completes(
    page: Page, camera_server: tuple[LiveServer, Lab, CameraAgent]
) -> None:
    server, lab, agent = camera_server
    _log_in(page, server, "alice")
    _start(page, server, lab)
    camera = page.locator("#camera")
    expect(camera).to_have_attribute("data-state", "live")
    agent.camera.unplug()
    expect(camera).to_have_attribute("data-state", "lost")
    expect(camera.locator(".camera-note")).to_have_text(
        "Camera lost: virtual camera unplugged. The run goes on; its samples are unaffected."
    )
    expect(page.locator("#run-status")).to_have_attribute("data-status", "completed")
    expect(page.locator("#sample-count")).to_have_text(str(round(RUN_S / 0.01)))
    expect(camera.locator(".camera-note")).to_contain_text("Camera lost")


def test_the_lab2_motor_panel_shows_the_runs_video_and_says_camera_lost(
    page: Page, camera_server: tuple[LiveServer, Lab, CameraAgent]
) -> None:
    """Lab 2's "Run on the motor": the panel shows the run's pictures beside its plot, live;
    unplugged, it says "Camera lost" and the run still completes with all its samples; the
    pictures taken before stay for the cursor, the pointer at the plotted angle of their time."""
    server, lab, agent = camera_server
    _log_in(page, server, "alice")
    page.goto(f"{server.base_url}/labs/2")
    use_the_papers_plant(page)
    for field, value in {
        "kp": "0.5",
        "ki": "5",
        "ts_ms": "10",
        "duration_s": f"{LAB2_RUN_S:g}",
    }.items():
        page.locator(f"#{field}").fill(value)
    page.locator("#predict").click()
    expect(page.locator("#verdict")).to_have_attribute("data-stable", "true")
    expect(page.locator("#motor-hint")).to_contain_text("kp 0.5, ki 5, kd 0 at Ts = 10 ms")
    expect(page.locator("#motor-hint")).to_contain_text(f"for {LAB2_RUN_S:g} s.")
    panel = page.locator("#motor")
    panel.locator('[data-role="run"]').click()
    camera = panel.locator('[data-role="camera"]')
    expect(camera).to_be_visible()
    expect(camera).to_have_attribute("data-state", "live")
    expect(camera.locator(".camera-caption")).to_contain_text("Camera, live: picture at t = ")
    page.wait_for_function(
        "() => Number(document.querySelector('#motor [data-role=camera]').dataset.frameT) > 1.5"
    )
    agent.camera.unplug()
    expect(camera).to_have_attribute("data-state", "lost")
    expect(camera.locator(".camera-note")).to_have_text(
        "Camera lost: virtual camera unplugged. The run goes on; its samples are unaffected."
    )
    status = panel.locator('[data-role="status"]')
    expect(status).to_have_attribute("data-status", "completed", timeout=60_000)
    expect(panel.locator('[data-role="samples"]')).to_have_text(str(round(LAB2_RUN_S / 0.01)))
    expect(camera.locator(".camera-note")).to_contain_text("Camera lost")
    # The pictures taken before the unplugging stay for the cursor: one of them, as shown.
    box = panel.locator(".u-over").bounding_box()
    assert box is not None
    page.mouse.move(box["x"] + box["width"] * 0.13, box["y"] + box["height"] / 2)
    expect(camera.locator(".camera-caption")).to_contain_text("at the cursor")
    frame_t = float(camera.get_attribute("data-frame-t") or "nan")
    picture = camera.locator("img")
    shown = picture.screenshot(animations="disabled")
    scale = picture.bounding_box()["width"] / agent.camera.settings.width  # type: ignore[index]
    run_id = int(panel.locator('[data-role="run-id"]').inner_text().lstrip("#"))
    alice = bearer(server.base_url, "alice", "pw-alice")
    data = httpx.get(
        f"{server.base_url}/api/v1/runs/{run_id}/data?format=json", headers=alice
    ).json()["data"]
    t, y = np.asarray(data["t_s"]), np.asarray(data["y_deg"])
    frame = VideoFrame(lab.station_ids["S01"], run_id, 0, 0.0, frame_t, 320, 240, shown)
    assert angle_error(frame, agent.camera, t, y, scale) < 3.0, frame_t
    assert abs(np.interp(frame_t, t, y)) > 10, frame_t  # it had turned: 12 o'clock won't do


def test_another_teams_video_is_refused_in_the_browser(
    page: Page, camera_server: tuple[LiveServer, Lab, CameraAgent]
) -> None:
    """Carol (team B), logged in with her browser session, gets neither team A's run's video
    (websocket 1008, REST 404) nor the station's idle view (staff only)."""
    server, lab, _agent = camera_server
    alice = bearer(server.base_url, "alice", "pw-alice")
    body = {
        "station_id": lab.station_ids["S01"],
        "ts_ms": 10,
        "duration_s": RUN_S,
        "reference": {"kind": "pulse", "amplitude": 20, "width_s": 2.5, "period_s": 5.0},
        "controller": {"kind": "open_loop"},
    }
    run_id = httpx.post(f"{server.base_url}/api/v1/runs", json=body, headers=alice).json()["id"]
    _log_in(page, server, "carol")
    closes = [
        page.evaluate(SOCKET_CLOSE, f"/ws/runs/{run_id}/video"),
        page.evaluate(SOCKET_CLOSE, f"/ws/stations/{lab.station_ids['S01']}/video"),
    ]
    assert closes == [
        [1008, "no such run, or not yours"],
        [1008, "a station's camera is for the lab's staff"],
    ]
    reply = page.request.get(f"{server.base_url}/api/v1/runs/{run_id}/video/frame")
    assert reply.status == 404
    station = page.request.get(
        f"{server.base_url}/api/v1/stations/{lab.station_ids['S01']}/video/frame"
    )
    assert station.status == 403


def test_the_wall_shows_the_stations_camera_on_its_tile(
    page: Page, camera_server: tuple[LiveServer, Lab, CameraAgent]
) -> None:
    """The instructor's wall: S01's tile gets its camera's picture (S02 has no camera: no
    picture on its tile), its actions open the station's live camera; unplugged, the tile says
    "camera lost"."""
    server, lab, agent = camera_server
    page.goto(f"{server.base_url}/login")
    page.get_by_label("Username").fill("instructor")
    page.get_by_label("Password").fill("instructor")
    page.locator("#login").click()
    expect(page.locator("#user-name")).to_have_text("instructor")
    page.goto(f"{server.base_url}/lab/wall")
    s01 = page.locator(f'#tiles .tile[data-station-id="{lab.station_ids["S01"]}"]')
    s02 = page.locator(f'#tiles .tile[data-station-id="{lab.station_ids["S02"]}"]')
    expect(s01.locator(".tile-camera")).to_have_attribute("data-state", "live")
    expect(s01.locator(".tile-camera img")).to_have_attribute("src", re.compile("^blob:"))
    expect(s01.locator(".tile-camera")).to_have_attribute("data-run-id", "0")  # idle
    # The station's own view, at the camera's full rate, from the tile's actions.
    s01.locator(".tile-menu summary").click()
    s01.get_by_role("button", name="Camera").click()
    dialog = page.locator("#camera-dialog")
    expect(dialog).to_have_attribute("data-state", "live")
    expect(dialog.locator("#camera-caption")).to_have_text("Idle")
    expect(dialog.locator("img")).to_have_attribute("src", re.compile("^blob:"))
    dialog.get_by_role("button", name="Close").click()
    expect(dialog).to_be_hidden()
    agent.camera.unplug()
    expect(s01.locator(".tile-camera figcaption")).to_have_text("camera lost")
    expect(s02.locator(".tile-camera")).to_have_count(0)
