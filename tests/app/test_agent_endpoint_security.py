"""What a station token reaches on ``/ws/agent``: its own station's runs, and nothing a
malformed or hostile message can break for another connection."""

from __future__ import annotations

import asyncio
import contextlib
import json
import time
from typing import Any

import httpx
import numpy as np
from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed

from app.runs import capacity
from app.services import services_of
from hardware.station.agent import StationConfig
from hardware.station.frames import encode_frame
from tests.support.api import bearer, read_run, wait_for_run
from tests.support.factories import PULSE_RUN, Lab
from tests.support.live import Agents, LiveServer, serve, settings_for, wait_online
from tests.support.patience import patient

HELLO: dict[str, Any] = {"type": "hello", "protocol": 1, "pending_results": []}
FAKE = [[0.0], [1.0], [12345.0], [1.0]]  # a sample no simulated run produces


@contextlib.asynccontextmanager
async def _agent(server: LiveServer, token: str) -> Any:
    """A hand-driven agent connection with ``token``."""
    auth = {"Authorization": f"Bearer {token}"}
    async with connect(f"{server.ws_url}/ws/agent", additional_headers=auth) as ws:
        yield ws


async def _recv(ws: ClientConnection, wanted: str, timeout_s: float = 10) -> dict[str, Any]:
    """The next text message of type ``wanted``, skipping others."""
    async with asyncio.timeout(timeout_s):
        while True:
            raw = await ws.recv()
            if isinstance(raw, str) and (message := json.loads(raw))["type"] == wanted:
                return dict(message)


async def _closed(ws: ClientConnection, timeout_s: float = 5) -> tuple[int | None, str]:
    """Wait until the server closes ``ws``; its close code and reason."""
    with contextlib.suppress(ConnectionClosed):
        async with asyncio.timeout(timeout_s):
            while True:
                await ws.recv()
    return ws.close_code, ws.close_reason or ""


def _submit(server: LiveServer, headers: dict[str, str], body: dict[str, Any]) -> int:
    reply = httpx.post(f"{server.base_url}/api/v1/runs", json=body, headers=headers)
    assert reply.status_code == 201, reply.text
    return int(reply.json()["id"])


def _station(server: LiveServer, headers: dict[str, str], name: str) -> dict[str, Any]:
    stations = httpx.get(f"{server.base_url}/api/v1/stations", headers=headers).json()
    return dict(next(s for s in stations if s["name"] == name))


async def _late_viewer_frames(
    server: LiveServer, headers: dict[str, str], run_id: int
) -> list[Any]:
    """Binary frames a viewer joining now receives within half a second."""
    received: list[Any] = []
    url = f"{server.ws_url}/ws/runs/{run_id}"
    async with connect(url, additional_headers=headers) as viewer:
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(0.5):
                while True:
                    received.append(await viewer.recv())
    return [m for m in received if isinstance(m, bytes)]


def test_another_stations_token_cannot_take_over_a_running_run(lab_db: tuple[str, Lab]) -> None:
    """An agent with S01's token that claims S02's running run reaches none of it: S02's
    viewers never see its frames, and when it leaves, S02's run goes on and completes."""
    db_url, lab = lab_db
    with serve(settings_for(db_url)) as server:
        agents = Agents(server.ws_url, [StationConfig(token=lab.station_tokens["S02"], name="S02")])
        try:
            wait_online(server, 1)
            staff = bearer(server.base_url, "instructor", "instructor")
            body = {**PULSE_RUN, "duration_s": 3.0, "station_id": lab.station_ids["S02"]}
            run_id = _submit(server, staff, body)
            wait_for_run(server.base_url, staff, run_id, {"running"}, 10)
            fake = encode_frame(run_id=run_id, seq=0, first_index=0, columns=FAKE)

            async def attack() -> list[Any]:
                async with _agent(server, lab.station_tokens["S01"]) as ws:
                    await ws.send(json.dumps({**HELLO, "current_run_id": run_id}))
                    await _recv(ws, "welcome")
                    await ws.send(json.dumps({"type": "run.started", "run_id": run_id}))
                    await ws.send(fake)
                    seen = await _late_viewer_frames(server, staff, run_id)
                await asyncio.sleep(0.5)  # the server has dealt with the disconnect
                return seen

            seen = asyncio.run(attack())
            during = read_run(server.base_url, staff, run_id)
            s02 = _station(server, staff, "S02")
            final = wait_for_run(server.base_url, staff, run_id, {"completed"}, 15)
        finally:
            agents.stop()
    assert seen and fake not in seen
    assert during["status"] == "running"
    assert s02["status"] == "busy"
    assert final["n_samples"] == 300


