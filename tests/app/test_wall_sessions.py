"""The wall's header during lab sessions: per session on now its teams and stations, who has
run something and handed in the worksheet, and its stations' queue (``GET /api/v1/wall`` and
the ``/ws/lab`` snapshot)."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Iterator
from datetime import timedelta
from typing import Any

import httpx
import numpy as np
import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from websockets.asyncio.client import connect

from app.core.db import make_engine, make_sessionmaker, utcnow
from app.runs.models import Run
from app.services import services_of
from hardware.station.agent import StationConfig
from tests.app.labs.api import complete_run
from tests.conftest import api_token
from tests.support.api import bearer
from tests.support.factories import PULSE_RUN, Lab, make_lab
from tests.support.live import Agents, LiveServer, serve, settings_for
from tests.support.sessions import plan

Message = dict[str, Any]


def submit_lab1(post: Any, headers: dict[str, str]) -> None:
    """Open and hand in the team's (empty) lab-1 worksheet with ``post(url, json=…)``."""
    opened = post("/api/v1/worksheets", json={"lab": 1}, headers=headers)
    assert opened.status_code in (200, 201), opened.text
    done = post(f"/api/v1/worksheets/{opened.json()['id']}/submit", json={}, headers=headers)
    assert done.status_code == 200, done.text


def test_the_snapshot_reports_the_session_on_now(
    app: FastAPI, client: TestClient, lab: Lab
) -> None:
    """Team A queues a run (queued 1), runs it and hands in: ran 1/2, handed in 1/2. Team B's
    run started before the session does not count; tomorrow's session is not shown."""
    with services_of(app).sessions() as db:
        session_id = plan(db, lab, starts_h=-0.5)
    staff = api_token(client, "instructor", "instructor")
    alice, carol = api_token(client, "alice", "pw-alice"), api_token(client, "carol", "pw-carol")
    columns = np.vstack([np.arange(50) * 0.01, np.zeros(50), np.zeros(50), np.zeros(50)])

    early = client.post("/api/v1/runs", json=PULSE_RUN, headers=carol).json()["id"]
    complete_run(app, run_id=early, station_id=lab.station_ids["S02"], columns=columns)
    with services_of(app).sessions() as db:
        run = db.get(Run, early)
        assert run is not None and run.started_at is not None
        run.started_at = utcnow() - timedelta(hours=1)
        db.commit()
    run_id = client.post("/api/v1/runs", json=PULSE_RUN, headers=alice).json()["id"]

    before = client.get("/api/v1/wall", headers=staff).json()["progress"]["sessions"]
    assert [s["id"] for s in before] == [session_id]
    [s] = before
    assert (s["course"], s["group"], s["lab"], s["title"]) == ("T", "G", 1, "Lab 1, group G")
    assert 89 <= s["minutes_left"] <= 90
    teams = [(t["name"], t["station"], t["ran"], t["submitted"]) for t in s["teams"]]
    assert teams == [("A", "S01", False, False), ("B", "S02", False, False)]
    assert (s["teams_ran"], s["teams_submitted"], s["queued"]) == (0, 0, 1)

    complete_run(app, run_id=run_id, station_id=lab.station_ids["S01"], columns=columns)
    submit_lab1(client.post, alice)
    after = client.get("/api/v1/wall", headers=staff).json()["progress"]
    [s] = after["sessions"]
    progress = [(t["name"], t["ran"], t["submitted"]) for t in s["teams"]]
    assert progress == [("A", True, True), ("B", False, False)]
    assert (s["teams_ran"], s["teams_submitted"], s["queued"]) == (1, 1, 0)
    assert after["runs_completed"] == 2  # today's totals are still there


def test_no_session_on_keeps_todays_totals(app: FastAPI, client: TestClient, lab: Lab) -> None:
    """A session tomorrow: no session in the snapshot, the day's totals as before."""
    with services_of(app).sessions() as db:
        plan(db, lab, starts_h=20)
    staff = api_token(client, "instructor", "instructor")
    progress = client.get("/api/v1/wall", headers=staff).json()["progress"]
    assert progress["sessions"] == [] and progress["title"] == "Today"


@pytest.fixture
def planned_server(db_url: str) -> Iterator[tuple[LiveServer, Lab, int]]:
    """A live server on a fresh database with a small lab and a session on now."""
    engine = make_engine(db_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db)
        session_id = plan(db, lab, starts_h=-0.25)
    engine.dispose()
    with serve(settings_for(db_url)) as server:
        yield server, lab, session_id


def test_the_live_wall_counts_a_run_and_a_worksheet(
    planned_server: tuple[LiveServer, Lab, int],
) -> None:
    """On ``/ws/lab``: the session with nobody started, then team A ran (its station's agent
    ran the run) and handed in."""
    server, lab, session_id = planned_server
    staff = bearer(server.base_url, "instructor", "instructor")
    alice = bearer(server.base_url, "alice", "pw-alice")
    body = {**PULSE_RUN, "duration_s": 1.0, "label": "in session"}
    agents: list[Agents] = []

    def session_of(message: Message) -> Message:
        found: list[Message] = message.get("progress", {}).get("sessions", [])
        return found[0] if found else {}

    async def scenario() -> tuple[Message, Message]:
        async with connect(f"{server.ws_url}/ws/lab", additional_headers=staff) as ws:

            async def until(wanted: Any) -> Message:
                async with asyncio.timeout(20):
                    while True:
                        message: Message = json.loads(await ws.recv())
                        if message["type"] == "stations" and wanted(message):
                            return message

            first = await until(lambda m: True)
            agents.append(
                await asyncio.to_thread(
                    Agents, server.ws_url, [StationConfig(token=lab.station_tokens["S01"])]
                )
            )
            created = await asyncio.to_thread(
                httpx.post, f"{server.base_url}/api/v1/runs", json=body, headers=alice
            )
            assert created.status_code == 201, created.text
            await until(lambda m: session_of(m).get("teams_ran") == 1)
            with httpx.Client(base_url=server.base_url) as http:
                await asyncio.to_thread(submit_lab1, http.post, alice)
            last = await until(lambda m: session_of(m).get("teams_submitted") == 1)
            return first, last

    try:
        first, last = asyncio.run(scenario())
    finally:
        for running in agents:
            running.stop()
    start = session_of(first)
    assert start["id"] == session_id and (start["teams_ran"], start["teams_submitted"]) == (0, 0)
    assert [(t["name"], t["station"]) for t in start["teams"]] == [("A", "S01"), ("B", "S02")]
    end = session_of(last)
    assert (end["teams_ran"], end["teams_submitted"]) == (1, 1)
    assert [(t["name"], t["ran"], t["submitted"]) for t in end["teams"]] == [
        ("A", True, True),
        ("B", False, False),
    ]
