"""A real server (uvicorn in a thread, real sockets) and real agents (their own event loop)."""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import itertools
import os
import random
import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import uvicorn
from fastapi import FastAPI

from app.core.settings import Settings
from app.main import create_app
from app.realtime import wsproto
from app.services import services_of
from hardware.station.agent import StationConfig, run_agents
from tests.support.patience import patient

# Each pytest-xdist worker takes its ports from its own block below the kernel's ephemeral range
# (32768–60999 here): no two workers hand out one port, and no outgoing connection is given a
# port that a test is about to (re)bind a server to.
PORT_BASE = 20_000
PORTS_PER_WORKER = 1_000


def _worker_index() -> int:
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")  # "gw3" → 3; no xdist → 0
    return int(worker.removeprefix("gw") or 0) % 12


def _port_cycle() -> Iterator[int]:
    """This worker's block, from a random place in it: another suite on the same machine (a
    developer's beside CI's) walks the same blocks, but not in step."""
    block = range(
        PORT_BASE + _worker_index() * PORTS_PER_WORKER,
        PORT_BASE + (_worker_index() + 1) * PORTS_PER_WORKER,
    )
    start = random.SystemRandom().randrange(len(block))
    return itertools.cycle([*block[start:], *block[:start]])


_next_port = _port_cycle()
_port_lock = threading.Lock()


def free_port() -> int:
    """A TCP port of this worker's block that is free now on 127.0.0.1 (each call a new one,
    until the block wraps around)."""
    with _port_lock:
        for _ in range(PORTS_PER_WORKER):
            port = next(_next_port)
            with socket.socket() as sock:
                try:
                    sock.bind(("127.0.0.1", port))
                except OSError:
                    continue
                return port
    raise RuntimeError(f"no free port in this worker's block of {PORTS_PER_WORKER}")


class OnLocalhost:
    """Something listening on 127.0.0.1 at ``port``: its ``base_url`` (http) and ``ws_url``."""

    port: int

    @property
    def base_url(self) -> str:
        """``http://127.0.0.1:PORT``."""
        return f"http://127.0.0.1:{self.port}"

    @property
    def ws_url(self) -> str:
        """``ws://127.0.0.1:PORT``."""
        return f"ws://127.0.0.1:{self.port}"


@dataclass
class LiveServer(OnLocalhost):
    """A running server in this process (a uvicorn thread)."""

    port: int
    settings: Settings
    server: uvicorn.Server
    app: FastAPI


def settings_for(database_url: str, **overrides: object) -> Settings:
    """Settings for a test server on ``database_url``."""
    values: dict[str, object] = {
        "environment": "test",
        "database_url": database_url,
        "secret_key": "test-secret-key-that-is-long-enough-0123456789",
        "dispatch_interval_s": 0.2,
        "agent_heartbeat_s": 0.5,
        # argon2's minimum cost: the tests check who may log in, not how slowly (the login
        # cost itself is tested by tests/app/test_password_hashing.py).
        "password_hash_time_cost": 1,
        "password_hash_memory_kib": 8,
    }
    values.update(overrides)
    return Settings(**values)  # type: ignore[arg-type]


@contextmanager
def serve(settings: Settings, port: int | None = None) -> Iterator[LiveServer]:
    """Serve ``create_app(settings)`` on ``port`` (default: a free one) until the block ends."""
    port = port or free_port()
    app = create_app(settings)
    config = uvicorn.Config(
        app,
        host="127.0.0.1",
        port=port,
        log_level="warning",
        ws=wsproto.PROTOCOL,
        ws_per_message_deflate=False,
        lifespan="on",
    )
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, name=f"uvicorn-{port}", daemon=True)
    thread.start()
    deadline = time.monotonic() + 20
    while not server.started:
        if time.monotonic() > deadline or not thread.is_alive():
            raise RuntimeError("test server did not start")
        time.sleep(0.02)
    try:
        yield LiveServer(port, settings, server, app)
    finally:
        server.should_exit = True
        thread.join(timeout=15)


class Agents:
    """Station agents running in their own thread and event loop, over the real websocket."""

    def __init__(self, ws_url: str, stations: list[StationConfig]) -> None:
        self._loop = asyncio.new_event_loop()
        self._stop = asyncio.Event()
        self._task: concurrent.futures.Future[None] | None = None
        self._thread = threading.Thread(target=self._loop.run_forever, daemon=True)
        self._thread.start()
        self._start(ws_url, stations)

    def _start(self, ws_url: str, stations: list[StationConfig]) -> None:
        async def main() -> None:
            await run_agents(ws_url, stations, stop=self._stop)

        self._task = asyncio.run_coroutine_threadsafe(main(), self._loop)

    def stop(self) -> None:
        """Stop the agents cleanly (runs cancelled, motors stopped, sockets closed)."""
        self._loop.call_soon_threadsafe(self._stop.set)
        self._finish()

    def kill(self) -> None:
        """Make the agents vanish abruptly, as a crashed lab PC would (no goodbye)."""
        if self._task is not None:
            self._loop.call_soon_threadsafe(self._task.cancel)
        self._finish()

    def _finish(self) -> None:
        if self._task is not None:
            with contextlib.suppress(BaseException):  # kill() ends it with CancelledError
                self._task.result(timeout=15)
        asyncio.run_coroutine_threadsafe(_cancel_leftovers(), self._loop).result(timeout=10)
        # Let closing transports (a killed agent's websocket) finish before the loop stops, or
        # the garbage collector later finds them "unclosed" in some other test.
        asyncio.run_coroutine_threadsafe(asyncio.sleep(0.2), self._loop).result(timeout=5)
        shutdown = asyncio.run_coroutine_threadsafe(self._loop.shutdown_asyncgens(), self._loop)
        shutdown.result(timeout=5)
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=5)
        self._loop.close()


async def _cancel_leftovers() -> None:
    """Cancel and await every other task of the running loop."""
    current = asyncio.current_task()
    tasks = [t for t in asyncio.all_tasks() if t is not current]
    for task in tasks:
        task.cancel()
    await asyncio.gather(*tasks, return_exceptions=True)


def wait_online(server: LiveServer, n_stations: int, timeout_s: float = 20.0) -> None:
    """Block until ``n_stations`` stations are connected to ``server``."""
    registry = services_of(server.app).agents
    deadline = time.monotonic() + patient(timeout_s)
    while len(registry.station_ids()) < n_stations:
        if time.monotonic() > deadline:
            raise TimeoutError(f"only {len(registry.station_ids())} of {n_stations} online")
        time.sleep(0.05)
