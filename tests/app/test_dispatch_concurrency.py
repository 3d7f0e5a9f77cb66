"""Dispatch under load: two servers on one PostgreSQL database and one Redis (several processes
need both), four agents, sixteen clients submitting and cancelling at once on either server.
No station runs two runs, no run runs twice."""

from __future__ import annotations

import asyncio
import itertools
import random
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import ExitStack
from dataclasses import dataclass, field
from datetime import datetime

import httpx
import pytest

from app.core.db import make_engine, make_sessionmaker
from hardware.control.spec import RunSpec
from hardware.station.agent import StationConfig
from hardware.station.device import BatchCallback, DeviceInfo, RunResult
from hardware.station.sim_device import SimDevice
from tests.support.api import bearer, wait_for_run
from tests.support.factories import PULSE_RUN, make_lab
from tests.support.live import Agents, LiveServer, serve, settings_for, wait_online
from tests.support.patience import patient
from tests.support.redis_keys import redis_url

FINAL = {"completed", "failed", "cancelled", "interrupted"}
STUDENTS = ("alice", "bob", "carol", "dave")


@dataclass
class Recorder:
    """What the devices really executed, seen from the agents' side."""

    lock: threading.Lock = field(default_factory=threading.Lock)
    busy: dict[str, int] = field(default_factory=dict)
    executed: list[int] = field(default_factory=list)
    overlaps: list[tuple[str, int, int]] = field(default_factory=list)


class RecordingDevice:
    """A simulated motor that notes every run it executes, and any run begun while busy."""

    def __init__(self, name: str, recorder: Recorder) -> None:
        self.name, self.recorder = name, recorder
        self.inner = SimDevice(name=name, realtime=True)

    def info(self) -> DeviceInfo:
        """The simulator's identity."""
        return self.inner.info()

    async def run(
        self, spec: RunSpec, run_id: int, on_batch: BatchCallback, cancel_event: asyncio.Event
    ) -> RunResult:
        """Execute on the simulator, recording the run id and any overlap."""
        with self.recorder.lock:
            if self.name in self.recorder.busy:
                self.recorder.overlaps.append((self.name, self.recorder.busy[self.name], run_id))
            self.recorder.busy[self.name] = run_id
            self.recorder.executed.append(run_id)
        try:
            return await self.inner.run(spec, run_id, on_batch, cancel_event)
        finally:
            with self.recorder.lock:
                self.recorder.busy.pop(self.name, None)

    async def safe_stop(self) -> None:
        """Stop the simulated motor."""
        await self.inner.safe_stop()


@pytest.fixture
def two_servers(
    postgres_url: str, redis_prefix: str
) -> Iterator[tuple[list[LiveServer], Recorder]]:
    """Two servers on one fresh database and Redis, two recorded agents connected to each."""
    engine = make_engine(postgres_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db, n_stations=4)
    engine.dispose()
    recorder = Recorder()
    settings = settings_for(
        postgres_url, team_queue_quota=200, redis_url=redis_url(), redis_prefix=redis_prefix
    )
    with ExitStack() as stack:
        servers = [stack.enter_context(serve(settings)) for _ in range(2)]
        for i, server in enumerate(servers):
            names = list(lab.station_tokens)[2 * i : 2 * i + 2]
            configs = [
                StationConfig(
                    token=lab.station_tokens[n],
                    name=n,
                    device_factory=lambda n=n: RecordingDevice(n, recorder),  # type: ignore[misc]
                )
                for n in names
            ]
            agents = Agents(server.ws_url, configs)
            stack.callback(agents.stop)
            wait_online(server, 2)
        yield servers, recorder


def _client(
    servers: list[LiveServer], n: int, headers: dict[str, str], station_ids: list[int | None]
) -> list[int]:
    """One student's three submissions to alternating servers; some cancelled at once or soon."""
    rng = random.Random(n)
    ids = []
    for k in range(3):
        server = servers[(n + k) % 2]
        body = {**PULSE_RUN, "duration_s": 0.3, "station_id": rng.choice(station_ids)}
        reply = httpx.post(
            f"{server.base_url}/api/v1/runs", json=body, headers=headers, timeout=patient(30)
        )
        assert reply.status_code == 201, reply.text
        ids.append(reply.json()["id"])
        if rng.random() < 0.35:
            time.sleep(rng.uniform(0, 0.5))
            other = servers[(n + k + 1) % 2]
            cancel = f"{other.base_url}/api/v1/runs/{ids[-1]}/cancel"
            httpx.post(cancel, headers=headers, timeout=patient(30))
    return ids


def test_no_station_runs_two_runs_and_no_run_runs_twice(
    two_servers: tuple[list[LiveServer], Recorder],
) -> None:
    """48 runs, about a third cancelled while queued, assigned or running: every run ends, each
    station's runs never overlap, and no run was executed twice."""
    servers, recorder = two_servers
    base = servers[0].base_url
    staff = bearer(base, "instructor", "instructor")
    stations = httpx.get(f"{base}/api/v1/stations", headers=staff).json()
    choices: list[int | None] = [None, None, None, *(s["id"] for s in stations)]
    tokens = {name: bearer(base, name, f"pw-{name}") for name in STUDENTS}

    def client(n: int) -> list[int]:
        return _client(servers, n, tokens[STUDENTS[n % len(STUDENTS)]], choices)

    with ThreadPoolExecutor(16) as pool:
        ids = list(itertools.chain(*pool.map(client, range(16))))
    runs = [wait_for_run(base, staff, i, FINAL, 60) for i in ids]
    assert {r["status"] for r in runs} <= {"completed", "cancelled"}
    assert len({r["id"] for r in runs}) == 48
    assert recorder.overlaps == []
    assert len(recorder.executed) == len(set(recorder.executed)), "a run was executed twice"
    completed = {r["id"] for r in runs if r["status"] == "completed"}
    assert completed <= set(recorder.executed)
    assert len(completed) > 20
    by_station: dict[int, list[tuple[datetime, datetime]]] = {}
    for run in runs:
        if run["started_at"] is not None and run["finished_at"] is not None:
            span = (
                datetime.fromisoformat(run["started_at"]),
                datetime.fromisoformat(run["finished_at"]),
            )
            by_station.setdefault(run["station_id"], []).append(span)
    for spans in by_station.values():
        spans.sort()
        for (_, end), (start, _) in itertools.pairwise(spans):
            assert start >= end, f"overlapping runs on one station: {spans}"
