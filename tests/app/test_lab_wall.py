"""The lab wall's stream ``/ws/lab`` through the real parts: agents, dispatcher, hub, a run."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Callable, Iterator
from typing import Any

import httpx
import numpy as np
import pytest
from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed

from app.core.db import make_engine, make_sessionmaker
from hardware.station.agent import StationConfig
from tests.support.api import bearer
from tests.support.factories import PULSE_RUN, Lab, make_lab
from tests.support.live import Agents, LiveServer, serve, settings_for
from tests.support.patience import patient

Message = dict[str, Any]


@pytest.fixture
def lab_server(db_url: str) -> Iterator[tuple[LiveServer, Lab]]:
    """A live server on a fresh database with a small lab (no agents yet)."""
    engine = make_engine(db_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db)
    engine.dispose()
    with serve(settings_for(db_url)) as server:
        yield server, lab


class Wall:
    """A ``/ws/lab`` client that keeps every samples message it reads."""

    def __init__(self, ws: ClientConnection) -> None:
        self.ws = ws
        self.samples: list[Message] = []
        self.snapshots: list[Message] = []

    async def next(self, timeout_s: float = 10.0) -> Message:
        """The next message (JSON text)."""
        message: Message = json.loads(await asyncio.wait_for(self.ws.recv(), timeout_s))
        (self.samples if message["type"] == "samples" else self.snapshots).append(message)
        return message

    async def until(self, wanted: Callable[[Message], bool], timeout_s: float = 20.0) -> Message:
        """Read until a message for which ``wanted`` is true; returns it."""
        async with asyncio.timeout(patient(timeout_s)):
            while True:
                message = await self.next(patient(timeout_s))
                if wanted(message):
                    return message


def tile(message: Message, name: str) -> Message:
    """The station called ``name`` in a stations snapshot ({} in a samples message)."""
    found: Message = next((s for s in message.get("stations", []) if s["name"] == name), {})
    return found


def points(samples: list[Message], run_id: int) -> np.ndarray:
    """Rows (t, y, r) of a run from samples messages, in order."""
    rows = [
        row
        for message in samples
        for run in message["runs"]
        if run["run_id"] == run_id
        for row in zip(run["t"], run["y"], run["r"], strict=True)
    ]
    return np.array(rows).reshape(-1, 3)


def test_the_wall_follows_a_station_and_its_run_live(lab_server: tuple[LiveServer, Lab]) -> None:
    """Offline, idle when the agent connects, busy with the run's team and 20 samples/s of run
    time equal to the stored run, a late wall gets the run so far, idle again, offline."""
    server, lab = lab_server
    staff = bearer(server.base_url, "instructor", "instructor")
    alice = bearer(server.base_url, "alice", "pw-alice")
    body = {**PULSE_RUN, "duration_s": 3.0, "station_id": lab.station_ids["S01"], "label": "p1"}
    agents: list[Agents] = []

    async def scenario() -> tuple[Wall, Wall, int, list[Message]]:
        async with connect(f"{server.ws_url}/ws/lab", additional_headers=staff) as ws:
            wall = Wall(ws)
            first = await wall.next()
            seen = [first]
            agents.append(
                await asyncio.to_thread(
                    Agents, server.ws_url, [StationConfig(token=lab.station_tokens["S01"])]
                )
            )
            seen.append(await wall.until(lambda m: tile(m, "S01").get("status") == "idle"))
            created = await asyncio.to_thread(
                httpx.post, f"{server.base_url}/api/v1/runs", json=body, headers=alice
            )
            run_id = int(created.json()["id"])
            seen.append(
                await wall.until(
                    lambda m: (tile(m, "S01").get("run") or {}).get("status") == "running"
                )
            )
            await wall.until(lambda m: len(points(wall.samples, run_id)) >= 20)
            async with connect(f"{server.ws_url}/ws/lab", additional_headers=staff) as late_ws:
                late = Wall(late_ws)
                await late.next()
                await late.next()
            seen.append(await wall.until(lambda m: tile(m, "S01").get("status") == "idle"))
            await asyncio.to_thread(agents.pop().stop)
            seen.append(await wall.until(lambda m: tile(m, "S01").get("status") == "offline"))
            return wall, late, run_id, seen

    try:
        wall, late, run_id, seen = asyncio.run(scenario())
    finally:
        for running in agents:
            running.stop()
    stored = httpx.get(
        f"{server.base_url}/api/v1/runs/{run_id}/data?format=json", headers=staff
    ).json()["data"]
    offline, online, busy, idle, gone = seen
    assert offline["type"] == "stations"
    assert [s["status"] for s in offline["stations"]] == ["offline", "offline"]
    assert offline["queue"] == {"total": 0, "any_station": 0}
    assert tile(online, "S02")["status"] == "offline"
    run = tile(busy, "S01")["run"]
    assert tile(busy, "S01")["status"] == "busy"
    assert (run["id"], run["label"], run["team"], run["duration_s"]) == (run_id, "p1", "A", 3.0)
    assert run["started_at"] is not None
    assert tile(idle, "S01")["run"] is None
    assert idle["progress"]["runs_completed"] == 1
    assert idle["progress"]["teams_started"] == 1
    assert tile(gone, "S01")["status"] == "offline"

    got = points(wall.samples, run_id)
    # 20 samples/s of run time from the start, in order, none skipped. The wall stops following
    # a run at the tick that sees it end, so the last tick's worth (more on a busy machine) may
    # be missing from the thumbnail; the stored run is whole.
    assert 20 <= got.shape[0] <= 60, f"{got.shape[0]} points for 3 s of run"
    np.testing.assert_allclose(got[:, 0], np.arange(got.shape[0]) * 0.05, atol=1e-6)
    assert got[0, 0] == 0.0
    index = np.rint(got[:, 0] / 0.01).astype(int)
    np.testing.assert_allclose(got[:, 0], np.asarray(stored["t_s"])[index], atol=1e-6)
    np.testing.assert_allclose(got[:, 1], np.asarray(stored["y_deg"])[index], atol=2e-3)
    np.testing.assert_allclose(got[:, 2], np.asarray(stored["r"])[index], atol=2e-3)
    assert got[:, 1].max() > 100  # the motor turned during the pulse
    history = points(late.samples, run_id)
    assert history.shape[0] >= 20 and history[0, 0] == 0.0
    np.testing.assert_array_equal(history, got[: history.shape[0]])


def test_students_and_strangers_are_refused(lab_server: tuple[LiveServer, Lab]) -> None:
    """A student's socket, and one without credentials, are closed with 1008 and get nothing."""
    server, _lab = lab_server
    alice = bearer(server.base_url, "alice", "pw-alice")

    async def attempt(headers: dict[str, str]) -> tuple[int | None, str]:
        async with connect(f"{server.ws_url}/ws/lab", additional_headers=headers) as ws:
            with pytest.raises(ConnectionClosed) as closed:
                await ws.recv()
        rcvd = closed.value.rcvd
        return (rcvd.code, rcvd.reason) if rcvd else (None, "")

    assert asyncio.run(attempt(alice)) == (1008, "the lab wall is for instructors")
    assert asyncio.run(attempt({})) == (1008, "log in first")
    assert httpx.get(f"{server.base_url}/api/v1/wall", headers=alice).status_code == 403
