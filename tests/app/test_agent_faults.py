"""Faults as a lab sees them: a killed agent process, a server restart and a dropped link
mid-run, an agent sending what it was not given. Each asserts what users then see."""

from __future__ import annotations

import asyncio
import json
import logging
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from websockets.asyncio.client import connect

from app.services import services_of
from hardware.sim.loop import simulate
from hardware.sim.plant import NxtPlant
from hardware.station.agent import StationConfig
from hardware.station.frames import encode_frame
from tests.hardware.link_proxy import LinkProxy
from tests.support.api import bearer, read_run, wait_for_run
from tests.support.factories import PULSE_RUN, Lab, station_spec
from tests.support.live import Agents, LiveServer, free_port, serve, settings_for, wait_online
from tests.support.patience import patient

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def agent_process(tmp_path: Path) -> Iterator[Any]:
    """Starts ``nxtlab agent`` subprocesses (a nominal simulated station each); kills leftovers."""
    started: list[subprocess.Popen[bytes]] = []

    def start(server: LiveServer, token: str) -> subprocess.Popen[bytes]:
        log = (tmp_path / f"agent-{len(started)}.log").open("wb")
        command = [sys.executable, "-m", "app.cli", "agent", "--server", server.ws_url]
        process = subprocess.Popen(
            [*command, "--token", token, "--name", "S01"],
            cwd=ROOT,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
            stdout=log,
            stderr=subprocess.STDOUT,
        )
        log.close()
        started.append(process)
        return process

    yield start
    for process in started:
        if process.poll() is None:
            process.kill()
        process.wait(timeout=10)


def station_status(server: LiveServer, headers: dict[str, str], name: str) -> str:
    """The station's status as ``GET /api/v1/stations`` reports it."""
    stations = httpx.get(f"{server.base_url}/api/v1/stations", headers=headers).json()
    status: str = next(s["status"] for s in stations if s["name"] == name)
    return status


def wait_status(
    server: LiveServer, headers: dict[str, str], name: str, wanted: str, timeout_s: float = 20
) -> None:
    """Poll until the station has status ``wanted``; fails the test after ``timeout_s``."""
    deadline = time.monotonic() + patient(timeout_s)
    while (status := station_status(server, headers, name)) != wanted:
        assert time.monotonic() < deadline, f"{name} is {status}, never {wanted}"
        time.sleep(0.05)


def wait_live_samples(
    server: LiveServer, run_id: int, n_frames: int, timeout_s: float = 10
) -> None:
    """Until the server has relayed ``n_frames`` live frames of the run."""
    deadline = time.monotonic() + patient(timeout_s)
    while len(services_of(server.app).hub.live_frames(run_id)) < n_frames:
        assert time.monotonic() < deadline, f"fewer than {n_frames} live frames of run {run_id}"
        time.sleep(0.02)


def stored(server: LiveServer, headers: dict[str, str], run_id: int) -> dict[str, Any]:
    """The run's stored data (JSON export)."""
    reply = httpx.get(f"{server.base_url}/api/v1/runs/{run_id}/data?format=json", headers=headers)
    assert reply.status_code == 200, reply.text
    data: dict[str, Any] = reply.json()
    return data


def submit(server: LiveServer, headers: dict[str, str], body: dict[str, Any]) -> int:
    """``POST /api/v1/runs``; the new run's id."""
    reply = httpx.post(f"{server.base_url}/api/v1/runs", json=body, headers=headers)
    assert reply.status_code == 201, reply.text
    return int(reply.json()["id"])


def assert_is_the_simulated_run(data: dict[str, Any], body: dict[str, Any]) -> None:
    """The stored log is the whole run of the nominal simulated motor, sample for sample."""
    expected = simulate(station_spec(body), NxtPlant()).columns
    assert data["complete"] is True
    assert data["n_samples"] == expected.shape[1]
    got = np.array([data["data"][c] for c in ("t_s", "r", "y_deg", "u")])
    np.testing.assert_array_equal(got, expected)


