"""The lab wall in headless Chromium: every demo station live, a run filling its tile's plot."""

from __future__ import annotations

import tempfile
from pathlib import Path

import httpx
import pytest
from playwright.sync_api import Page, expect

from app.core.db import make_engine, make_sessionmaker
from tests.browser.course_steps import wall_tile
from tests.browser.helpers import log_in
from tests.support.api import bearer
from tests.support.factories import make_lab
from tests.support.live import LiveServer, free_port, serve, settings_for
from tests.support.sessions import plan

pytestmark = pytest.mark.browser
SCREENSHOT = Path(tempfile.gettempdir()) / "wall.png"  # looked at by a person after a run
RUN = {
    "ts_ms": 10,
    "duration_s": 4.0,
    "label": "wall check",
    "reference": {"kind": "pulse", "amplitude": 20, "width_s": 2.0, "period_s": 4.0},
    "controller": {"kind": "open_loop"},
}


def test_the_wall_shows_a_run_live_on_its_station(page: Page, live_server: LiveServer) -> None:
    log_in(page, "instructor", "instructor", then="/instructor")
    page.locator("#open-wall").click()
    page.wait_for_url("**/lab/wall")
    tiles = page.locator("#tiles .tile")
    expect(tiles).to_have_count(15)
    expect(tiles.first.locator(".tile-name")).to_have_text("S01")
    expect(page.locator("#ws-state")).to_have_attribute("data-state", "live")
    expect(page.locator("#tiles .tile canvas")).to_have_count(15)
    tile = wall_tile(page, "S14")
    expect(tile).to_have_attribute("data-status", "idle")

    headers = bearer(live_server.base_url, "instructor", "instructor")
    stations = httpx.get(f"{live_server.base_url}/api/v1/stations", headers=headers).json()
    station_id = next(s["id"] for s in stations if s["name"] == "S14")
    created = httpx.post(
        f"{live_server.base_url}/api/v1/runs",
        json={**RUN, "station_id": station_id},
        headers=headers,
    )
    assert created.status_code == 201, created.text
    run_id = created.json()["id"]

    expect(tile).to_have_attribute("data-status", "busy", timeout=60_000)
    expect(tile).to_have_attribute("data-run-id", str(run_id))
    expect(tile.locator(".tile-run")).to_contain_text(f"#{run_id} wall check")
    expect(tile.locator(".tile-left")).to_contain_text("s left")
    page.wait_for_function(
        "(el) => Number(el.dataset.points) >= 20", arg=tile.element_handle(), timeout=60_000
    )
    page.screenshot(path=str(SCREENSHOT), full_page=True)
    expect(tile).to_have_attribute("data-status", "idle", timeout=60_000)
    expect(tile.locator(".tile-run")).to_have_text(f"last run #{run_id}")
    assert int(tile.get_attribute("data-points") or 0) >= 60  # 4 s at 20 samples/s, nearly
    expect(page.locator("#wall-progress")).to_contain_text("completed")


def test_students_get_the_403_page_for_the_wall(page: Page) -> None:
    log_in(page, "student4", "student", then="/lab")
    response = page.goto("/lab/wall")
    assert response is not None
    assert response.status == 403
    expect(page.locator("#forbidden h1")).to_contain_text("403")


def test_the_wall_reconnects_by_itself_after_a_server_restart(page: Page, sqlite_url: str) -> None:
    engine = make_engine(sqlite_url)
    with make_sessionmaker(engine)() as db:
        make_lab(db)
    engine.dispose()
    port = free_port()
    with serve(settings_for(sqlite_url), port=port) as server:
        page.goto(f"{server.base_url}/login")
        page.get_by_label("Username").fill("instructor")
        page.get_by_label("Password").fill("instructor")
        page.locator("#login").click()
        page.goto(f"{server.base_url}/lab/wall")
        expect(page.locator("#ws-state")).to_have_attribute("data-state", "live")
        expect(page.locator("#tiles .tile")).to_have_count(2)
        expect(page.locator("#tiles .tile").first).to_have_attribute("data-status", "offline")
    expect(page.locator("#ws-state")).to_have_attribute("data-state", "down")
    with serve(settings_for(sqlite_url), port=port):
        expect(page.locator("#ws-state")).to_have_attribute("data-state", "live", timeout=60_000)
        expect(page.locator("#tiles .tile")).to_have_count(2)
        expect(page.locator("#wall-queue")).to_have_text("Queue: 0 waiting")


def test_the_wall_header_shows_the_session_on_now(page: Page, sqlite_url: str) -> None:
    engine = make_engine(sqlite_url)
    with make_sessionmaker(engine)() as db:
        plan(db, make_lab(db), starts_h=-0.5)
    engine.dispose()
    with serve(settings_for(sqlite_url)) as server:
        page.goto(f"{server.base_url}/login")
        page.get_by_label("Username").fill("instructor")
        page.get_by_label("Password").fill("instructor")
        page.locator("#login").click()
        page.goto(f"{server.base_url}/lab/wall")
        line = page.locator("#wall-sessions .wall-session")
        expect(line).to_have_count(1)
        expect(line).to_contain_text("T G · lab 1")
        expect(line).to_contain_text("min left · ran 0/2 · handed in 0/2 · 0 queued")
        expect(line.locator(".wall-team")).to_have_text(["A@S01", "B@S02"])
        expect(page.locator("#wall-progress")).to_be_hidden()


def test_a_tile_names_the_team_and_acts_on_its_station(page: Page, live_server: LiveServer) -> None:
    """A run of the team called "Team 1" reads "Team 1 · #…" on its tile (not "Team Team 1");
    the tile's actions take S13 out of service with a reason and back."""
    student = bearer(live_server.base_url, "student1", "student")
    headers = bearer(live_server.base_url, "instructor", "instructor")
    stations = httpx.get(f"{live_server.base_url}/api/v1/stations", headers=headers).json()
    s13 = next(s["id"] for s in stations if s["name"] == "S13")
    log_in(page, "instructor", "instructor", then="/lab/wall")
    tile = wall_tile(page, "S13")
    expect(tile).to_have_attribute("data-status", "idle")
    created = httpx.post(
        f"{live_server.base_url}/api/v1/runs",
        json={**RUN, "station_id": s13, "label": "team check"},
        headers=student,
    )
    assert created.status_code == 201, created.text
    run_id = created.json()["id"]
    expect(tile.locator(".tile-run")).to_have_text(f"Team 1 · #{run_id} team check", timeout=60_000)
    expect(tile).to_have_attribute("data-status", "idle", timeout=60_000)
    try:
        tile.get_by_text("Actions").click()
        tile.get_by_role("button", name="Maintenance…").click()
        page.get_by_label("Reason (shown with the station)").fill("cable check")
        page.locator("#maintenance-submit").click()
        expect(tile).to_have_attribute("data-status", "maintenance")
        expect(tile.locator(".tile-run")).to_have_text("cable check")
        tile.get_by_role("button", name="Return to service").click()
        expect(tile).to_have_attribute("data-status", "idle")
    finally:
        httpx.post(f"{live_server.base_url}/api/v1/stations/{s13}/return", headers=headers)
