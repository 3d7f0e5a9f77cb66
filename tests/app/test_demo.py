"""``nxtlab demo`` (what ``make run`` starts): seeded course, 15 stations online, clean stop."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import psutil

from hardware.sim.loop import simulate
from hardware.sim.plant import NxtPlant
from tests.support.api import wait_for_run
from tests.support.factories import PULSE_RUN, station_spec
from tests.support.live import free_port


def _wait_for_stations(
    base: str, headers: dict[str, str], timeout_s: float
) -> list[dict[str, Any]]:
    deadline = time.monotonic() + timeout_s
    stations: list[dict[str, Any]] = []
    while time.monotonic() < deadline:
        stations = httpx.get(f"{base}/api/v1/stations", headers=headers).json()
        if [s["status"] for s in stations].count("idle") == 15:
            break
        time.sleep(0.2)
    return stations


def _start_demo(db: Path, port: int) -> subprocess.Popen[str]:
    env = {**os.environ, "NXTLAB_DATABASE_URL": f"sqlite:///{db}", "NXTLAB_VAR_DIR": str(db.parent)}
    return subprocess.Popen(
        [sys.executable, "-m", "app.cli", "demo", "--port", str(port)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )


def _token(base: str, deadline_s: float = 120) -> dict[str, str]:
    deadline = time.monotonic() + deadline_s
    while True:
        try:
            reply = httpx.post(
                f"{base}/api/v1/auth/token", json={"username": "student1", "password": "student"}
            )
            assert reply.status_code == 201, reply.text
            return {"Authorization": f"Bearer {reply.json()['token']}"}
        except httpx.TransportError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def _pulse_on_s03(base: str, headers: dict[str, str], stations: list[dict[str, Any]]) -> Any:
    """Run a short pulse on S03 and return its stored log as a (4, N) array."""
    station = next(s["id"] for s in stations if s["name"] == "S03")
    body = {**PULSE_RUN, "duration_s": 1.0, "station_id": station}
    created = httpx.post(f"{base}/api/v1/runs", json=body, headers=headers)
    assert created.status_code == 201, created.text
    run = wait_for_run(base, headers, created.json()["id"], {"completed", "failed"}, 30)
    assert run["status"] == "completed", run
    data = httpx.get(f"{base}/api/v1/runs/{run['id']}/data?format=json", headers=headers).json()
    return np.array([data["data"][c] for c in ("t_s", "r", "y_deg", "u")])


def _picture_of_s03(base: str, stations: list[dict[str, Any]]) -> httpx.Response:
    """The instructor's current picture of S03's camera (its virtual brick's motor)."""
    station = next(s["id"] for s in stations if s["name"] == "S03")
    reply = httpx.post(
        f"{base}/api/v1/auth/token", json={"username": "instructor", "password": "instructor"}
    )
    staff = {"Authorization": f"Bearer {reply.json()['token']}"}
    return httpx.get(f"{base}/api/v1/stations/{station}/video/frame", headers=staff, timeout=30)


def test_demo_serves_15_stations_and_stops_everything(tmp_path: Path) -> None:
    """The demo seeds once, brings 15 stations on virtual NXT bricks online (the real LCP path),
    runs an experiment on one of them, shows its camera, and SIGTERM stops all of it."""
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    for attempt in range(2):  # the second start finds the course seeded and seeds nothing
        demo = _start_demo(tmp_path / "demo.db", port)
        try:
            headers = _token(base)
            stations = _wait_for_stations(base, headers, timeout_s=120)
            log = _pulse_on_s03(base, headers, stations) if attempt == 0 else None
            picture = _picture_of_s03(base, stations) if attempt == 0 else None
            children = psutil.Process(demo.pid).children(recursive=True)
        finally:
            demo.send_signal(signal.SIGTERM)
            out, _ = demo.communicate(timeout=30)
        statuses = [s["status"] for s in stations]
        assert statuses == ["idle"] * 15, f"start {attempt}: {statuses}"
        assert {(s["kind"], s["firmware"]) for s in stations} == {("nxt", "1.29")}
        if log is not None:  # S03's brick has the motor of seed 3: its log is that simulation
            spec = station_spec({**PULSE_RUN, "duration_s": 1.0})
            np.testing.assert_array_equal(log, simulate(spec, NxtPlant.from_seed(3)).columns)
        if picture is not None:  # the demo's stations have video by default
            assert picture.status_code == 200, picture.text
            assert picture.headers["content-type"] == "image/jpeg"
            assert picture.content[:2] == b"\xff\xd8"
        assert "student1" in out and "instructor" in out and f":{port}/" in out
        assert len(children) >= 2
        assert not [c for c in children if c.is_running() and c.status() != "zombie"]