def test_a_killed_agent_process_interrupts_its_run_and_a_restart_brings_the_station_back(
    lab_db: tuple[str, Lab], agent_process: Any
) -> None:
    """SIGKILL mid-run: the run is interrupted with the samples received and the reason, the
    station offline; the restarted agent makes it idle again and a new run completes."""
    db_url, lab = lab_db
    body = {**PULSE_RUN, "duration_s": 5.0}
    with serve(settings_for(db_url)) as server:
        staff = bearer(server.base_url, "instructor", "instructor")
        agent = agent_process(server, lab.station_tokens["S01"])
        wait_online(server, 1)
        run_id = submit(server, staff, body)
        wait_for_run(server.base_url, staff, run_id, {"running"}, 10)
        wait_live_samples(server, run_id, 30)
        agent.send_signal(signal.SIGKILL)
        agent.wait(timeout=10)
        run = wait_for_run(server.base_url, staff, run_id, {"interrupted"}, 15)
        partial = stored(server, staff, run_id)
        offline = station_status(server, staff, "S01")

        agent_process(server, lab.station_tokens["S01"])
        wait_status(server, staff, "S01", "idle")
        again = {**PULSE_RUN, "duration_s": 1.0}
        second = submit(server, staff, again)
        done = wait_for_run(server.base_url, staff, second, {"completed"}, 20)
        second_data = stored(server, staff, second)
    assert run["status_reason"] == "station disconnected during the run"
    assert partial["complete"] is False
    n = partial["n_samples"]
    assert 30 <= n < 500
    expected = simulate(station_spec(body), NxtPlant()).columns
    np.testing.assert_allclose(partial["data"]["y_deg"], expected[2, :n], rtol=1e-6)
    assert offline == "offline"
    assert done["station_id"] == lab.station_ids["S01"]
    assert_is_the_simulated_run(second_data, again)


def test_the_server_restarts_mid_run_and_the_agent_delivers_the_run_once(
    lab_db: tuple[str, Lab],
) -> None:
    """The agent goes on through a server restart, reconnects while still running (the run is
    running again), delivers the whole log; a second delivery is acknowledged, stored once."""
    db_url, lab = lab_db
    port = free_port()
    # Long enough to outlast a server restart on a loaded machine (the run must still be going).
    body = {**PULSE_RUN, "duration_s": 10.0}
    station = StationConfig(token=lab.station_tokens["S01"], name="S01", backoff_max_s=0.3)
    with serve(settings_for(db_url), port=port) as server:
        agents: Agents | None = Agents(server.ws_url, [station])
        wait_online(server, 1)
        staff = bearer(server.base_url, "instructor", "instructor")
        run_id = submit(server, staff, body)
        wait_for_run(server.base_url, staff, run_id, {"running"}, 10)
        wait_live_samples(server, run_id, 20)
    try:
        with serve(settings_for(db_url), port=port) as server:
            wait_online(server, 1)
            resumed = wait_for_run(server.base_url, staff, run_id, {"running"}, 5)
            wait_status(server, staff, "S01", "busy", timeout_s=5)
            wait_live_samples(server, run_id, 20)  # streaming live to the new server
            wait_for_run(server.base_url, staff, run_id, {"completed"}, 15)
            first = stored(server, staff, run_id)
            running, agents = agents, None
            if running is not None:
                running.stop()
            ack = asyncio.run(_deliver_again(server, lab.station_tokens["S01"], run_id))
            second = stored(server, staff, run_id)
            final = read_run(server.base_url, staff, run_id)
    finally:
        if agents is not None:
            agents.stop()
    assert resumed["status_reason"] is None
    assert_is_the_simulated_run(first, body)
    assert ack == {"type": "run.ack", "run_id": run_id}
    assert second == first
    assert (final["status"], final["n_samples"]) == ("completed", 1000)


async def _deliver_again(server: LiveServer, token: str, run_id: int) -> dict[str, Any]:
    """Connect as the station and deliver a different result for the run; the reply."""
    auth = {"Authorization": f"Bearer {token}"}
    async with connect(f"{server.ws_url}/ws/agent", additional_headers=auth) as ws:
        await ws.send(json.dumps({"type": "hello", "protocol": 1, "pending_results": [run_id]}))
        assert json.loads(await ws.recv())["type"] == "welcome"
        result = {"type": "run.result", "run_id": run_id, "outcome": "completed"}
        await ws.send(json.dumps({**result, "reason": None, "n_samples": 3}))
        await ws.send(
            encode_frame(run_id=run_id, seq=0, first_index=0, columns=np.zeros((4, 3)), is_log=True)
        )
        while (reply := json.loads(await ws.recv()))["type"] == "heartbeat":
            pass
        return dict(reply)


