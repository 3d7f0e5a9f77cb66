"""Redis down and back: the processes keep serving and say so, reconnect by themselves and lose
no stored run; a live viewer is told that live data is interrupted instead of left waiting.

Two processes on a Redis of the test's own (:class:`~tests.support.redis_server.RedisServer`),
stopped and started again mid-run. S01's agent is on a, S02's on b. While the bus is down a
run's viewers get ``{"type": "live", "state": "interrupted"}`` (more fields allowed).
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hardware.station.agent import StationConfig
from tests.support.cluster import Cluster, LabApi, running_cluster, seed_lab, wait_until
from tests.support.factories import PULSE_RUN
from tests.support.live import Agents
from tests.support.redis_server import RedisServer
from tests.support.watchers import RunWatcher, describe, expect_whole_run, until

pytestmark = pytest.mark.timeout(300)  # two servers start (imports) in up to a minute

RUN_1S = {**PULSE_RUN, "duration_s": 1.0}  # 100 samples at 10 ms
LONG_RUN = {**PULSE_RUN, "duration_s": 60.0}  # outlasts the outage; cancelled afterwards
DONE = {"completed", "failed", "cancelled"}
PREFIX = "nxtlab-outage:"  # the Redis is the test's own: no other test's keys to avoid


@pytest.fixture
def redis_server(tmp_path: Path) -> Iterator[RedisServer]:
    """A Redis of this test's own, running."""
    with RedisServer(tmp_path) as server:
        yield server


@pytest.fixture
def outage_cluster(
    postgres_url: str, redis_server: RedisServer, tmp_path: Path
) -> Iterator[Cluster]:
    """Processes a and b on a fresh database and the test's Redis; stations S01 and S02."""
    lab = seed_lab(postgres_url, n_stations=2)
    with running_cluster(
        postgres_url,
        lab,
        tmp_path,
        redis_url=redis_server.url,
        redis_prefix=PREFIX,
        names=("a", "b"),
    ) as cluster:
        yield cluster


def _interrupted(message: dict[str, Any]) -> bool:
    return message.get("type") == "live" and message.get("state") == "interrupted"


def _told_or_flowing(viewer: RunWatcher, since: float) -> bool:
    """Not a silent stall: the viewer was told, or live frames kept coming after ``since``."""
    return any(map(_interrupted, viewer.texts)) or len(viewer.frames_after(since)) >= 10


@dataclass
class Outage:
    """What the test saw around the outage (asserted after, the single-process parts first)."""

    health: dict[str, list[tuple[int, dict[str, Any]]]] = field(default_factory=dict)
    served: dict[str, Any] = field(default_factory=dict)
    during_id: int = 0
    on_b_before: bool = False
    b_told: bool = False
    a_not_silent: bool = False
    b_flows_again: bool = False


def _health_all(cluster: Cluster, status: str) -> bool:
    return all(cluster.health(name)[1].get("status") == status for name in cluster.alive)


async def _through_the_outage(
    cluster: Cluster, api: LabApi, redis: RedisServer, run_id: int, before_id: int
) -> tuple[Outage, RunWatcher, RunWatcher]:
    seen = Outage()
    s02 = cluster.lab.station_ids["S02"]
    async with (
        RunWatcher(cluster.ws_url("a"), run_id, api.alice) as on_a,
        RunWatcher(cluster.ws_url("b"), run_id, api.alice) as on_b,
    ):
        assert await until(lambda: on_a.n_samples >= 50, timeout_s=30), describe(on_a, "a")
        seen.on_b_before = await until(
            lambda: on_b.n_samples > 0, timeout_s=30, settled=lambda: True
        )
        stopped_at = time.monotonic()
        await asyncio.to_thread(redis.stop)
        await asyncio.to_thread(wait_until, lambda: _health_all(cluster, "degraded"), timeout_s=30)
        seen.health["down"] = [cluster.health(name) for name in cluster.alive]
        print(f"/healthz degraded everywhere {time.monotonic() - stopped_at:.3f} s after the stop")
        seen.served = await asyncio.to_thread(_served, cluster, api, before_id)
        during = await asyncio.to_thread(api.submit, "a", {**RUN_1S, "station_id": s02})
        seen.during_id = during["id"]
        seen.b_told = await until(
            lambda: any(map(_interrupted, on_b.texts)), timeout_s=30, settled=lambda: True
        )
        seen.a_not_silent = await until(
            lambda: _told_or_flowing(on_a, stopped_at), timeout_s=30, settled=lambda: True
        )
        await asyncio.to_thread(redis.start)
        started_at = time.monotonic()
        await asyncio.to_thread(wait_until, lambda: _health_all(cluster, "ok"), timeout_s=30)
        seen.health["back"] = [cluster.health(name) for name in cluster.alive]
        back_at = time.monotonic()
        print(f"/healthz ok everywhere {back_at - started_at:.3f} s after Redis started again")
        seen.b_flows_again = await until(
            lambda: len(on_b.frames_after(back_at)) >= 5, timeout_s=30, settled=lambda: True
        )
        cancelled = await asyncio.to_thread(api.cancel, "a", run_id)
        assert cancelled.status_code == 200, cancelled.text
        await until(lambda: on_a.end is not None, timeout_s=30)
        await until(lambda: on_b.end is not None, timeout_s=30, settled=lambda: bool(on_a.end))
    return seen, on_a, on_b


