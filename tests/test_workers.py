"""``nxtlab serve --workers N``: refused without PostgreSQL and Redis, else N processes on one
port that answer and stop together."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import psutil
import pytest

from tests.support.live import free_port
from tests.support.patience import patient
from tests.support.redis_keys import redis_url
from tests.support.server_process import ServerProcess, serve_process, server_env

SOME_POSTGRES = "postgresql+psycopg://nxtlab@127.0.0.1:1/nxtlab"  # never reached: refused first


def _serve_two(database_url: str, var_dir: Path) -> subprocess.CompletedProcess[str]:
    """``nxtlab serve --workers 2`` with only the test server's variables (none of this
    environment's ``NXTLAB_*``, which could name a Redis)."""
    inherited = {k: v for k, v in os.environ.items() if not k.startswith("NXTLAB_")}
    return subprocess.run(
        [sys.executable, "-m", "app.cli", "serve", "--workers", "2", "--port", str(free_port())],
        env={**inherited, **server_env(database_url, var_dir)},
        capture_output=True,
        text=True,
        timeout=patient(60),
        check=False,
    )


@pytest.mark.parametrize(
    ("database", "variable"),
    [("sqlite", "NXTLAB_DATABASE_URL=postgresql"), ("postgres", "NXTLAB_REDIS_URL")],
)
def test_several_workers_are_refused_without_postgresql_and_redis(
    database: str, variable: str, tmp_path: Path
) -> None:
    """On SQLite, or on PostgreSQL without Redis, two workers are refused at once: one line on
    stderr naming the variable to set, no traceback, a failing exit code."""
    url = f"sqlite:///{tmp_path / 'lab.db'}" if database == "sqlite" else SOME_POSTGRES
    refused = _serve_two(url, tmp_path)
    assert refused.returncode != 0
    assert refused.stderr.startswith("nxtlab serve --workers 2: several processes ")
    assert variable in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1, refused.stderr
    assert not (tmp_path / "lab.db").exists(), "the refusal came after opening the database"


def _workers(server: ServerProcess) -> list[psutil.Process]:
    """The server's worker processes (multiprocessing's spawned children)."""
    deadline = time.monotonic() + patient(30)
    while time.monotonic() < deadline:
        children = psutil.Process(server.process.pid).children()
        workers = [c for c in children if "spawn_main" in " ".join(c.cmdline())]
        if len(workers) == 2:
            return workers
        time.sleep(0.1)
    raise AssertionError(f"expected 2 workers, found {len(workers)}")


def _answering(workers: list[psutil.Process], port: int) -> set[int]:
    """The workers holding an open client connection on ``port`` now."""
    return {
        worker.pid
        for worker in workers
        for conn in worker.net_connections(kind="tcp")
        if conn.laddr.port == port and conn.status == psutil.CONN_ESTABLISHED
    }


def _health_from_every_worker(server: ServerProcess, workers: list[psutil.Process]) -> None:
    """Ask /healthz on new connections, each kept open, until every worker has answered one."""
    clients: list[httpx.Client] = []
    answered: set[int] = set()
    deadline = time.monotonic() + patient(30)
    try:
        while answered != {w.pid for w in workers} and time.monotonic() < deadline:
            clients.append(httpx.Client(base_url=server.base_url, timeout=patient(10)))
            reply = clients[-1].get("/healthz")
            assert reply.status_code == 200, reply.text
            assert reply.json()["bus"] == {"kind": "redis", "ok": True}
            answered |= _answering(workers, server.port)
    finally:
        for client in clients:
            client.close()
    assert answered == {w.pid for w in workers}, f"{len(clients)} requests, answered by {answered}"


def test_two_workers_answer_and_stop_together_on_sigterm(
    postgres_url: str, redis_prefix: str, tmp_path: Path
) -> None:
    """PostgreSQL and Redis: two worker processes share the port, each answers /healthz; on
    SIGTERM the server exits 0 and leaves no process of its own behind."""
    env = server_env(
        postgres_url, tmp_path, NXTLAB_REDIS_URL=redis_url(), NXTLAB_REDIS_PREFIX=redis_prefix
    )
    with serve_process(env, tmp_path / "server.log", ["--workers", "2"]) as server:
        workers = _workers(server)
        _health_from_every_worker(server, workers)
        descendants = psutil.Process(server.process.pid).children(recursive=True)
        server.process.send_signal(signal.SIGTERM)
        code = server.process.wait(timeout=patient(30))
    _gone, alive = psutil.wait_procs(descendants, timeout=patient(10))
    assert code == 0, (tmp_path / "server.log").read_text()
    assert not [p for p in alive if p.status() != psutil.STATUS_ZOMBIE], alive
