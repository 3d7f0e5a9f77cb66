"""The queue with real agents: sessions first, live position messages, the time limit, restarts."""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Any

import httpx
import pytest
from sqlalchemy import select
from websockets.asyncio.client import connect

from app.core.db import make_engine, make_sessionmaker
from app.courses import service as courses
from app.courses.models import Course, Team
from hardware.station.agent import StationConfig
from tests.support.api import bearer, read_run, wait_for_run
from tests.support.factories import PULSE_RUN, Lab, make_lab
from tests.support.live import Agents, LiveServer, serve, settings_for, wait_online

SHORT_RUN = {**PULSE_RUN, "duration_s": 1.0}


@dataclass(frozen=True)
class GroupLab:
    """A fresh database with the small lab, its teams A and B forming group G."""

    db_url: str
    lab: Lab
    course_id: int
    group_id: int
    team_ids: dict[str, int]


@pytest.fixture
def group_lab(db_url: str) -> GroupLab:
    """The small lab with group G (teams A and B)."""
    engine = make_engine(db_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db)
        course = db.scalars(select(Course)).one()
        group = courses.create_group(db, course=course, name="G")
        teams = list(db.scalars(select(Team)))
        for team in teams:
            team.group_id = group.id
        db.commit()
        found = GroupLab(db_url, lab, course.id, group.id, {t.name: t.id for t in teams})
    engine.dispose()
    return found


def _submit(base_url: str, headers: dict[str, str], body: dict[str, Any] = SHORT_RUN) -> int:
    reply = httpx.post(f"{base_url}/api/v1/runs", json=body, headers=headers)
    assert reply.status_code == 201, reply.text
    return int(reply.json()["id"])


def _session_now(server: LiveServer, where: GroupLab, *, team: str, station: str) -> None:
    """Through the API: a session of group G on now, with ``team`` at ``station``."""
    staff = bearer(server.base_url, "instructor", "instructor")
    now = datetime.now(UTC)
    body = {
        "course_id": where.course_id,
        "group_id": where.group_id,
        "lab": 2,
        "starts_at": (now - timedelta(minutes=5)).isoformat(),
        "ends_at": (now + timedelta(hours=1)).isoformat(),
    }
    session = httpx.post(f"{server.base_url}/api/v1/sessions", json=body, headers=staff)
    assert session.status_code == 201, session.text
    row = {"team_id": where.team_ids[team], "station_id": where.lab.station_ids[station]}
    url = f"{server.base_url}/api/v1/sessions/{session.json()['id']}/assignments"
    assert httpx.put(url, json=[row], headers=staff).status_code == 200


def test_a_session_team_is_served_on_its_station_before_round_robin(group_lab: GroupLab) -> None:
    """Team B was served last, so round robin would serve A first; B's session station serves B."""
    where = group_lab
    station = [StationConfig(token=where.lab.station_tokens["S01"], name="S01", realtime=False)]
    with serve(settings_for(where.db_url)) as server:
        base = server.base_url
        alice, carol = bearer(base, "alice", "pw-alice"), bearer(base, "carol", "pw-carol")
        agents = Agents(server.ws_url, station)
        wait_online(server, 1)
        wait_for_run(base, carol, _submit(base, carol), {"completed"}, 20)
        agents.stop()
        theirs = [_submit(base, alice), _submit(base, alice)]
        hers = _submit(base, carol)
        assert read_run(base, carol, hers)["queue_position"] == 2, "round robin: after A's first"
        _session_now(server, where, team="B", station="S01")
        assert read_run(base, carol, hers)["queue_position"] == 1, "the session's team first"
        agents = Agents(server.ws_url, station)
        try:
            wait_online(server, 1)
            runs = [wait_for_run(base, alice, i, {"completed"}, 20) for i in theirs]
            mine = wait_for_run(base, carol, hers, {"completed"}, 20)
        finally:
            agents.stop()
    assert mine["station_id"] == where.lab.station_ids["S01"]
    assert mine["started_at"] < min(r["started_at"] for r in runs)


async def _messages_until_started(
    server: LiveServer,
    headers: dict[str, str],
    run_id: int,
    on_first_queue: Callable[[], object] | None = None,
) -> list[Any]:
    """The viewer's text messages until the run starts; ``on_first_queue`` runs (in a thread)
    once the first queue position has arrived."""
    received: list[Any] = []
    url = f"{server.ws_url}/ws/runs/{run_id}"
    async with connect(url, additional_headers=headers, compression=None) as ws:
        async for message in ws:
            if isinstance(message, str):
                received.append(json.loads(message))
                if received[-1]["type"] == "queue" and on_first_queue is not None:
                    await asyncio.to_thread(on_first_queue)
                    on_first_queue = None
                if received[-1].get("status") in ("running", "completed"):
                    break
    return received