def test_another_stations_token_cannot_requeue_an_assigned_run(lab_db: tuple[str, Lab]) -> None:
    """An agent with S01's token that claims the run just assigned to S02 and leaves: the
    run stays S02's, and S02 starts and finishes it."""
    db_url, lab = lab_db
    with serve(settings_for(db_url, assign_timeout_s=30)) as server:
        staff = bearer(server.base_url, "instructor", "instructor")
        run_id = _submit(server, staff, {**PULSE_RUN, "station_id": lab.station_ids["S02"]})

        async def attack() -> dict[str, Any]:
            async with _agent(server, lab.station_tokens["S02"]) as s02:
                await s02.send(json.dumps(HELLO))
                assert (await _recv(s02, "run.assign"))["run_id"] == run_id
                async with _agent(server, lab.station_tokens["S01"]) as s01:
                    await s01.send(json.dumps({**HELLO, "current_run_id": run_id}))
                    await _recv(s01, "welcome")
                await asyncio.sleep(0.5)
                after = read_run(server.base_url, staff, run_id)
                await s02.send(json.dumps({"type": "run.started", "run_id": run_id}))
                wait_for_run(server.base_url, staff, run_id, {"running"}, 5)
                return after

        after = asyncio.run(attack())
    assert (after["status"], after["station_id"]) == ("assigned", lab.station_ids["S02"])


BAD_HELLOS: list[dict[str, Any]] = [
    {**HELLO, "pending_results": 5},
    {**HELLO, "device": {"kind": "sim", "battery_mv": 1e300}},
    {**HELLO, "device": {"kind": "toaster"}},
    {**HELLO, "device": {"kind": "sim", "name": "S\x0001"}},
    {**HELLO, "device": {"kind": "sim", "firmware": "x" * 10_000}},
    {**HELLO, "current_run_id": -1},
    {**HELLO, "current_run_id": 2**70},
    {**HELLO, "current_run_id": True},
    {**HELLO, "capabilities": {"max_order": 2, "min_ts_ms": 0, "references": []}},
    {**HELLO, "protocol": 2},
    {"type": "heartbeat"},
]


def test_a_malformed_hello_is_refused_and_the_station_still_connects(
    lab_db: tuple[str, Lab],
) -> None:
    """Each malformed hello is closed with 4400 and a reason; the station's device record is
    untouched, and the next valid hello is welcomed at once."""
    db_url, lab = lab_db
    with serve(settings_for(db_url)) as server:
        staff = bearer(server.base_url, "instructor", "instructor")

        async def attempts() -> tuple[list[tuple[int | None, str]], dict[str, Any]]:
            closes = []
            for hello in BAD_HELLOS:
                async with _agent(server, lab.station_tokens["S01"]) as ws:
                    await ws.send(json.dumps(hello))
                    closes.append(await _closed(ws))
            record = _station(server, staff, "S01")
            async with _agent(server, lab.station_tokens["S01"]) as ws:
                await ws.send(json.dumps({**HELLO, "device": {"kind": "nxt", "battery_mv": 8000}}))
                welcome = await _recv(ws, "welcome", timeout_s=3)
            return closes, {"record": record, "welcome": welcome}

        closes, seen = asyncio.run(attempts())
    assert all(code == 4400 and reason for code, reason in closes), closes
    assert (seen["record"]["kind"], seen["record"]["battery_mv"]) == ("sim", None)
    assert seen["welcome"]["station_id"] == lab.station_ids["S01"]


