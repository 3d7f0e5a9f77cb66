"""Three ``nxtlab serve`` processes act as one lab: control of a station from any process.

The cluster of ``conftest.lab_cluster`` (see ``test_three_processes``). Here: cancel, an
instructor's abort and identify from a process that does not hold the station's agent reach
it; an agent moved to another process mid-run completes its run; a station connected twice
keeps only the newer connection.
"""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import httpx
import numpy as np
import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from hardware.station import messages
from tests.cluster.shared import (
    FINAL,
    IDENTIFIED,
    LONG_RUN,
    RUN_1S,
    online,
    station,
)
from tests.support.cluster import Cluster, LabApi, wait_until
from tests.support.factories import PULSE_RUN
from tests.support.forwarder import Forwarder
from tests.support.live import Agents
from tests.support.recording_device import recording_station
from tests.support.watchers import RunWatcher, until

# Starting three servers is mostly imports: on a busy 2-core machine it alone may take a minute.
pytestmark = pytest.mark.timeout(300)


@dataclass(frozen=True)
class Stopped:
    """What :func:`_stop_mid_run` saw: ``stop``'s reply, the stopped run and its data, the run
    queued behind it, the runs the agent executed, and the station after both (from c)."""

    reply: httpx.Response
    run: dict[str, Any]
    data: dict[str, Any]
    following: dict[str, Any]
    executed: list[int]
    station: dict[str, Any]


def _stop_mid_run(
    cluster: Cluster, api: LabApi, name: str, stop: Callable[[int, int], httpx.Response]
) -> Stopped:
    """Station ``name``'s agent on a runs LONG_RUN, with a 1 s run queued behind it; once the
    run has gone 0.5 s, ``stop(station_id, run_id)`` (a request on another process)."""
    station_id = cluster.lab.station_ids[name]
    executed: list[int] = []
    config, _device = recording_station(cluster.lab.station_tokens[name], name, executed)
    agents = Agents(cluster.ws_url("a"), [config])
    try:
        online(api, station_id)
        first = api.submit("b", {**LONG_RUN, "station_id": station_id})["id"]
        second = api.submit("c", {**RUN_1S, "station_id": station_id})["id"]

        async def until_half_a_second() -> int:
            async with RunWatcher(cluster.ws_url("a"), first, api.alice) as progress:
                assert await until(lambda: progress.n_samples >= 50, timeout_s=30)
                return progress.n_samples

        seen_at_stop = asyncio.run(until_half_a_second())
        asked = time.monotonic()
        reply = stop(station_id, first)
        stopped = api.wait_run("a", first, FINAL)
        print(f"{name}: the run ended {time.monotonic() - asked:.3f} s after the request")
        data = api.data("a", first)
        late_ms = (data["n_samples"] - seen_at_stop) * LONG_RUN["ts_ms"]
        print(f"{name}: the motor ran ≤ {late_ms} ms of run time after the request")
        following = api.wait_run("a", second, FINAL)
        station = api.station("c", station_id)
    finally:
        agents.stop()
    return Stopped(reply, stopped, data, following, executed, station)


def test_cancel_on_another_process_stops_the_station_and_it_takes_the_next_run(
    lab_cluster: Cluster, api: LabApi
) -> None:
    """alice cancels on b a run that S03's agent on a is executing: the motor stops, the run
    ends cancelled with its samples so far, and S03 takes the run queued behind it."""
    seen = _stop_mid_run(lab_cluster, api, "S03", lambda _s, run_id: api.cancel("b", run_id))
    assert seen.reply.status_code == 200, seen.reply.text
    assert (seen.run["status"], seen.run["status_reason"]) == ("cancelled", "cancelled"), seen.run
    assert seen.data["complete"] is True
    assert 50 <= seen.data["n_samples"] < 600, "the run went on to its end"
    assert (seen.following["status"], seen.following["n_samples"]) == ("completed", 100)
    assert seen.executed == [seen.run["id"], seen.following["id"]]
    assert (seen.station["status"], seen.station["current_run_id"]) == ("idle", None)