def _served(cluster: Cluster, api: LabApi, run_id: int) -> dict[str, Any]:
    """What each process answers about a stored run (status, samples) while Redis is down."""
    return {
        name: (api.run(name, run_id)["status"], api.data(name, run_id)["n_samples"])
        for name in cluster.alive
    }


async def _watch_a_fresh_run(cluster: Cluster, api: LabApi) -> tuple[int, RunWatcher]:
    s01 = cluster.lab.station_ids["S01"]
    run_id = (await asyncio.to_thread(api.submit, "b", {**RUN_1S, "station_id": s01}))["id"]
    async with (
        RunWatcher(cluster.ws_url("a"), run_id, api.alice) as on_a,
        RunWatcher(cluster.ws_url("b"), run_id, api.alice) as on_b,
    ):
        await until(lambda: on_a.end is not None, timeout_s=30)
        await until(lambda: on_b.end is not None, timeout_s=30, settled=lambda: bool(on_a.end))
    return run_id, on_b


def test_redis_down_and_back(outage_cluster: Cluster, redis_server: RedisServer) -> None:
    """Redis stops mid-run: /healthz says "degraded" (bus not ok) on every process, stored runs
    are served, viewers are told live data is interrupted; Redis starts again: /healthz ok, live
    frames flow to the viewer on the other process again, and no run is lost."""
    cluster = outage_cluster
    api = LabApi(cluster)
    ids, tokens = cluster.lab.station_ids, cluster.lab.station_tokens
    on_a = Agents(cluster.ws_url("a"), [StationConfig(token=tokens["S01"], name="S01")])
    on_b = Agents(cluster.ws_url("b"), [StationConfig(token=tokens["S02"], name="S02")])
    try:
        online = wait_until(
            lambda: all(api.station("a", i)["status"] == "idle" for i in ids.values()),
            timeout_s=20,
        )
        assert online, "the stations never came online"
        first = [cluster.health(name) for name in cluster.alive]
        before_id = api.submit("b", {**RUN_1S, "station_id": ids["S01"]})["id"]
        before = api.wait_run("a", before_id, DONE)
        long_id = api.submit("b", {**LONG_RUN, "station_id": ids["S01"]})["id"]
        seen, viewer_a, viewer_b = asyncio.run(
            _through_the_outage(cluster, api, redis_server, long_id, before["id"])
        )
        during = api.wait_run("b", seen.during_id, DONE)
        fresh_id, fresh_b = asyncio.run(_watch_a_fresh_run(cluster, api))
    finally:
        on_a.stop()
        on_b.stop()

    redis_ok = {"status": "ok", "database": True, "bus": {"kind": "redis", "ok": True}}
    assert [(code, {k: body[k] for k in redis_ok}) for code, body in first] == [(200, redis_ok)] * 2
    for code, body in seen.health["down"]:
        assert (code, body["status"], body["database"]) == (200, "degraded", True), body
        assert body["bus"] == {"kind": "redis", "ok": False}, body
    assert seen.served == {"a": ("completed", 100), "b": ("completed", 100)}
    assert [body["status"] for _code, body in seen.health["back"]] == ["ok", "ok"]
    assert (before["status"], api.data("b", before["id"])["n_samples"]) == ("completed", 100)
    assert (during["status"], during["n_samples"]) == ("completed", 100), during
    stopped = api.data("b", long_id)
    assert (stopped["status"], stopped["complete"]) == ("cancelled", True)
    np.testing.assert_allclose(
        stopped["data"]["t_s"], np.arange(stopped["n_samples"]) * 0.01, atol=1e-9
    )
    assert seen.a_not_silent, f"a silent stall on the agent's process: {describe(viewer_a, 'a')}"

    on_b_seen = describe(viewer_b, "b")
    assert seen.on_b_before, f"no live data on b before the outage: {on_b_seen}"
    assert seen.b_told, f"b's viewer was not told live data is interrupted: {on_b_seen}"
    assert seen.b_flows_again, f"no live frames on b after Redis came back: {on_b_seen}"
    assert viewer_b.end is not None and viewer_b.end["status"] == "cancelled", on_b_seen
    expect_whole_run(fresh_b, api.data("a", fresh_id), "b (a run after the outage)")
