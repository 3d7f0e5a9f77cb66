"""Instructor actions on live stations: maintenance and dispatch, identify, abort (real agents)."""

from __future__ import annotations

import asyncio
import json
import threading
import time
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
from websockets.asyncio.client import connect

from app.core.db import make_engine, make_sessionmaker
from app.services import services_of
from hardware.station.agent import StationConfig
from hardware.station.sim_device import SimDevice
from tests.support.api import bearer, read_run, wait_for_run
from tests.support.devices import WithoutIdentify
from tests.support.factories import PULSE_RUN, Lab, make_lab
from tests.support.live import Agents, LiveServer, serve, settings_for, wait_online
from tests.support.patience import patient

SHORT_RUN = {**PULSE_RUN, "duration_s": 1.0}


@pytest.fixture
def lab_server(db_url: str) -> Iterator[tuple[LiveServer, Lab]]:
    """A live server on a fresh database with a small lab (no agents yet)."""
    engine = make_engine(db_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db)
    engine.dispose()
    with serve(settings_for(db_url, identify_timeout_s=0.5)) as server:
        yield server, lab


class _Api:
    """The instructor's and a student's REST calls on one live server."""

    def __init__(self, server: LiveServer) -> None:
        self.base = server.base_url
        self.teacher = bearer(self.base, "instructor", "instructor")
        self.alice = bearer(self.base, "alice", "pw-alice")

    def act(self, station_id: int, action: str, **body: Any) -> httpx.Response:
        url = f"{self.base}/api/v1/stations/{station_id}/{action}"
        return httpx.post(url, json=body or None, headers=self.teacher, timeout=10)

    def station(self, station_id: int) -> dict[str, Any]:
        url = f"{self.base}/api/v1/stations/{station_id}"
        station: dict[str, Any] = httpx.get(url, headers=self.teacher).json()
        return station

    def submit(self, body: dict[str, Any]) -> int:
        created = httpx.post(f"{self.base}/api/v1/runs", json=body, headers=self.alice)
        assert created.status_code == 201, created.text
        run_id: int = created.json()["id"]
        return run_id

    def wait(self, run_id: int, wanted: set[str], timeout_s: float = 20) -> dict[str, Any]:
        return wait_for_run(self.base, self.alice, run_id, wanted, timeout_s)


def _wait_welcomed(server: LiveServer, station_id: int, timeout_s: float = 20.0) -> None:
    """Block until the station's agent has been welcomed (it may be sent messages now)."""
    deadline = time.monotonic() + patient(timeout_s)
    while (conn := services_of(server.app).agents.get(station_id)) is None or not conn.ready:
        assert time.monotonic() < deadline, f"station {station_id} was never welcomed"
        time.sleep(0.02)


def _station(lab: Lab, name: str, **overrides: Any) -> StationConfig:
    return StationConfig(token=lab.station_tokens[name], name=name, **overrides)


def test_runs_for_any_station_skip_one_in_maintenance(lab_server: tuple[LiveServer, Lab]) -> None:
    """With S01 out of service every run for "any station" goes to S02."""
    server, lab = lab_server
    api = _Api(server)
    s01, s02 = lab.station_ids["S01"], lab.station_ids["S02"]
    assert api.act(s01, "maintenance", reason="motor swapped").status_code == 200
    agents = Agents(server.ws_url, [_station(lab, n, realtime=False) for n in ("S01", "S02")])
    try:
        wait_online(server, 2)
        run_ids = [api.submit(SHORT_RUN) for _ in range(4)]
        runs = [api.wait(run_id, {"completed", "failed"}) for run_id in run_ids]
    finally:
        agents.stop()
    assert [(r["status"], r["station_id"]) for r in runs] == [("completed", s02)] * 4


def test_maintenance_lets_the_run_finish_and_holds_the_queue_until_return(
    lab_server: tuple[LiveServer, Lab],
) -> None:
    """The only station goes into maintenance mid-run: that run completes; runs queued for S01
    by name before, and for "any station" after, wait and run once S01 is returned."""
    server, lab = lab_server
    api = _Api(server)
    s01 = lab.station_ids["S01"]
    by_name = {**SHORT_RUN, "station_id": s01}
    agents = Agents(server.ws_url, [_station(lab, "S01")])
    try:
        wait_online(server, 1)
        first = api.submit({**SHORT_RUN, "duration_s": 4.0})  # still running when it is taken
        api.wait(first, {"running"}, 10)
        waiting = [api.submit(by_name)]
        taken = api.act(s01, "maintenance", reason="checking the gearbox").json()
        assert (taken["status"], taken["current_run_id"]) == ("maintenance", first)
        waiting.append(api.submit(SHORT_RUN))
        assert api.wait(first, {"completed", "failed", "cancelled"})["status"] == "completed"
        time.sleep(1.0)  # five dispatcher passes
        assert [read_run(api.base, api.alice, r)["status"] for r in waiting] == ["queued"] * 2
        station = api.station(s01)
        assert (station["status"], station["current_run_id"]) == ("maintenance", None)
        assert api.act(s01, "return").json()["status"] == "idle"
        done = [api.wait(r, {"completed", "failed"}) for r in waiting]
    finally:
        agents.stop()
    assert [(r["status"], r["station_id"]) for r in done] == [("completed", s01)] * 2


