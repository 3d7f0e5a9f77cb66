"""Stations that fail in the ways real ones do: silence, lost runs, a server restart mid-run."""

from __future__ import annotations

import asyncio
import contextlib
import json
import time
from typing import Any

import httpx
from websockets.asyncio.client import connect

from hardware.station.agent import StationConfig
from hardware.station.frames import encode_frame
from tests.support.api import bearer, read_run, wait_for_run
from tests.support.factories import PULSE_RUN, Lab
from tests.support.live import Agents, LiveServer, free_port, serve, settings_for, wait_online


async def _silent_agent(server: LiveServer, token: str, *, start: bool, hold_s: float) -> None:
    """An agent that takes a run and then says nothing more, its socket left open."""
    headers = {"Authorization": f"Bearer {token}"}
    async with connect(f"{server.ws_url}/ws/agent", additional_headers=headers) as ws:
        await ws.send(
            json.dumps(
                {"type": "hello", "protocol": 1, "device": {"kind": "sim"}, "pending_results": []}
            )
        )
        assert json.loads(await ws.recv())["type"] == "welcome"
        while (message := json.loads(await ws.recv()))["type"] != "run.assign":
            pass
        if start:
            await ws.send(json.dumps({"type": "run.started", "run_id": message["run_id"]}))
        await asyncio.sleep(hold_s)


def test_a_station_that_falls_silent_mid_run_leaves_it_interrupted(
    lab_db: tuple[str, Lab],
) -> None:
    """No heartbeat for agent_timeout_s: the station goes offline and its run is interrupted."""
    db_url, lab = lab_db
    with serve(settings_for(db_url, agent_timeout_s=1.0)) as server:
        headers = bearer(server.base_url, "alice", "pw-alice")
        run_id = httpx.post(
            f"{server.base_url}/api/v1/runs", json=PULSE_RUN, headers=headers
        ).json()["id"]
        asyncio.run(_silent_agent(server, lab.station_tokens["S01"], start=True, hold_s=3.0))
        run = wait_for_run(server.base_url, headers, run_id, {"interrupted"}, 5)
    assert run["status_reason"] == "station disconnected during the run"


def test_a_run_the_station_never_starts_goes_back_to_the_queue(lab_db: tuple[str, Lab]) -> None:
    """An assignment that is not started within assign_timeout_s is requeued, not stuck."""
    db_url, lab = lab_db
    with serve(settings_for(db_url, assign_timeout_s=0.5, agent_timeout_s=30)) as server:
        headers = bearer(server.base_url, "alice", "pw-alice")
        run_id = httpx.post(
            f"{server.base_url}/api/v1/runs", json=PULSE_RUN, headers=headers
        ).json()["id"]
        asyncio.run(_silent_agent(server, lab.station_tokens["S01"], start=False, hold_s=2.0))
        run = read_run(server.base_url, headers, run_id)
    assert run["status"] == "queued"
    assert run["status_reason"] in {
        "station did not start the run",
        "station disconnected before start",
        "station went away before the start",  # given again as its agent was leaving
    }


def test_a_result_finished_while_the_server_was_down_is_delivered_later(
    lab_db: tuple[str, Lab],
) -> None:
    """The server restarts mid-run; the agent finishes, reconnects and delivers the full log."""
    db_url, lab = lab_db
    port = free_port()
    body = {**PULSE_RUN, "duration_s": 3.0}
    with serve(settings_for(db_url), port=port) as server:
        agents = Agents(
            server.ws_url,
            [StationConfig(token=lab.station_tokens["S01"], name="S01", backoff_max_s=0.5)],
        )
        wait_online(server, 1)
        headers = bearer(server.base_url, "alice", "pw-alice")
        run_id = httpx.post(f"{server.base_url}/api/v1/runs", json=body, headers=headers).json()[
            "id"
        ]
        wait_for_run(server.base_url, headers, run_id, {"running"}, 5)
    time.sleep(3.5)  # the run ends while no server is listening
    try:
        with serve(settings_for(db_url), port=port) as server:
            wait_for_run(server.base_url, headers, run_id, {"completed"}, 15)
            data = httpx.get(
                f"{server.base_url}/api/v1/runs/{run_id}/data?format=json", headers=headers
            ).json()
    finally:
        agents.stop()
    assert data["complete"] is True
    assert data["n_samples"] == 300
    assert data["data"]["y_deg"][-1] > 390


def test_the_welcome_always_comes_before_the_first_assignment(lab_db: tuple[str, Lab]) -> None:
    """With runs already queued, a connecting agent still hears welcome first, then run.assign."""
    db_url, lab = lab_db
    with serve(settings_for(db_url)) as server:
        headers = bearer(server.base_url, "alice", "pw-alice")
        for _ in range(3):
            httpx.post(f"{server.base_url}/api/v1/runs", json=PULSE_RUN, headers=headers)

        async def first_two() -> list[str]:
            auth = {"Authorization": f"Bearer {lab.station_tokens['S01']}"}
            async with connect(f"{server.ws_url}/ws/agent", additional_headers=auth) as ws:
                await ws.send(json.dumps({"type": "hello", "protocol": 1, "pending_results": []}))
                return [json.loads(await ws.recv())["type"] for _ in range(2)]

        assert asyncio.run(first_two()) == ["welcome", "run.assign"]


def test_frames_for_a_run_the_station_does_not_hold_reach_nobody(
    lab_db: tuple[str, Lab],
) -> None:
    """Frames for another run, or with a lying length, are dropped; viewers see only the real
    run's frames, and the agent is told about the malformed one."""
    db_url, lab = lab_db
    with serve(settings_for(db_url)) as server:
        headers = bearer(server.base_url, "alice", "pw-alice")
        run_id = httpx.post(
            f"{server.base_url}/api/v1/runs", json=PULSE_RUN, headers=headers
        ).json()["id"]
        good = encode_frame(
            run_id=run_id, seq=0, first_index=0, columns=[[0.0], [20.0], [0.0], [20.0]]
        )
        stray = encode_frame(
            run_id=run_id + 1, seq=0, first_index=0, columns=[[0.0], [1.0], [1.0], [1.0]]
        )

        async def scenario() -> tuple[list[Any], str]:
            auth = {"Authorization": f"Bearer {lab.station_tokens['S01']}"}
            async with connect(f"{server.ws_url}/ws/agent", additional_headers=auth) as agent:
                await agent.send(json.dumps({"type": "hello", "protocol": 1}))
                assert json.loads(await agent.recv())["type"] == "welcome"
                assert json.loads(await agent.recv())["type"] == "run.assign"
                await agent.send(json.dumps({"type": "run.started", "run_id": run_id}))
                wait_for_run(server.base_url, headers, run_id, {"running"}, 5)
                async with connect(
                    f"{server.ws_url}/ws/runs/{run_id}", additional_headers=headers
                ) as viewer:
                    assert json.loads(await viewer.recv())["type"] == "run"
                    await agent.send(stray)
                    await agent.send(good[:-4])
                    complaint = json.loads(await agent.recv())
                    await agent.send(good)
                    received = [await viewer.recv()]
                    with contextlib.suppress(TimeoutError):
                        received.append(await asyncio.wait_for(viewer.recv(), 0.5))
            return received, complaint["code"]

        received, complaint = asyncio.run(scenario())
    assert received == [good]
    assert complaint == "bad_frame"
