"""``nxtlab demo`` (what ``make run`` starts): seeded course, 15 stations online, clean stop."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import psutil

from tests.support.live import free_port


def _wait_for_stations(base: str, headers: dict[str, str], timeout_s: float) -> list[str]:
    deadline = time.monotonic() + timeout_s
    statuses: list[str] = []
    while time.monotonic() < deadline:
        statuses = [
            s["status"] for s in httpx.get(f"{base}/api/v1/stations", headers=headers).json()
        ]
        if statuses.count("idle") == 15:
            break
        time.sleep(0.2)
    return statuses


def _start_demo(db: Path, port: int) -> subprocess.Popen[str]:
    env = {**os.environ, "NXTLAB_DATABASE_URL": f"sqlite:///{db}"}
    return subprocess.Popen(
        [sys.executable, "-m", "app.cli", "demo", "--port", str(port)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )


def _token(base: str, deadline_s: float = 30) -> dict[str, str]:
    deadline = time.monotonic() + deadline_s
    while True:
        try:
            reply = httpx.post(
                f"{base}/api/v1/auth/token", json={"username": "student1", "password": "student"}
            )
            return {"Authorization": f"Bearer {reply.json()['token']}"}
        except httpx.TransportError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def test_demo_serves_15_stations_and_stops_everything(tmp_path: Path) -> None:
    """The demo seeds once, brings 15 simulated stations online, and SIGTERM stops all of it."""
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    for attempt in range(2):  # the second start finds the course seeded and seeds nothing
        demo = _start_demo(tmp_path / "demo.db", port)
        try:
            statuses = _wait_for_stations(base, _token(base), timeout_s=30)
            children = psutil.Process(demo.pid).children(recursive=True)
        finally:
            demo.send_signal(signal.SIGTERM)
            out, _ = demo.communicate(timeout=30)
        assert statuses == ["idle"] * 15, f"start {attempt}: {statuses}"
        assert "student1" in out and "instructor" in out and f":{port}/" in out
        assert len(children) >= 2
        assert not [c for c in children if c.is_running() and c.status() != "zombie"]
