"""The dispatcher's leader killed mid-backlog: another process takes over, nothing is lost.

Three processes, three stations, each station's agent behind a balancer of its own
(:class:`~tests.support.forwarder.Forwarder`) pointed at a different process. Twelve runs are
queued, then the agents connect; when some runs are done and more wait, the leader
(``/healthz`` ``dispatcher`` true) gets SIGKILL and the balancers send new connections to the
survivors. Every run must end completed exactly once: stored whole, executed once by the
agents, and no station left stuck.
"""

from __future__ import annotations

import collections
import itertools
import time
from collections.abc import Iterator
from contextlib import ExitStack
from pathlib import Path

import numpy as np
import pytest

from tests.support.cluster import Cluster, LabApi, running_cluster, seed_lab, wait_until
from tests.support.factories import PULSE_RUN
from tests.support.forwarder import Forwarder
from tests.support.live import Agents
from tests.support.recording_device import recording_station
from tests.support.redis_keys import redis_url

pytestmark = pytest.mark.timeout(300)  # three servers start (imports) in up to a minute

RUN = {**PULSE_RUN, "duration_s": 1.5}  # 150 samples at 10 ms
N_RUNS = 12
DONE = {"completed", "failed", "cancelled"}
"""Final statuses; "interrupted" may still be followed by a resume, so it is not waited for."""
HOMES = {"S01": "a", "S02": "b", "S03": "c"}


@pytest.fixture
def failover_cluster(postgres_url: str, redis_prefix: str, tmp_path: Path) -> Iterator[Cluster]:
    """Processes a, b, c on a fresh database with stations S01, S02, S03."""
    lab = seed_lab(postgres_url, n_stations=3)
    with running_cluster(
        postgres_url, lab, tmp_path, redis_url=redis_url(), redis_prefix=redis_prefix
    ) as cluster:
        yield cluster


def _the_leader(cluster: Cluster) -> str:
    """The one live process whose ``/healthz`` says it runs the dispatcher (fails otherwise)."""
    assert wait_until(lambda: bool(cluster.leaders()), timeout_s=20), "no process leads"
    health = {name: cluster.health(name)[1].get("dispatcher") for name in cluster.alive}
    leaders = [name for name, leads in health.items() if leads is True]
    assert len(leaders) == 1, f"not exactly one dispatcher leader: /healthz dispatcher {health}"
    return leaders[0]


def test_the_leader_killed_mid_backlog(failover_cluster: Cluster) -> None:
    """SIGKILL the leader with runs done and runs waiting: one survivor leads, all twelve runs
    complete exactly once with their whole logs, the stations end idle and take new runs."""
    cluster = failover_cluster
    api = LabApi(cluster)
    executed: list[int] = []
    finished: list[int] = []
    with ExitStack() as stack:
        balancers = {
            name: stack.enter_context(Forwarder(cluster.servers[home].port))
            for name, home in HOMES.items()
        }
        stations = [
            recording_station(
                cluster.lab.station_tokens[name], name, executed, finished, backoff_initial_s=0.2
            )[0]
            for name in HOMES
        ]
        leader = _the_leader(cluster)
        survivors = [name for name in cluster.alive if name != leader]
        # The backlog is queued before any station is online: submissions slower than the
        # stations (a busy machine) would otherwise never let one build up.
        submit_on = itertools.islice(itertools.cycle("abc"), N_RUNS)
        ids = [api.submit(on, RUN)["id"] for on in submit_on]
        agents = [Agents(balancers[s.name].ws_url, [s]) for s in stations]
        for running in agents:
            stack.callback(running.stop)

        statuses: list[str] = []

        def mid_backlog() -> bool:
            statuses[:] = [run["status"] for run in api.runs(survivors[0], ids).values()]
            return statuses.count("completed") >= 3 and statuses.count("queued") >= 3

        assert wait_until(mid_backlog, timeout_s=60), f"the backlog never got going: {statuses}"
        for name, home in HOMES.items():  # the balancer stops sending anyone to the leader
            if home == leader:
                balancers[name].retarget(cluster.servers[survivors[0]].port)
        killed_at = time.monotonic()
        cluster.kill(leader)
        took_over = wait_until(lambda: len(cluster.leaders()) == 1, timeout_s=30)
        print(f"a new leader said so {time.monotonic() - killed_at:.3f} s after the kill")
        assert took_over, f"no survivor took over: {cluster.leaders()}"

        def all_done() -> bool:
            return all(r["status"] in DONE for r in api.runs(survivors[0], ids).values())

        wait_until(all_done, timeout_s=60, settled=lambda: set(ids) <= set(finished))
        runs = api.runs(survivors[1], ids)
        states = {n: api.station(survivors[0], sid) for n, sid in cluster.lab.station_ids.items()}
        follow_ups = [
            api.submit(survivors[i % 2], {**RUN, "station_id": sid})["id"]
            for i, sid in enumerate(cluster.lab.station_ids.values())
        ]

        def some_follow_up_ran() -> bool:
            return bool(set(follow_ups) & set(finished))

        after = [
            api.wait_run(survivors[0], run_id, DONE, settled=some_follow_up_ran)
            for run_id in follow_ups
        ]
    assert [runs[i]["status"] for i in ids] == ["completed"] * N_RUNS, {
        i: (runs[i]["status"], runs[i]["status_reason"]) for i in ids
    }
    twice = [run_id for run_id, n in collections.Counter(executed).items() if n > 1]
    assert not twice, f"runs executed more than once by the stations: {twice}"
    assert sorted(set(executed) & set(ids)) == sorted(ids)
    for run_id in ids:
        data = api.data(survivors[0], run_id)
        assert (data["complete"], data["n_samples"]) == (True, 150), f"run {run_id}"
        np.testing.assert_allclose(data["data"]["t_s"], np.arange(150) * 0.01, atol=1e-9)
    stuck = {n: (s["status"], s["current_run_id"]) for n, s in states.items()}
    assert stuck == {name: ("idle", None) for name in HOMES}
    assert [run["status"] for run in after] == ["completed"] * len(HOMES), after