BAD_MESSAGES: list[dict[str, Any]] = [
    {"type": "heartbeat", "battery_mv": "full"},
    {"type": "heartbeat", "battery_mv": 1e300},
    {"type": "run.started", "run_id": "1"},
    {"type": "run.result", "run_id": 1, "outcome": "exploded", "reason": None, "n_samples": 0},
    {"type": "run.result", "run_id": 1, "outcome": "failed", "reason": "\x00", "n_samples": 0},
    {"type": "station.identified", "ok": "yes"},
]


def test_a_bad_message_closes_only_that_connection(lab_db: tuple[str, Lab]) -> None:
    """A malformed message from S01 closes S01's connection with 4400 and a reason; S02's
    connection is untouched and still gets and runs its runs."""
    db_url, lab = lab_db
    with serve(settings_for(db_url)) as server:
        staff = bearer(server.base_url, "instructor", "instructor")

        async def scenario() -> tuple[list[tuple[int | None, str]], int]:
            closes = []
            async with _agent(server, lab.station_tokens["S02"]) as s02:
                await s02.send(json.dumps(HELLO))
                await _recv(s02, "welcome")
                for message in BAD_MESSAGES:
                    async with _agent(server, lab.station_tokens["S01"]) as s01:
                        await s01.send(json.dumps(HELLO))
                        await _recv(s01, "welcome")
                        await s01.send(json.dumps(message))
                        closes.append(await _closed(s01))
                body = {**PULSE_RUN, "station_id": lab.station_ids["S02"]}
                run_id = _submit(server, staff, body)
                assigned = await _recv(s02, "run.assign")
                assert assigned["run_id"] == run_id
            return closes, run_id

        closes, _ = asyncio.run(scenario())
    assert all(code == 4400 and reason for code, reason in closes), closes


def _bad_logs(run_id: int) -> list[tuple[dict[str, Any], bytes]]:
    """(run.result, LOG frame) pairs that must never be stored."""
    good = np.zeros((4, 3))
    nan, inf = good.copy(), good.copy()
    nan[2, 1], inf[3, 2] = np.nan, np.inf
    result = {"type": "run.result", "run_id": run_id, "outcome": "completed", "reason": None}
    pairs = [
        ({**result, "n_samples": 3}, nan),
        ({**result, "n_samples": 3}, inf),
        ({**result, "n_samples": 3}, np.zeros((3, 3))),
        ({**result, "n_samples": 3, "columns": ["t_s", "r", "y_deg", "u", "x0"]}, good),
        ({**result, "n_samples": 5000}, np.zeros((4, 5000))),
        ({**result, "n_samples": 7}, good),
    ]
    return [
        (meta, encode_frame(run_id=run_id, seq=0, first_index=0, columns=cols, is_log=True))
        for meta, cols in pairs
    ]


def test_a_result_with_bad_samples_is_refused_and_the_run_ends(lab_db: tuple[str, Lab]) -> None:
    """Logs with NaN or infinite samples, the wrong column count or more samples than the run
    can have are refused: each run ends interrupted with the reason, and its data downloads."""
    db_url, lab = lab_db
    n_bad = len(_bad_logs(0))
    with serve(settings_for(db_url)) as server:
        staff = bearer(server.base_url, "instructor", "instructor")
        body = {**PULSE_RUN, "station_id": lab.station_ids["S01"]}
        run_ids = [_submit(server, staff, body) for _ in range(n_bad)]

        async def scenario() -> list[dict[str, Any]]:
            replies = []
            async with _agent(server, lab.station_tokens["S01"]) as ws:
                await ws.send(json.dumps(HELLO))
                for i in range(n_bad):
                    run_id = (await _recv(ws, "run.assign"))["run_id"]
                    await ws.send(json.dumps({"type": "run.started", "run_id": run_id}))
                    live = encode_frame(run_id=run_id, seq=0, first_index=0, columns=[[0.0]] * 4)
                    await ws.send(live)
                    meta, log = _bad_logs(run_id)[i]
                    await ws.send(json.dumps(meta))
                    await ws.send(log)
                    replies.append(await _recv(ws, "error"))
            return replies

        replies = asyncio.run(scenario())
        runs = [wait_for_run(server.base_url, staff, r, {"interrupted"}, 5) for r in run_ids]
        data = [
            httpx.get(f"{server.base_url}/api/v1/runs/{r}/data?format=json", headers=staff)
            for r in run_ids
        ]
    assert [r["code"] for r in replies] == ["bad_result"] * n_bad
    assert all("refused" in (run["status_reason"] or "") for run in runs), runs
    assert [d.status_code for d in data] == [200] * n_bad
    assert all(d.json()["data"]["y_deg"] == [0.0] for d in data)