def test_abort_on_another_process_stops_the_station(lab_cluster: Cluster, api: LabApi) -> None:
    """The instructor aborts on c the run of S04 (its agent on a): it ends cancelled with its
    samples so far, S04 is idle again and takes the next run."""
    seen = _stop_mid_run(
        lab_cluster, api, "S04", lambda station_id, _run: api.act("c", station_id, "abort")
    )
    assert seen.reply.status_code == 200, seen.reply.text
    assert seen.reply.json() == {"run_id": seen.run["id"], "status": "running"}
    assert (seen.run["status"], seen.run["status_reason"]) == ("cancelled", "cancelled"), seen.run
    assert seen.data["complete"] is True
    assert 50 <= seen.data["n_samples"] < 600, "the run went on to its end"
    assert (seen.following["status"], seen.following["n_samples"]) == ("completed", 100)
    assert seen.executed == [seen.run["id"], seen.following["id"]]
    assert (seen.station["status"], seen.station["current_run_id"]) == ("idle", None)


def _identify_answered(api: LabApi, on: str, station_id: int) -> httpx.Response:
    started = time.monotonic()
    reply = api.act(on, station_id, "identify")
    print(f"identify from {on}: {reply.status_code} after {time.monotonic() - started:.3f} s")
    return reply


def test_identify_from_any_process_reaches_the_station_and_offline_is_409(
    lab_cluster: Cluster, api: LabApi
) -> None:
    """S05's agent is on a: identify from a, b and c each reaches its device and answers ok;
    a station with no agent anywhere (S06, then S05 once its agent left) is 409 everywhere."""
    s05, s06 = lab_cluster.lab.station_ids["S05"], lab_cluster.lab.station_ids["S06"]
    config, device = recording_station(lab_cluster.lab.station_tokens["S05"], "S05", [])
    agents = Agents(lab_cluster.ws_url("a"), [config])
    try:
        online(api, s05)
        # The station shows idle a moment before the agent's welcome: until then a is 409 too.
        on_a = wait_until(
            lambda: _identify_answered(api, "a", s05).status_code == 200, timeout_s=20
        )
        replies = {on: _identify_answered(api, on, s05) for on in ("b", "c")}
    finally:
        agents.stop()
    gone = wait_until(lambda: api.station("b", s05)["status"] == "offline", timeout_s=20)
    never = {on: api.act(on, s06, "identify").status_code for on in ("a", "b", "c")}
    left = {on: api.act(on, s05, "identify").status_code for on in ("b", "c")}
    assert on_a, "identify on the agent's own process failed"
    assert never == {"a": 409, "b": 409, "c": 409}
    assert gone and left == {"b": 409, "c": 409}
    for on, reply in replies.items():
        assert reply.status_code == 200, f"identify from {on}: {reply.status_code} {reply.text}"
        assert reply.json() == IDENTIFIED, f"identify from {on}"
    assert device.identify_requests == 3


