"""Three ``nxtlab serve`` processes on one database and one Redis act as one lab.

One cluster (processes a, b, c) serves every test of this module; each test has stations of its
own, with real agents (simulated motors, the real protocol over real websockets) connected to
the process it chooses. What is asserted is what users notice: every sample of a run on a
viewer of any process, control from any process reaching the station, a wall that shows every
station, one twin at a time, a station moved or connected twice that goes on working.
Where it applies, a test checks the same on the agent's own process first (one process alone
works today), so a failure names the part that crosses processes.
"""

from __future__ import annotations

import asyncio
import itertools
import json
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection
from websockets.sync.client import connect as sync_connect

from hardware.station import messages
from hardware.station.agent import StationConfig
from tests.support.cluster import Cluster, LabApi, running_cluster, seed_lab, wait_until
from tests.support.factories import PULSE_RUN
from tests.support.forwarder import Forwarder
from tests.support.live import Agents
from tests.support.recording_device import recording_station
from tests.support.redis_keys import redis_url
from tests.support.watchers import RunWatcher, WallWatcher, describe, expect_whole_run, until

# Starting three servers is mostly imports: on a busy 2-core machine it alone may take a minute.
pytestmark = pytest.mark.timeout(300)

FINAL = {"completed", "failed", "cancelled", "interrupted"}
RUN_1S = {**PULSE_RUN, "duration_s": 1.0}  # 100 samples at 10 ms
RUN_2S = {**PULSE_RUN, "duration_s": 2.0}
RUN_3S = {**PULSE_RUN, "duration_s": 3.0}
LONG_RUN = {**PULSE_RUN, "duration_s": 6.0}  # long enough to be stopped mid-way
IDENTIFIED = {
    "ok": True,
    "detail": "simulated station: nothing to hear (identify request recorded)",
}


@pytest.fixture(scope="module")
def lab_cluster(
    module_postgres_url: str, module_redis_prefix: str, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Cluster]:
    """Processes a, b and c (one twin at a time in the whole lab), stations S01…S11."""
    lab = seed_lab(module_postgres_url, n_stations=11)
    folder: Path = tmp_path_factory.mktemp("cluster")
    with running_cluster(
        module_postgres_url,
        lab,
        folder,
        redis_url=redis_url(),
        redis_prefix=module_redis_prefix,
        env={"NXTLAB_TWIN_MAX_CONCURRENT": "1"},
    ) as cluster:
        yield cluster


@pytest.fixture(scope="module")
def api(lab_cluster: Cluster) -> LabApi:
    """alice's and the instructor's REST calls on any process."""
    return LabApi(lab_cluster)


def _station(cluster: Cluster, name: str) -> StationConfig:
    return StationConfig(token=cluster.lab.station_tokens[name], name=name)


def _online(api: LabApi, station_id: int, on: str = "a") -> None:
    """Wait until the station's agent is connected (status idle), as the API says on ``on``."""
    connected = wait_until(lambda: api.station(on, station_id)["status"] == "idle", timeout_s=20)
    assert connected, f"station {station_id} never came online: {api.station(on, station_id)}"


def test_a_viewer_on_another_process_gets_every_frame_and_the_end(
    lab_cluster: Cluster, api: LabApi
) -> None:
    """S01's agent is on a; viewers on a and on b, watching from while the run is queued, get
    frames 0, 1, 2 … (no gap), every sample once and as stored, then the end (completed)."""
    s01 = lab_cluster.lab.station_ids["S01"]
    run_id = api.submit("c", {**RUN_2S, "station_id": s01})["id"]

    async def watch() -> tuple[RunWatcher, RunWatcher]:
        async with (
            RunWatcher(lab_cluster.ws_url("a"), run_id, api.alice) as on_a,
            RunWatcher(lab_cluster.ws_url("b"), run_id, api.alice) as on_b,
        ):
            assert await until(lambda: bool(on_a.texts and on_b.texts), timeout_s=20)
            agents = await asyncio.to_thread(
                Agents, lab_cluster.ws_url("a"), [_station(lab_cluster, "S01")]
            )
            try:
                await until(lambda: on_a.end is not None, timeout_s=30)
                await until(
                    lambda: on_b.end is not None, timeout_s=30, settled=lambda: bool(on_a.end)
                )
            finally:
                await asyncio.to_thread(agents.stop)
            return on_a, on_b

    on_a, on_b = asyncio.run(watch())
    run = api.run("b", run_id)
    data = api.data("b", run_id)
    assert (run["status"], run["station_id"], data["n_samples"]) == ("completed", s01, 200)
    expect_whole_run(on_a, data, "a (the agent's process)")
    seqs = [f.seq for f in on_b.frames]
    in_order = seqs == list(range(len(seqs)))
    assert in_order, f"gaps in the frame sequence on b: {seqs[:50]}"
    expect_whole_run(on_b, data, "b")


