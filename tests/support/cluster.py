"""Several ``nxtlab serve`` processes acting as one lab: one PostgreSQL database, one Redis.

Each process is a real ``nxtlab serve`` (:mod:`tests.support.server_process`) with
``NXTLAB_SERVER_ID`` set to its name (``a``, ``b``, ``c``), the same database, the same Redis
and one key prefix (``NXTLAB_REDIS_URL``, ``NXTLAB_REDIS_PREFIX``). The lab's rows are made
through the services before the processes start (:func:`seed_lab`); everything after goes
through the REST API and the websockets, as users and agents reach a lab behind a load balancer.
"""

from __future__ import annotations

import contextlib
import signal
import time
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx

from app.core.db import make_engine, make_sessionmaker
from tests.support.api import bearer
from tests.support.factories import Lab, make_lab
from tests.support.patience import patient
from tests.support.server_process import ServerProcess, serve_process, server_env

SERVER_IDS = ("a", "b", "c")
GRACE_S = 10.0
"""How long [s] something that follows an outcome already seen (a viewer's ``end`` after the
run is stored, a wall's samples while its run is running) may lag it before a test gives up:
far more than it needs on a loaded machine, yet short enough that a test of a missing feature
fails within seconds rather than minutes."""
POLL_S = 0.05

CLUSTER_ENV = {
    "NXTLAB_DISPATCH_INTERVAL_S": "0.2",
    "NXTLAB_AGENT_HEARTBEAT_S": "0.5",
}
"""What every process of a test cluster gets besides :func:`server_env` (as ``settings_for``)."""


def seed_lab(database_url: str, *, n_stations: int) -> Lab:
    """make_lab's people and ``n_stations`` stations (S01, S02, …) in a migrated database."""
    engine = make_engine(database_url)
    try:
        with make_sessionmaker(engine)() as db:
            return make_lab(db, n_stations=n_stations)
    finally:
        engine.dispose()


@dataclass
class Cluster:
    """The running processes by server id, their logs, and the lab they serve."""

    servers: dict[str, ServerProcess]
    logs: dict[str, Path]
    lab: Lab
    killed: set[str] = field(default_factory=set)

    def base_url(self, name: str) -> str:
        """``http://127.0.0.1:PORT`` of process ``name``."""
        return self.servers[name].base_url

    def ws_url(self, name: str) -> str:
        """``ws://127.0.0.1:PORT`` of process ``name``."""
        return self.servers[name].ws_url

    @property
    def alive(self) -> list[str]:
        """The processes not killed, in name order."""
        return [name for name in self.servers if name not in self.killed]

    def health(self, name: str) -> tuple[int, dict[str, Any]]:
        """``GET /healthz`` of process ``name``: status code and body."""
        reply = httpx.get(f"{self.base_url(name)}/healthz", timeout=10)
        body: dict[str, Any] = reply.json()
        return reply.status_code, body

    def leaders(self) -> list[str]:
        """The live processes whose ``/healthz`` says they run the dispatcher."""
        return [name for name in self.alive if self.health(name)[1].get("dispatcher") is True]

    def kill(self, name: str) -> None:
        """SIGKILL process ``name`` (no shutdown of any kind) and reap it."""
        process = self.servers[name].process
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=patient(10))
        self.killed.add(name)

    def log_sizes(self) -> dict[str, int]:
        """How long each process's log is now (to show what a test added to it)."""
        return {name: path.stat().st_size for name, path in self.logs.items()}

    def logs_since(self, sizes: dict[str, int]) -> str:
        """What each process logged after ``sizes`` (the last 6,000 characters of each)."""
        parts = []
        for name, path in self.logs.items():
            with path.open("rb") as log:
                log.seek(sizes.get(name, 0))
                text = log.read().decode(errors="replace").strip()
            if text:
                parts.append(f"--- nxtlab serve {name} ---\n{text[-6000:]}")
        return "\n".join(parts)


@contextmanager
def running_cluster(
    database_url: str,
    lab: Lab,
    folder: Path,
    *,
    redis_url: str,
    redis_prefix: str,
    names: tuple[str, ...] = SERVER_IDS,
    env: dict[str, str] | None = None,
) -> Iterator[Cluster]:
    """Start one ``nxtlab serve`` per name on ``database_url`` and ``redis_url``; stop them all
    (SIGTERM, then SIGKILL) when the block ends."""
    common = {
        **CLUSTER_ENV,
        "NXTLAB_REDIS_URL": redis_url,
        "NXTLAB_REDIS_PREFIX": redis_prefix,
        **(env or {}),
    }
    logs = {name: folder / f"server-{name}.log" for name in names}
    managers = {}
    for name in names:
        var_dir = folder / f"var-{name}"
        var_dir.mkdir(parents=True, exist_ok=True)
        process_env = server_env(database_url, var_dir, NXTLAB_SERVER_ID=name, **common)
        managers[name] = serve_process(process_env, logs[name])
    with contextlib.ExitStack() as stack:
        servers = _start_together(managers, stack)
        yield Cluster(servers, logs, lab)


