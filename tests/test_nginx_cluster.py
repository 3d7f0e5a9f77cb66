"""deploy/nginx/nxtlab-cluster.conf, docker-compose.yml's nginx: the single-process site with three
upstreams, run in Debian's nginx in front of three ``nxtlab serve`` processes that share one
PostgreSQL database and one Redis prefix."""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest
from websockets.asyncio.client import connect
from websockets.typing import Origin

from app.core.db import make_engine, make_sessionmaker
from tests.support import databases, redis_keys
from tests.support.factories import make_lab
from tests.support.forms import log_in, session_cookie
from tests.support.live import OnLocalhost
from tests.support.nginx import (
    SITES,
    Request,
    access_log,
    require_nginx,
    run_nginx,
    upstream_block,
    upstream_servers,
)
from tests.support.patience import patient
from tests.support.server_process import ServerProcess, serve_processes, server_env

CLUSTER = SITES / "nxtlab-cluster.conf"


@dataclass(frozen=True)
class Cluster(OnLocalhost):
    """nginx on ``port`` in front of ``servers``; its logs in ``directory``."""

    port: int
    directory: Path
    servers: list[ServerProcess]

    @property
    def upstreams(self) -> set[str]:
        """The servers' addresses as nginx's access log names them."""
        return {f"127.0.0.1:{server.port}" for server in self.servers}

    def logged(self, path: str, count: int) -> list[Request]:
        """The last ``count`` requests for ``path`` nginx logged, once it has logged them."""
        deadline = time.monotonic() + patient(10)
        while time.monotonic() < deadline:
            found = [r for r in access_log(self.directory) if r.path == path]
            if len(found) >= count:
                return found[-count:]
            time.sleep(0.05)
        raise AssertionError(f"nginx logged {len(found)} requests for {path}, not {count}")


def _small_lab(url: str) -> None:
    engine = make_engine(url)
    with make_sessionmaker(engine)() as db:
        make_lab(db)
    engine.dispose()


@pytest.fixture(scope="module")
def cluster(
    postgres_factory: databases.PostgresFactory | None, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Cluster]:
    """The small lab on a fresh PostgreSQL database, three servers on it and one Redis prefix,
    nginx with the cluster site in front of them (its upstream's names moved to their ports)."""
    require_nginx()
    if postgres_factory is None:
        pytest.skip(f"PostgreSQL not configured ({databases.POSTGRES_ENV})")
    folder = tmp_path_factory.mktemp("cluster")
    with ExitStack() as stack:
        url = postgres_factory.new()
        stack.callback(postgres_factory.release, url)
        _small_lab(url)
        prefix = stack.enter_context(contextmanager(redis_keys.key_prefix)())
        redis = {"NXTLAB_REDIS_URL": redis_keys.redis_url(), "NXTLAB_REDIS_PREFIX": prefix}
        env = server_env(url, folder, **redis)
        names = upstream_servers(CLUSTER.read_text())
        logs = [folder / f"{name}.log" for name in names]
        servers = stack.enter_context(serve_processes(env, logs))
        upstreams = dict(zip(names, (s.port for s in servers), strict=True))
        (folder / "nginx").mkdir()
        port = stack.enter_context(run_nginx(folder / "nginx", CLUSTER, upstreams))
        yield Cluster(port, folder / "nginx", servers)


def test_the_cluster_site_is_the_single_site_but_for_its_upstream() -> None:
    """Both sites proxy alike (websockets, timeouts, buffering, body size): only the upstream
    block differs, and the cluster's has three servers."""
    single, cluster = (SITES / "nxtlab.conf").read_text(), CLUSTER.read_text()
    outside = [site.replace(upstream_block(site), "") for site in (single, cluster)]
    assert outside[0] == outside[1]
    assert len(upstream_servers(cluster)) == 3


def test_requests_go_to_every_server_and_a_login_holds_on_all(cluster: Cluster) -> None:
    """A form login and then API calls with its cookie, through nginx: the calls are spread over
    the three servers, and each honours the session another one made."""
    with httpx.Client(base_url=cluster.base_url, timeout=patient(10)) as client:
        log_in(client, "instructor", "instructor")
        replies = [client.get("/api/v1/stations") for _ in cluster.servers]
        health = [client.get("/healthz") for _ in cluster.servers]
    for reply in replies:
        assert reply.status_code == 200, reply.text
        assert sorted(s["name"] for s in reply.json()) == ["S01", "S02"]
    assert all(h.json()["bus"] == {"kind": "redis", "ok": True} for h in health)
    for path in ("/api/v1/stations", "/healthz"):
        assert {r.upstream for r in cluster.logged(path, len(cluster.servers))} == cluster.upstreams


async def _first_message(cluster: Cluster, cookie: dict[str, str]) -> Any:
    """The first message of a lab wall page's websocket (``/ws/lab``) through nginx."""
    url, origin = f"{cluster.ws_url}/ws/lab", Origin(cluster.base_url)
    async with connect(url, origin=origin, additional_headers=cookie, compression=None) as ws:
        return json.loads(await ws.recv())


def test_websockets_upgrade_through_nginx_on_every_server(cluster: Cluster) -> None:
    """The lab wall's websocket, opened once per server through nginx with one login's cookie
    and the page's Origin: each is upgraded (101) by another server and gets the snapshot."""
    cookie = session_cookie(cluster.base_url, "instructor", "instructor")
    messages = [
        asyncio.run(asyncio.wait_for(_first_message(cluster, cookie), patient(30)))
        for _ in cluster.servers
    ]
    for message in messages:
        assert message["type"] == "stations"
        assert sorted(s["name"] for s in message["stations"]) == ["S01", "S02"]
    upgrades = cluster.logged("/ws/lab", len(cluster.servers))
    assert {r.status for r in upgrades} == {101}
    assert {r.upstream for r in upgrades} == cluster.upstreams