def test_an_agent_moved_to_another_process_mid_run_completes_it(
    lab_cluster: Cluster, api: LabApi
) -> None:
    """S09's agent reaches a through a balancer that fails over to b mid-run (its connection cut):
    the agent reconnects to b and the run completes, stored once with every sample in order;
    the agent ran it once, and S09 then takes the next run."""
    s09 = lab_cluster.lab.station_ids["S09"]
    executed: list[int] = []
    finished: list[int] = []
    config, _device = recording_station(
        lab_cluster.lab.station_tokens["S09"], "S09", executed, finished, backoff_initial_s=0.2
    )
    with Forwarder(lab_cluster.servers["a"].port) as balancer:
        agents = Agents(balancer.ws_url, [config])
        try:
            online(api, s09, "b")
            run_id = api.submit("b", {**PULSE_RUN, "duration_s": 4.0, "station_id": s09})["id"]

            async def until_a_second_in() -> None:
                async with RunWatcher(lab_cluster.ws_url("a"), run_id, api.alice) as progress:
                    assert await until(lambda: progress.n_samples >= 100, timeout_s=30)

            asyncio.run(until_a_second_in())
            balancer.retarget(lab_cluster.servers["b"].port)
            assert balancer.cut() == 1
            # "interrupted" when a lost its connection, until b resumes the run: wait for more.
            done = {"completed", "failed", "cancelled"}
            run = api.wait_run("b", run_id, done, settled=lambda: run_id in finished)
            next_id = api.submit("c", {**RUN_1S, "station_id": s09})["id"]
            following = api.wait_run("c", next_id, FINAL)
        finally:
            agents.stop()
    data = api.data("c", run_id)
    assert (run["status"], run["status_reason"]) == ("completed", None), run
    assert data["complete"] is True and data["n_samples"] == 400
    t_s = np.asarray(data["data"]["t_s"])
    np.testing.assert_allclose(t_s, np.arange(400) * 0.01, atol=1e-9)
    assert np.all(np.diff(t_s) > 0)
    assert executed == [run_id, following["id"]]
    assert (following["status"], following["n_samples"]) == ("completed", 100), following


async def _old_connection(
    ws_url: str, token: str, seen: list[str], done: asyncio.Event
) -> int | None:
    """A station's first agent connection: hello, then heartbeats, recording every message
    type, until the server closes it (its close code) or ``done``."""
    headers = {"Authorization": f"Bearer {token}"}
    async with connect(f"{ws_url}/ws/agent", additional_headers=headers) as ws:
        hello = {"type": "hello", "protocol": 1, "device": {"kind": "sim"}, "pending_results": []}
        await ws.send(json.dumps(hello))
        try:
            while not done.is_set():
                try:
                    seen.append(json.loads(await asyncio.wait_for(ws.recv(), 0.25))["type"])
                except TimeoutError:
                    await ws.send(json.dumps({"type": "heartbeat", "run_id": None}))
        except ConnectionClosed as closed:
            return closed.rcvd.code if closed.rcvd is not None else None
    return None


def test_a_station_connected_twice_keeps_only_the_newer_connection(
    lab_cluster: Cluster, api: LabApi
) -> None:
    """S10 connects to a, then (same token) to b: the connection to a is closed with 4409
    ("replaced"); S10 runs a run and answers identify through b."""
    s10, token = lab_cluster.lab.station_ids["S10"], lab_cluster.lab.station_tokens["S10"]
    seen: list[str] = []
    newer: list[Agents] = []

    async def connect_twice() -> int | None:
        done = asyncio.Event()
        old = asyncio.create_task(_old_connection(lab_cluster.ws_url("a"), token, seen, done))
        try:
            assert await until(lambda: "welcome" in seen or old.done(), timeout_s=20), seen
            stations = [station(lab_cluster, "S10")]
            newer.append(await asyncio.to_thread(Agents, lab_cluster.ws_url("b"), stations))
            started = time.monotonic()
            # The newer agent is connected within moments: give the close GRACE_S from now.
            if await until(old.done, timeout_s=30, settled=lambda: True):
                print(f"a closed the older connection {time.monotonic() - started:.3f} s later")
        finally:
            done.set()
            code = await old
        return code

    try:
        code = asyncio.run(connect_twice())
        closed = f"close code {code} (None: a never closed it), messages {seen}"
        assert code == messages.CLOSE_REPLACED, f"the connection to a: {closed}"
        run = api.wait_run("a", api.submit("a", {**RUN_1S, "station_id": s10})["id"], FINAL)
        identified = api.act("b", s10, "identify")
    finally:
        for agents in newer:
            agents.stop()
    assert (run["status"], run["n_samples"]) == ("completed", 100), run
    assert identified.status_code == 200 and identified.json() == IDENTIFIED, identified.text
