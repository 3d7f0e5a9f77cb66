"""Three ``nxtlab serve`` processes on one database and one Redis act as one lab: live data.

One cluster (processes a, b, c; ``conftest.lab_cluster``) serves the tests of this module and of
``test_three_processes_control``; each test has stations of its own, with real agents (simulated
motors, the real protocol over real websockets) connected to the process it chooses. Here: every
sample of a run on a viewer of any process, live and as a late joiner, a wall and a stations
socket that show every station, one twin at a time in the lab. Where it applies, a test checks
the same on the agent's own process first, so a failure names the part that crosses processes.
"""

from __future__ import annotations

import asyncio
import itertools
import json
import time

import numpy as np
import pytest
from websockets.sync.client import ClientConnection
from websockets.sync.client import connect as sync_connect

from tests.cluster.shared import (
    FINAL,
    RUN_2S,
    RUN_3S,
    online,
    station,
)
from tests.support.cluster import Cluster, LabApi, wait_until
from tests.support.factories import PULSE_RUN
from tests.support.live import Agents
from tests.support.watchers import RunWatcher, WallWatcher, describe, expect_whole_run, until

# Starting three servers is mostly imports: on a busy 2-core machine it alone may take a minute.
pytestmark = pytest.mark.timeout(300)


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
                Agents, lab_cluster.ws_url("a"), [station(lab_cluster, "S01")]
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
    agents = Agents(lab_cluster.ws_url("a"), [station(lab_cluster, "S02")])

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
        online(api, s02)
        late_a, late_c, mid_run = asyncio.run(watch())
    finally:
        agents.stop()
    assert mid_run, "the late viewers joined after the run ended"
    data = api.data("c", late_c.run_id)
    assert data["n_samples"] == 300
    for viewer, where in ((late_a, "a (the agent's process)"), (late_c, "c")):
        assert viewer.texts and viewer.texts[0].get("status") == "running", describe(viewer, where)
        expect_whole_run(viewer, data, where)


def test_the_wall_on_any_process_shows_samples_of_runs_on_every_process(
    lab_cluster: Cluster, api: LabApi
) -> None:
    """S07's agent is on a, S08's on b, each running a 3 s run: the lab wall on c gets samples
    of both from t = 0 (20 per second of run time); the wall on a gets those of S07."""
    ids = lab_cluster.lab.station_ids
    on_a = Agents(lab_cluster.ws_url("a"), [station(lab_cluster, "S07")])
    on_b = Agents(lab_cluster.ws_url("b"), [station(lab_cluster, "S08")])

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
        online(api, ids["S07"])
        online(api, ids["S08"])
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
        agents = Agents(lab_cluster.ws_url("a"), [station(lab_cluster, "S11")])
        try:
            online = heard_until(ws, "idle")
        finally:
            agents.stop()
        offline = heard_until(ws, "offline")
    assert set(online) == set(offline) == {"stations.changed"}