def test_a_queued_runs_viewer_hears_its_position_and_eta_change(group_lab: GroupLab) -> None:
    """Carol's run waits behind the instructor's and Alice's: her socket says position 3, 2, 1,
    each with a start estimate, then that it is assigned."""
    where = group_lab
    station = [StationConfig(token=where.lab.station_tokens["S01"], name="S01")]
    with serve(settings_for(where.db_url)) as server:
        base = server.base_url
        staff, alice = bearer(base, "instructor", "instructor"), bearer(base, "alice", "pw-alice")
        carol = bearer(base, "carol", "pw-carol")
        agents = Agents(server.ws_url, station)
        try:
            wait_online(server, 1)
            # The first run lasts until Carol has heard her first position, however slow the
            # machine: then the instructor cancels it and the queue moves on.
            first = _submit(base, staff, {**PULSE_RUN, "duration_s": 60.0})
            wait_for_run(base, staff, first, {"running"}, 10)
            _submit(base, staff)
            _submit(base, alice)
            hers = _submit(base, carol)

            def cancel_first() -> None:
                reply = httpx.post(f"{base}/api/v1/runs/{first}/cancel", headers=staff)
                assert reply.status_code == 200, reply.text

            received = asyncio.run(_messages_until_started(server, carol, hers, cancel_first))
        finally:
            agents.stop()
    queue = [m for m in received if m["type"] == "queue"]
    positions = [
        m["position"]
        for i, m in enumerate(queue)
        if i == 0 or queue[i - 1]["position"] != m["position"]
    ]
    assert positions == [3, 2, 1]
    assert all(datetime.fromisoformat(m["eta"]) > datetime(2026, 1, 1, tzinfo=UTC) for m in queue)
    kinds = [m["type"] if m["type"] != "status" else m["status"] for m in received]
    assert kinds.index("assigned") > kinds.index("queue")


async def _stuck_agent(server: LiveServer, token: str, *, give_up_s: float) -> list[str]:
    """An agent that starts its run and keeps heartbeating but never finishes it; the message
    types it hears after the start."""
    headers = {"Authorization": f"Bearer {token}"}
    heard: list[str] = []
    async with connect(f"{server.ws_url}/ws/agent", additional_headers=headers) as ws:
        hello = {"type": "hello", "protocol": 1, "device": {"kind": "sim"}, "pending_results": []}
        await ws.send(json.dumps(hello))
        while (message := json.loads(await ws.recv()))["type"] != "run.assign":
            pass
        run_id = message["run_id"]
        await ws.send(json.dumps({"type": "run.started", "run_id": run_id}))
        deadline = asyncio.get_running_loop().time() + give_up_s
        while "run.cancel" not in heard and asyncio.get_running_loop().time() < deadline:
            await ws.send(json.dumps({"type": "heartbeat", "run_id": run_id, "battery_mv": None}))
            with contextlib.suppress(TimeoutError):
                heard.append(json.loads(await asyncio.wait_for(ws.recv(), 0.3))["type"])
    return heard


def test_a_run_past_its_time_limit_is_interrupted_and_its_station_told_to_stop(
    group_lab: GroupLab,
) -> None:
    """A station that never ends a 1 s run: past duration + run_grace_s the run is interrupted
    and the agent gets run.cancel (the motor stops)."""
    where = group_lab
    settings = settings_for(where.db_url, run_grace_s=0.5)
    with serve(settings) as server:
        alice = bearer(server.base_url, "alice", "pw-alice")
        run_id = _submit(server.base_url, alice)
        token = where.lab.station_tokens["S01"]
        heard = asyncio.run(_stuck_agent(server, token, give_up_s=10))
        run = wait_for_run(server.base_url, alice, run_id, {"interrupted"}, 5)
    assert "run.cancel" in heard
    assert run["status_reason"] == "no result from the station in time"


def test_queued_runs_survive_a_server_restart(group_lab: GroupLab) -> None:
    """Runs queued with no station online wait through a restart and all complete afterwards."""
    where = group_lab
    with serve(settings_for(where.db_url)) as server:
        alice, carol = (
            bearer(server.base_url, "alice", "pw-alice"),
            bearer(server.base_url, "carol", "pw-carol"),
        )
        ids = [_submit(server.base_url, h) for h in (alice, carol, alice, carol, alice)]
        assert {read_run(server.base_url, alice, i)["status"] for i in ids[::2]} == {"queued"}
    stations = [
        StationConfig(token=t, name=n, realtime=False) for n, t in where.lab.station_tokens.items()
    ]
    with serve(settings_for(where.db_url)) as server:
        agents = Agents(server.ws_url, stations)
        try:
            runs = [
                wait_for_run(
                    server.base_url, alice if i % 2 == 0 else carol, run_id, {"completed"}, 30
                )
                for i, run_id in enumerate(ids)
            ]
        finally:
            agents.stop()
    assert [r["n_samples"] for r in runs] == [100] * 5
