"""A run end to end through the real parts: REST, dispatcher, agent websocket, viewer websocket."""

from __future__ import annotations

import asyncio
import csv
import io
import itertools
import json
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import httpx
import numpy as np
import pytest
import scipy.io
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from app.core.db import make_engine, make_sessionmaker
from app.services import services_of
from hardware.sim.loop import simulate
from hardware.sim.plant import NxtPlant
from hardware.station.agent import StationConfig
from hardware.station.frames import decode_frame
from tests.support.api import bearer, wait_for_run
from tests.support.factories import PULSE_RUN, Lab, make_lab, station_spec
from tests.support.live import Agents, LiveServer, serve, settings_for, wait_online


@pytest.fixture
def lab_server(db_url: str) -> Iterator[tuple[LiveServer, Lab]]:
    """A live server on a fresh database with a small lab (no agents yet)."""
    engine = make_engine(db_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db)
    engine.dispose()
    with serve(settings_for(db_url)) as server:
        yield server, lab


async def _watch(server: LiveServer, headers: dict[str, str], run_id: int) -> list[Any]:
    received: list[Any] = []
    url = f"{server.ws_url}/ws/runs/{run_id}"
    async with connect(url, additional_headers=headers, compression=None) as ws:
        async for message in ws:
            received.append(json.loads(message) if isinstance(message, str) else message)
            if isinstance(received[-1], dict) and received[-1]["type"] == "end":
                break
    return received


def test_script_runs_the_paper_pulse_and_gets_the_model_angle(
    lab_server: tuple[LiveServer, Lab],
) -> None:
    """The Lab 1 pulse on a real-time simulated station streams live and ends at k·(A−d)·w·2."""
    server, lab = lab_server
    agents = Agents(server.ws_url, [StationConfig(token=lab.station_tokens["S01"], name="S01")])
    try:
        wait_online(server, 1)
        headers = bearer(server.base_url, "alice", "pw-alice")
        created = httpx.post(f"{server.base_url}/api/v1/runs", json=PULSE_RUN, headers=headers)
        assert created.status_code == 201, created.text
        run_id = created.json()["id"]
        received = asyncio.run(_watch(server, headers, run_id))
        data = httpx.get(f"{server.base_url}/api/v1/runs/{run_id}/data?format=csv", headers=headers)
        mat = httpx.get(f"{server.base_url}/api/v1/runs/{run_id}/data?format=mat", headers=headers)
    finally:
        agents.stop()
    assert received[0]["type"] == "run"
    assert received[-1] == {"type": "end", "status": "completed", "reason": None, "n_samples": 1000}
    live = [decode_frame(m) for m in received if isinstance(m, bytes)]
    assert len(live) > 100, "the live stream arrived in one lump, not live"
    rows = list(csv.reader(io.StringIO(data.text)))
    assert rows[0] == ["t_s", "r", "y_deg", "u"]
    table = np.array(rows[1:], dtype=float)
    assert table.shape == (1000, 4)
    np.testing.assert_allclose(table[:, 0], np.arange(1000) * 0.01, atol=1e-9)
    np.testing.assert_array_equal(table[:, 3], table[:, 1])  # open loop: u = r
    # The station's motor is the nominal simulated one: the stored log is its simulation, exactly.
    expected = simulate(station_spec(PULSE_RUN), NxtPlant()).columns
    np.testing.assert_array_equal(table.T, expected)
    matlab = scipy.io.loadmat(io.BytesIO(mat.content))
    np.testing.assert_array_equal(matlab["y_deg"][:, 0], table[:, 2])
    assert float(matlab["ts"][0, 0]) == 0.01
    first = live[0].first_index
    live_y = np.concatenate([f.columns[2] for f in live])
    np.testing.assert_array_equal(live_y, table[first : first + live_y.size, 2])


def test_run_is_interrupted_with_its_data_when_the_agent_vanishes(
    lab_server: tuple[LiveServer, Lab],
) -> None:
    """An agent that disappears mid-run leaves the run interrupted, with the samples it sent."""
    server, lab = lab_server
    agents = Agents(server.ws_url, [StationConfig(token=lab.station_tokens["S01"], name="S01")])
    wait_online(server, 1)
    headers = bearer(server.base_url, "alice", "pw-alice")
    body = {**PULSE_RUN, "duration_s": 5.0}
    run_id = httpx.post(f"{server.base_url}/api/v1/runs", json=body, headers=headers).json()["id"]
    wait_for_run(server.base_url, headers, run_id, {"running"}, 10)
    time.sleep(1.0)
    agents.kill()
    run = wait_for_run(server.base_url, headers, run_id, {"interrupted"}, 15)
    assert "disconnected" in run["status_reason"]
    data = httpx.get(f"{server.base_url}/api/v1/runs/{run_id}/data?format=json", headers=headers)
    stored = data.json()
    assert stored["complete"] is False
    assert 20 < stored["n_samples"] < 500
    stations = httpx.get(f"{server.base_url}/api/v1/stations", headers=headers).json()
    assert {s["name"]: s["status"] for s in stations}["S01"] == "offline"


def test_a_station_never_runs_two_runs_at_once(lab_server: tuple[LiveServer, Lab]) -> None:
    """Twelve concurrent submissions on two stations: each completes once, never overlapping."""
    server, lab = lab_server
    stations = [
        StationConfig(token=t, name=n, realtime=False) for n, t in lab.station_tokens.items()
    ]
    agents = Agents(server.ws_url, stations)
    try:
        wait_online(server, 2)
        headers = bearer(server.base_url, "alice", "pw-alice")
        body = {**PULSE_RUN, "duration_s": 1.0}

        def submit(_: int) -> int:
            reply = httpx.post(f"{server.base_url}/api/v1/runs", json=body, headers=headers)
            assert reply.status_code == 201, reply.text
            return int(reply.json()["id"])

        with ThreadPoolExecutor(8) as pool:
            ids = list(pool.map(submit, range(12)))
        runs = [wait_for_run(server.base_url, headers, i, {"completed"}, 30) for i in ids]
    finally:
        agents.stop()
    assert {r["n_samples"] for r in runs} == {100}
    by_station: dict[int, list[tuple[str, str]]] = {}
    for run in runs:
        by_station.setdefault(run["station_id"], []).append((run["started_at"], run["finished_at"]))
    assert set(by_station) == set(lab.station_ids.values())
    for spans in by_station.values():
        spans.sort()
        for (_, end), (start, _) in itertools.pairwise(spans):
            assert start >= end, f"overlapping runs on one station: {spans}"


def test_agent_with_a_wrong_token_is_refused(lab_server: tuple[LiveServer, Lab]) -> None:
    """A bad station token closes the agent socket with 4401 and the station stays offline."""
    server, _lab = lab_server

    async def attempt() -> int | None:
        headers = {"Authorization": "Bearer nxs_not-a-token"}
        async with connect(f"{server.ws_url}/ws/agent", additional_headers=headers) as ws:
            with pytest.raises(ConnectionClosed) as closed:
                await ws.recv()
        return closed.value.rcvd.code if closed.value.rcvd else None

    assert asyncio.run(attempt()) == 4401
    assert services_of(server.app).agents.station_ids() == set()