def test_live_frames_with_bad_samples_never_reach_viewers(lab_db: tuple[str, Lab]) -> None:
    """Live frames with NaN, infinity or the wrong column count are refused with bad_frame;
    viewers get only the good frame, and the run goes on."""
    db_url, lab = lab_db
    with serve(settings_for(db_url)) as server:
        staff = bearer(server.base_url, "instructor", "instructor")
        run_id = _submit(server, staff, {**PULSE_RUN, "station_id": lab.station_ids["S01"]})
        good = encode_frame(run_id=run_id, seq=0, first_index=0, columns=[[0.0]] * 4)
        bad = [
            encode_frame(run_id=run_id, seq=1, first_index=1, columns=[[0.0], [np.nan]] * 2),
            encode_frame(run_id=run_id, seq=1, first_index=1, columns=[[np.inf]] * 4),
            encode_frame(run_id=run_id, seq=1, first_index=1, columns=[[0.0]] * 3),
        ]

        async def scenario() -> tuple[list[str], list[Any]]:
            async with _agent(server, lab.station_tokens["S01"]) as ws:
                await ws.send(json.dumps(HELLO))
                await _recv(ws, "run.assign")
                await ws.send(json.dumps({"type": "run.started", "run_id": run_id}))
                wait_for_run(server.base_url, staff, run_id, {"running"}, 5)
                await ws.send(good)
                codes = []
                for frame in bad:
                    await ws.send(frame)
                    codes.append((await _recv(ws, "error"))["code"])
                seen = await _late_viewer_frames(server, staff, run_id)
            return codes, seen

        codes, seen = asyncio.run(scenario())
    assert codes == ["bad_frame"] * 3
    assert seen == [good]


def test_the_server_knows_what_each_connected_station_can_execute(
    lab_db: tuple[str, Lab],
) -> None:
    """The capabilities an agent declares in its hello are what the server reads for its
    station while it is connected (its log length recorded for every process), and nothing
    once it has gone."""
    db_url, lab = lab_db
    declared = {"max_order": 2, "min_ts_ms": 5, "references": ["step"], "max_log_samples": 12345}
    with serve(settings_for(db_url)) as server:
        services = services_of(server.app)
        sid = lab.station_ids["S01"]

        def recorded() -> dict[int, int]:
            with services.sessions() as db:
                return capacity.declared_max_samples(db)

        async def scenario() -> tuple[Any, dict[int, int]]:
            async with _agent(server, lab.station_tokens["S01"]) as ws:
                await ws.send(json.dumps({**HELLO, "capabilities": declared}))
                await _recv(ws, "welcome")
                conn = services.agents.get(sid)
                assert conn is not None
                return conn.capabilities, recorded()

        seen, while_connected = asyncio.run(scenario())
        deadline = time.monotonic() + patient(5)
        while (services.agents.get(sid) is not None or sid in recorded()) and (
            time.monotonic() < deadline
        ):
            time.sleep(0.05)
        after = services.agents.get(sid), recorded()
    assert (seen.max_order, seen.min_ts_ms, seen.references) == (2, 5, ("step",))
    assert seen.max_log_samples == 12345 and while_connected == {sid: 12345}
    assert after == (None, {})