def test_a_late_joiner_on_another_process_gets_the_run_from_its_start(
    lab_cluster: Cluster, api: LabApi
) -> None:
    """A viewer joining a running run (S02's agent on a) on c, or on a, first gets every sample
    from index 0, then the rest live, each once, then the end."""
    s02 = lab_cluster.lab.station_ids["S02"]
    agents = Agents(lab_cluster.ws_url("a"), [_station(lab_cluster, "S02")])

    async def watch() -> tuple[RunWatcher, RunWatcher, bool]:
        run_id = (await asyncio.to_thread(api.submit, "b", {**RUN_3S, "station_id": s02}))["id"]
        async with RunWatcher(lab_cluster.ws_url("a"), run_id, api.alice) as first:
            assert await until(lambda: first.n_samples >= 100, timeout_s=30), describe(first, "a")
            async with (
                RunWatcher(lab_cluster.ws_url("c"), run_id, api.alice) as late_c,
                RunWatcher(lab_cluster.ws_url("a"), run_id, api.alice) as late_a,
            ):
                mid_run = first.end is None
                await until(lambda: late_a.end is not None, timeout_s=30)
                await until(
                    lambda: late_c.end is not None, timeout_s=30, settled=lambda: bool(late_a.end)
                )
        return late_a, late_c, mid_run

    try:
        _online(api, s02)
        late_a, late_c, mid_run = asyncio.run(watch())
    finally:
        agents.stop()
    assert mid_run, "the late viewers joined after the run ended"
    data = api.data("c", late_c.run_id)
    assert data["n_samples"] == 300
    for viewer, where in ((late_a, "a (the agent's process)"), (late_c, "c")):
        assert viewer.texts and viewer.texts[0].get("status") == "running", describe(viewer, where)
        expect_whole_run(viewer, data, where)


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
        _online(api, station_id)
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
        _online(api, s05)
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