def test_identify_reaches_a_simulated_station(lab_server: tuple[LiveServer, Lab]) -> None:
    """The agent asks its SimDevice (which records it) and the reply comes back over REST."""
    server, lab = lab_server
    api = _Api(server)
    device = SimDevice(name="S01")
    agents = Agents(server.ws_url, [_station(lab, "S01", device_factory=lambda: device)])
    try:
        _wait_welcomed(server, lab.station_ids["S01"])
        reply = api.act(lab.station_ids["S01"], "identify")
        offline = api.act(lab.station_ids["S02"], "identify")
    finally:
        agents.stop()
    assert reply.status_code == 200, reply.text
    assert reply.json() == {
        "ok": True,
        "detail": "simulated station: nothing to hear (identify request recorded)",
    }
    assert device.identify_requests == 1
    assert offline.status_code == 409


def test_identify_on_a_device_that_cannot(lab_server: tuple[LiveServer, Lab]) -> None:
    """A device without identify: the reply is ok false with the reason, not an error."""
    server, lab = lab_server
    api = _Api(server)
    agents = Agents(server.ws_url, [_station(lab, "S01", device_factory=WithoutIdentify)])
    try:
        _wait_welcomed(server, lab.station_ids["S01"])
        reply = api.act(lab.station_ids["S01"], "identify")
    finally:
        agents.stop()
    assert reply.status_code == 200, reply.text
    assert reply.json() == {"ok": False, "detail": "this station's device cannot identify itself"}


async def _older_agent(
    server: LiveServer, token: str, seen: list[str], done: asyncio.Event
) -> None:
    """A protocol-1 agent from before station.identify: it reads every message, answers none."""
    headers = {"Authorization": f"Bearer {token}"}
    async with connect(f"{server.ws_url}/ws/agent", additional_headers=headers) as ws:
        hello = {"type": "hello", "protocol": 1, "device": {"kind": "sim"}, "pending_results": []}
        await ws.send(json.dumps(hello))
        while not done.is_set():
            try:
                seen.append(json.loads(await asyncio.wait_for(ws.recv(), 0.1))["type"])
            except TimeoutError:
                await ws.send(json.dumps({"type": "heartbeat", "run_id": None}))


def test_identify_tolerates_an_agent_that_does_not_answer(
    lab_server: tuple[LiveServer, Lab],
) -> None:
    """An older agent ignores station.identify: 504 with ok false after identify_timeout_s, and
    the station stays connected and idle."""
    server, lab = lab_server
    api = _Api(server)
    seen: list[str] = []
    done = asyncio.Event()
    loop = asyncio.new_event_loop()
    agent = threading.Thread(
        target=loop.run_until_complete,
        args=(_older_agent(server, lab.station_tokens["S01"], seen, done),),
    )
    agent.start()
    try:
        _wait_welcomed(server, lab.station_ids["S01"])
        started = time.monotonic()
        reply = api.act(lab.station_ids["S01"], "identify")
        elapsed_s = time.monotonic() - started
        station = api.station(lab.station_ids["S01"])
    finally:
        loop.call_soon_threadsafe(done.set)
        agent.join(timeout=10)
        loop.close()
    assert reply.status_code == 504
    assert reply.json() == {"ok": False, "detail": "no reply from the agent within 0.5 s"}
    assert 0.5 <= elapsed_s < 3.0
    assert seen[:2] == ["welcome", "station.identify"]
    assert station["status"] == "idle"


def test_abort_cancels_the_running_run_and_keeps_its_data(
    lab_server: tuple[LiveServer, Lab],
) -> None:
    """Abort mid-run: the run ends cancelled with the samples so far, the motor at power 0, the
    station idle again; a second abort finds no run."""
    server, lab = lab_server
    api = _Api(server)
    s01 = lab.station_ids["S01"]
    device = SimDevice(name="S01")
    agents = Agents(server.ws_url, [_station(lab, "S01", device_factory=lambda: device)])
    try:
        wait_online(server, 1)
        run_id = api.submit({**PULSE_RUN, "duration_s": 5.0})
        api.wait(run_id, {"running"}, 10)
        time.sleep(1.0)
        aborted = api.act(s01, "abort")
        run = api.wait(run_id, {"cancelled", "completed", "failed", "interrupted"})
        again = api.act(s01, "abort")
        station = api.station(s01)
        url = f"{api.base}/api/v1/runs/{run_id}/data?format=json"
        data = httpx.get(url, headers=api.alice).json()
    finally:
        agents.stop()
    assert aborted.status_code == 200, aborted.text
    assert aborted.json() == {"run_id": run_id, "status": "running"}
    assert (run["status"], run["status_reason"]) == ("cancelled", "cancelled")
    assert data["complete"] is True
    assert 50 < data["n_samples"] < 400
    assert data["data"]["u"][-1] == 20.0  # the pulse was on when the run was stopped
    assert device.plant.power == 0
    assert (station["status"], station["current_run_id"]) == ("idle", None)
    assert again.status_code == 409
