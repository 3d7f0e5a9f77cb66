"""``nxtlab serve`` in a child process, as production runs it: its own interpreter, the
default warning filters (not pytest's ``filterwarnings = error``), settings from the
environment."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx

from tests.support.live import OnLocalhost, free_port
from tests.support.patience import patient


@dataclass(frozen=True)
class ServerProcess(OnLocalhost):
    """A running ``nxtlab serve`` on 127.0.0.1: its port and the process itself."""

    port: int
    process: subprocess.Popen[bytes]


def server_env(database_url: str, var_dir: Path, **extra: str) -> dict[str, str]:
    """The ``NXTLAB_*`` variables of a test server on ``database_url`` (cheap password hashing,
    a fixed secret, state under ``var_dir``), plus ``extra``."""
    return {
        "NXTLAB_ENVIRONMENT": "test",
        "NXTLAB_DATABASE_URL": database_url,
        "NXTLAB_SECRET_KEY": "test-secret-key-that-is-long-enough-0123456789",
        "NXTLAB_VAR_DIR": str(var_dir),
        "NXTLAB_PASSWORD_HASH_TIME_COST": "1",
        "NXTLAB_PASSWORD_HASH_MEMORY_KIB": "8",
        **extra,
    }


@contextmanager
def serve_process(
    env: dict[str, str], log: Path, args: Sequence[str] = ()
) -> Iterator[ServerProcess]:
    """Start ``nxtlab serve`` with ``env`` (and the further command-line ``args``, such as
    ``--workers 2``) on a free port, its output in ``log``; wait until it answers; stop it
    (SIGTERM, then SIGKILL) when the block ends."""
    with serve_processes(env, [log], args) as (server,):
        yield server


@contextmanager
def serve_processes(
    env: dict[str, str], logs: Sequence[Path], args: Sequence[str] = ()
) -> Iterator[list[ServerProcess]]:
    """:func:`serve_process` once per log in ``logs``, all started at once (they start in
    parallel) and stopped together."""
    servers: list[ServerProcess] = []
    try:
        for log in logs:
            servers.append(_start(env, log, args))
        for server, log in zip(servers, logs, strict=True):
            _wait_until_answering(server, log)
        yield servers
    finally:
        for server in servers:
            server.process.terminate()
        for server in servers:
            _wait_or_kill(server.process)


def _start(env: dict[str, str], log: Path, args: Sequence[str]) -> ServerProcess:
    port = free_port()
    command = [sys.executable, "-m", "app.cli", "serve", "--port", str(port), "--log-level=warning"]
    with log.open("wb") as out:
        process = subprocess.Popen(
            [*command, *args],
            env={**os.environ, **env},
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    return ServerProcess(port, process)


def _wait_or_kill(process: subprocess.Popen[bytes]) -> None:
    try:
        process.wait(timeout=patient(15))
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


def _wait_until_answering(server: ServerProcess, log: Path) -> None:
    deadline = time.monotonic() + patient(30)
    while time.monotonic() < deadline:
        if server.process.poll() is not None:
            raise RuntimeError(f"nxtlab serve exited: {log.read_text(errors='replace')}")
        try:
            httpx.get(f"{server.base_url}/openapi.json", timeout=5).raise_for_status()
            return
        except httpx.HTTPError:
            time.sleep(0.1)
    raise TimeoutError(f"nxtlab serve did not answer: {log.read_text(errors='replace')}")