def _start_together(
    managers: Mapping[str, contextlib.AbstractContextManager[ServerProcess]],
    stack: contextlib.ExitStack,
) -> dict[str, ServerProcess]:
    """Enter every ``serve_process`` at once (each start is mostly imports: on a busy machine
    tens of seconds), each one's exit on ``stack``; the first failure is raised after all."""
    servers: dict[str, ServerProcess] = {}
    failures: list[BaseException] = []
    with ThreadPoolExecutor(len(managers), thread_name_prefix="cluster-start") as pool:
        futures = {name: pool.submit(m.__enter__) for name, m in managers.items()}
        for name, future in futures.items():
            try:
                servers[name] = future.result()
            except BaseException as err:  # re-raised below, once every start has ended
                failures.append(err)
            else:
                stack.push(managers[name])
    if failures:
        raise failures[0]
    return servers


class LabApi:
    """The REST calls of a student (alice, team A) and the instructor, on any process."""

    def __init__(self, cluster: Cluster) -> None:
        self.cluster = cluster
        first = cluster.base_url(cluster.alive[0])
        self.alice = bearer(first, "alice", "pw-alice")
        self.teacher = bearer(first, "instructor", "instructor")

    def _url(self, on: str, path: str) -> str:
        return f"{self.cluster.base_url(on)}/api/v1/{path}"

    def submit(self, on: str, body: dict[str, Any]) -> dict[str, Any]:
        """``POST /runs`` on process ``on`` as alice; the created run (fails the test if not)."""
        reply = httpx.post(self._url(on, "runs"), json=body, headers=self.alice, timeout=30)
        assert reply.status_code == 201, reply.text
        run: dict[str, Any] = reply.json()
        return run

    def run(self, on: str, run_id: int) -> dict[str, Any]:
        """``GET /runs/{run_id}`` on process ``on``."""
        reply = httpx.get(self._url(on, f"runs/{run_id}"), headers=self.alice, timeout=30)
        assert reply.status_code == 200, reply.text
        run: dict[str, Any] = reply.json()
        return run

    def runs(self, on: str, run_ids: list[int]) -> dict[int, dict[str, Any]]:
        """The runs ``run_ids`` (alice's newest 200) from one listing on process ``on``."""
        url = self._url(on, "runs?limit=200")
        reply = httpx.get(url, headers=self.alice, timeout=30)
        assert reply.status_code == 200, reply.text
        wanted = set(run_ids)
        return {run["id"]: run for run in reply.json() if run["id"] in wanted}

    def wait_run(
        self,
        on: str,
        run_id: int,
        wanted: set[str],
        timeout_s: float = 30.0,
        *,
        settled: Callable[[], bool] | None = None,
    ) -> dict[str, Any]:
        """Poll the run on process ``on`` until its status is in ``wanted`` (giving up as
        :func:`wait_until` does); the run then, or as it was when the wait gave up (the
        caller's assertion says what was wrong)."""
        last: list[dict[str, Any]] = []

        def reached() -> bool:
            last[:] = [self.run(on, run_id)]
            return last[0]["status"] in wanted

        wait_until(reached, timeout_s=timeout_s, settled=settled)
        return last[0]

    def cancel(self, on: str, run_id: int) -> httpx.Response:
        """``POST /runs/{run_id}/cancel`` on process ``on`` as alice."""
        return httpx.post(self._url(on, f"runs/{run_id}/cancel"), headers=self.alice, timeout=30)

    def act(self, on: str, station_id: int, action: str) -> httpx.Response:
        """``POST /stations/{station_id}/{action}`` (abort, identify, …) on ``on`` as staff."""
        url = self._url(on, f"stations/{station_id}/{action}")
        return httpx.post(url, headers=self.teacher, timeout=30)

    def station(self, on: str, station_id: int) -> dict[str, Any]:
        """``GET /stations/{station_id}`` on process ``on``."""
        url = self._url(on, f"stations/{station_id}")
        reply = httpx.get(url, headers=self.teacher, timeout=30)
        assert reply.status_code == 200, reply.text
        station: dict[str, Any] = reply.json()
        return station

    def data(self, on: str, run_id: int) -> dict[str, Any]:
        """The run's stored samples as JSON (``GET /runs/{id}/data?format=json``) from ``on``."""
        url = self._url(on, f"runs/{run_id}/data?format=json")
        reply = httpx.get(url, headers=self.alice, timeout=30)
        assert reply.status_code == 200, reply.text
        data: dict[str, Any] = reply.json()
        return data


def wait_until(
    condition: Callable[[], bool],
    *,
    timeout_s: float,
    settled: Callable[[], bool] | None = None,
) -> bool:
    """Poll ``condition`` until it holds; whether it did. Gives up at ``patient(timeout_s)``, or
    :data:`GRACE_S` after ``settled`` (what the awaited thing follows) was first seen true."""
    deadline = time.monotonic() + patient(timeout_s)
    settled_at: float | None = None
    while not condition():
        now = time.monotonic()
        if settled_at is None and settled is not None and settled():
            settled_at = now
        if now > deadline or (settled_at is not None and now > settled_at + GRACE_S):
            return condition()
        time.sleep(POLL_S)
    return True