def test_a_link_dropped_for_seconds_mid_run_still_delivers_the_whole_run(
    lab_db: tuple[str, Lab],
) -> None:
    """A relay between agent and server cuts the link for 2 s mid-run: the station is offline
    and the run interrupted meanwhile; the agent comes back still running it (running again),
    and the run completes with its whole log."""
    db_url, lab = lab_db
    body = {**PULSE_RUN, "duration_s": 5.0}
    with (
        serve(settings_for(db_url)) as server,
        LinkProxy(f"tcp://127.0.0.1:{server.port}") as relay,
    ):
        port = relay.url.rsplit(":", 1)[1]
        station = StationConfig(token=lab.station_tokens["S01"], name="S01", backoff_max_s=0.3)
        agents = Agents(f"ws://127.0.0.1:{port}", [station])
        try:
            wait_online(server, 1)
            staff = bearer(server.base_url, "instructor", "instructor")
            run_id = submit(server, staff, body)
            wait_for_run(server.base_url, staff, run_id, {"running"}, 10)
            wait_live_samples(server, run_id, 30)
            relay.cut(2.0)
            wait_status(server, staff, "S01", "offline", timeout_s=5)
            cut = wait_for_run(server.base_url, staff, run_id, {"interrupted"}, 5)
            wait_for_run(server.base_url, staff, run_id, {"running"}, 10)  # back, still running
            wait_for_run(server.base_url, staff, run_id, {"completed"}, 20)
            data = stored(server, staff, run_id)
            after = station_status(server, staff, "S01")
        finally:
            agents.stop()
    assert relay.cuts == 1
    assert cut["status_reason"] == "station disconnected during the run"
    assert_is_the_simulated_run(data, body)
    assert after == "idle"


def test_frames_and_a_result_for_a_run_not_given_are_refused_and_logged(
    lab_db: tuple[str, Lab], caplog: pytest.LogCaptureFixture
) -> None:
    """S01, given run A, sends frames and a result for run B (S02's): both are logged and
    refused, B stays queued with nothing stored, and A's stream carries none of B's samples."""
    db_url, lab = lab_db
    with serve(settings_for(db_url)) as server:
        staff = bearer(server.base_url, "instructor", "instructor")
        run_a = submit(server, staff, {**PULSE_RUN, "station_id": lab.station_ids["S01"]})
        run_b = submit(server, staff, {**PULSE_RUN, "station_id": lab.station_ids["S02"]})
        with caplog.at_level(logging.WARNING, logger="app.realtime.agent_session"):
            reply = asyncio.run(_stray_agent(server, lab.station_tokens["S01"], run_a, run_b))
            time.sleep(0.3)  # let the server log what it refused
        b = read_run(server.base_url, staff, run_b)
        b_data = httpx.get(f"{server.base_url}/api/v1/runs/{run_b}/data", headers=staff)
        a = wait_for_run(server.base_url, staff, run_a, {"interrupted"}, 10)
        assert a["status_reason"] == "station disconnected during the run"
        a_data = stored(server, staff, run_a)
    assert reply["code"] == "result_refused"
    assert (b["status"], b["n_samples"]) == ("queued", 0)
    assert b_data.status_code == 409
    assert a_data["n_samples"] == 1 and a_data["data"]["y_deg"] == [5.0]
    logged = [r.getMessage() for r in caplog.records]
    assert any(f"frames for run {run_b} it does not hold" in m for m in logged), logged
    assert any(f"result for run {run_b} not accepted" in m for m in logged), logged


async def _stray_agent(server: LiveServer, token: str, run_a: int, run_b: int) -> dict[str, Any]:
    """Start run A, send one frame of A, then a frame and a result for run B; the reply."""
    auth = {"Authorization": f"Bearer {token}"}
    async with connect(f"{server.ws_url}/ws/agent", additional_headers=auth) as ws:
        await ws.send(json.dumps({"type": "hello", "protocol": 1, "pending_results": []}))
        assert json.loads(await ws.recv())["type"] == "welcome"
        assert json.loads(await ws.recv())["run_id"] == run_a
        await ws.send(json.dumps({"type": "run.started", "run_id": run_a}))
        columns = [[0.0], [20.0], [5.0], [20.0]]
        await ws.send(encode_frame(run_id=run_a, seq=0, first_index=0, columns=columns))
        await ws.send(encode_frame(run_id=run_b, seq=0, first_index=0, columns=columns))
        result = {"type": "run.result", "run_id": run_b, "outcome": "completed", "reason": None}
        await ws.send(json.dumps({**result, "n_samples": 1}))
        await ws.send(
            encode_frame(run_id=run_b, seq=0, first_index=0, columns=columns, is_log=True)
        )
        reply: dict[str, Any] = json.loads(await asyncio.wait_for(ws.recv(), 10))
        return reply
