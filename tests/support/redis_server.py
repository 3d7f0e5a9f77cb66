"""A private ``redis-server`` that a test may stop and start again (Redis going down).

It keeps nothing on disk (``--save ""``, no append-only file): a restart is an empty Redis on
the same port, as after a crash without persistence.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path
from types import TracebackType

import pytest
import redis

from tests.support.live import free_port
from tests.support.patience import patient

REDIS_SERVER = "redis-server"
NO_DISK = ("--save", "", "--appendonly", "no", "--dir")


def redis_server_binary() -> str:
    """The ``redis-server`` on PATH (or /usr/bin); skips the test without one (fails in CI)."""
    found = shutil.which(REDIS_SERVER) or shutil.which(REDIS_SERVER, path="/usr/bin:/usr/sbin")
    if found is None:
        message = "redis-server is not installed (apt-get install redis-server)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    return found


class RedisServer:
    """``redis-server`` on 127.0.0.1 at a free port; :meth:`stop` and :meth:`start` at will."""

    def __init__(self, folder: Path) -> None:
        self.binary = redis_server_binary()
        self.folder = folder
        self.port = free_port()
        self._process: subprocess.Popen[bytes] | None = None

    @property
    def url(self) -> str:
        """``redis://127.0.0.1:PORT/0``."""
        return f"redis://127.0.0.1:{self.port}/0"

    def start(self) -> None:
        """Start the server (again) and wait until it answers PING."""
        log = (self.folder / "redis.log").open("ab")
        with log:
            where = ["--port", str(self.port), "--bind", "127.0.0.1"]
            self._process = subprocess.Popen(
                [self.binary, *where, *NO_DISK, str(self.folder)],
                stdout=log,
                stderr=subprocess.STDOUT,
            )
        deadline = time.monotonic() + patient(10)
        client = redis.Redis.from_url(self.url, socket_timeout=1)
        try:
            while True:
                try:
                    client.ping()
                    return
                except redis.ConnectionError:
                    if self._process.poll() is not None or time.monotonic() > deadline:
                        raise
                    time.sleep(0.05)
        finally:
            client.close()

    def stop(self) -> None:
        """Stop the server (SIGTERM, SIGKILL if it lingers) and reap it."""
        process, self._process = self._process, None
        if process is None:
            return
        process.terminate()
        try:
            process.wait(timeout=patient(10))
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()

    def __enter__(self) -> RedisServer:
        self.start()
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.stop()