def test_the_wall_on_any_process_shows_samples_of_runs_on_every_process(
    lab_cluster: Cluster, api: LabApi
) -> None:
    """S07's agent is on a, S08's on b, each running a 3 s run: the lab wall on c gets samples
    of both from t = 0 (20 per second of run time); the wall on a gets those of S07."""
    ids = lab_cluster.lab.station_ids
    on_a = Agents(lab_cluster.ws_url("a"), [_station(lab_cluster, "S07")])
    on_b = Agents(lab_cluster.ws_url("b"), [_station(lab_cluster, "S08")])

    async def watch() -> tuple[WallWatcher, WallWatcher, int, int]:
        async with (
            WallWatcher(lab_cluster.ws_url("c"), api.teacher) as wall_c,
            WallWatcher(lab_cluster.ws_url("a"), api.teacher) as wall_a,
        ):
            assert await until(lambda: bool(wall_c.texts and wall_a.texts), timeout_s=20)
            r07 = await asyncio.to_thread(api.submit, "c", {**RUN_3S, "station_id": ids["S07"]})
            r08 = await asyncio.to_thread(api.submit, "c", {**RUN_3S, "station_id": ids["S08"]})
            async with (
                RunWatcher(lab_cluster.ws_url("a"), r07["id"], api.alice) as end07,
                RunWatcher(lab_cluster.ws_url("b"), r08["id"], api.alice) as end08,
            ):

                def both_seen() -> bool:
                    return all(len(wall_c.points(r["id"])) >= 20 for r in (r07, r08))

                def both_over() -> bool:
                    return end07.end is not None and end08.end is not None

                await until(lambda: len(wall_a.points(r07["id"])) >= 20, timeout_s=30)
                await until(both_seen, timeout_s=30, settled=both_over)
                await until(both_over, timeout_s=30)
            return wall_c, wall_a, r07["id"], r08["id"]

    try:
        _online(api, ids["S07"])
        _online(api, ids["S08"])
        wall_c, wall_a, r07, r08 = asyncio.run(watch())
    finally:
        on_a.stop()
        on_b.stop()
    assert wall_c.saw_running("S07") and wall_c.saw_running("S08"), "c's tiles never busy"
    for wall, run_id, where in ((wall_a, r07, "a"), (wall_c, r07, "c"), (wall_c, r08, "c")):
        got = wall.points(run_id)
        assert got.shape[0] >= 20, f"the wall on {where}: {got.shape[0]} points of run {run_id}"
        assert got[0, 0] == 0.0, f"the wall on {where} starts run {run_id} at t = {got[0, 0]}"
        np.testing.assert_allclose(np.diff(got[:, 0]), 0.05, atol=1e-6)


def test_the_twin_limit_holds_across_processes(lab_cluster: Cluster, api: LabApi) -> None:
    """With one twin at a time, four twin runs submitted on a, b, c and a run one after the
    other: never two running at once, and each starts after the one before finished."""
    body = {**PULSE_RUN, "duration_s": 1.5, "simulate": True}
    body["station_id"] = lab_cluster.lab.station_ids["S06"]
    ids = [api.submit(on, body)["id"] for on in ("a", "b", "c", "a")]
    at_once: list[list[int]] = []

    def all_over() -> bool:
        runs = api.runs("b", ids)
        running = [i for i, r in runs.items() if r["status"] == "running"]
        if len(running) > 1:
            at_once.append(running)
        return all(r["status"] in FINAL for r in runs.values())

    over = wait_until(all_over, timeout_s=60)
    runs = api.runs("c", ids)
    assert over, f"twin runs still going: {[(i, r['status']) for i, r in runs.items()]}"
    assert [runs[i]["status"] for i in ids] == ["completed"] * 4
    assert not at_once, f"twin runs running at the same time: {at_once[:5]}"
    spans = sorted((runs[i]["started_at"], runs[i]["finished_at"]) for i in ids)
    for (_, end), (start, _) in itertools.pairwise(spans):
        assert start >= end, f"overlapping twin runs: {spans}"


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
            _online(api, s09, "b")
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
            stations = [_station(lab_cluster, "S10")]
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


def test_the_stations_socket_on_any_process_hears_a_station_on_another(
    lab_cluster: Cluster, api: LabApi
) -> None:
    """A ``/ws/stations`` viewer on c hears ``stations.changed`` when S11's agent connects to a
    and when it leaves, and the API on c then shows S11 idle, then offline."""
    s11 = lab_cluster.lab.station_ids["S11"]
    token = api.alice["Authorization"].split()[1]
    url = f"{lab_cluster.ws_url('c')}/ws/stations?token={token}"

    def heard_until(ws: ClientConnection, status: str) -> list[str]:
        """Messages until one arrives with S11 showing ``status`` on c."""
        heard: list[str] = []
        deadline = time.monotonic() + 60
        while not heard or api.station("c", s11)["status"] != status:
            heard.append(json.loads(ws.recv(timeout=max(0.1, deadline - time.monotonic())))["type"])
        return heard

    with sync_connect(url) as ws:
        agents = Agents(lab_cluster.ws_url("a"), [_station(lab_cluster, "S11")])
        try:
            online = heard_until(ws, "idle")
        finally:
            agents.stop()
        offline = heard_until(ws, "offline")
    assert set(online) == set(offline) == {"stations.changed"}
