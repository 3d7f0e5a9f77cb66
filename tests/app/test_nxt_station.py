"""A station driving a (virtual) NXT brick through the real path: REST → dispatcher → agent
websocket → ``nxtlab agent --device nxt`` → LCP over TCP → the runner on the brick → log."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest

from app.core.db import make_engine, make_sessionmaker
from app.realtime.agents import AgentRegistry
from app.runs.models import Run
from app.services import services_of
from hardware.control.spec import LtiController, spec_from_dict
from hardware.nxt.device import NxtDevice
from hardware.nxt.runner.build import runner_image
from hardware.nxt.runner.protocol import LOG_FILENAME
from hardware.nxt.runner.replies import parse_log
from hardware.sim.loop import simulate
from hardware.sim.plant import NxtPlant
from hardware.sim.vbrick import VirtualBrick
from hardware.sim.vbrick_server import VirtualBrickServer
from hardware.station.agent import StationConfig
from tests.hardware.link_proxy import LinkProxy
from tests.support.api import bearer, wait_for_run
from tests.support.factories import PULSE_RUN, make_lab
from tests.support.live import Agents, serve, settings_for, wait_online
from tests.support.patience import patient

SEED = 7


def _need_nbc() -> None:
    if shutil.which("nbc") is None:
        if os.environ.get("CI"):
            pytest.fail("nbc is not installed in CI (apt-get install nbc)")
        pytest.skip("nbc is not installed")


@dataclass(frozen=True)
class NxtRun:
    """A run finished on a brick station: the API's run, data, station and stored spec."""

    run: dict[str, Any]
    data: dict[str, Any]
    station: dict[str, Any]
    spec: dict[str, Any]
    brick: VirtualBrick


def _run_on_nxt_station(sqlite_url: str, tmp_path: Path, body: dict[str, Any]) -> NxtRun:
    """Submit ``body`` (its station: S01, an agent driving a real-time virtual brick) as alice
    and wait for the run to end."""
    _need_nbc()
    engine = make_engine(sqlite_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db, n_stations=1)
    engine.dispose()
    body = {**body, "station_id": lab.station_ids["S01"]}
    vbrick = VirtualBrick(NxtPlant.from_seed(SEED))
    with (
        VirtualBrickServer(vbrick, realtime=True) as brick,
        serve(settings_for(sqlite_url)) as server,
    ):
        agent = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "app.cli",
                "agent",
                "--server",
                server.ws_url,
                "--token",
                lab.station_tokens["S01"],
                "--name",
                "S01",
                "--device",
                "nxt",
                "--port",
                brick.url,
            ],
            env={**os.environ, "XDG_CACHE_HOME": str(tmp_path)},
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            wait_online(server, 1)
            headers = bearer(server.base_url, "alice", "pw-alice")
            submitted = httpx.post(f"{server.base_url}/api/v1/runs", json=body, headers=headers)
            assert submitted.status_code == 201, submitted.text
            run_id = submitted.json()["id"]
            run = wait_for_run(server.base_url, headers, run_id, {"completed", "failed"}, 60)
            data = httpx.get(
                f"{server.base_url}/api/v1/runs/{run_id}/data?format=json", headers=headers
            ).json()
            station = httpx.get(
                f"{server.base_url}/api/v1/stations/{lab.station_ids['S01']}", headers=headers
            ).json()
            with services_of(server.app).sessions() as db:
                stored = db.get(Run, run_id)
                assert stored is not None
                spec = dict(stored.spec)
        finally:
            agent.send_signal(signal.SIGTERM)
            agent.wait(timeout=30)
    return NxtRun(run, data, station, spec, vbrick)


def _columns(data: dict[str, Any]) -> np.ndarray:
    return np.array([data["data"][c] for c in ("t_s", "r", "y_deg", "u")])


def test_a_run_on_an_nxt_station_completes_with_the_bricks_log(
    sqlite_url: str, tmp_path: Path
) -> None:
    """The pulse run on a brick station completes; its stored data is the log file on the brick,
    which is the in-process simulation of the same seeded motor, sample for sample; the station
    reports itself as an NXT."""
    done = _run_on_nxt_station(sqlite_url, tmp_path, {**PULSE_RUN, "duration_s": 1.5})
    run, data, station = done.run, done.data, done.station
    assert run["status"] == "completed", run
    assert (run["simulated"], station["kind"], station["firmware"]) == (False, "nxt", "1.29")
    log_file = done.brick.fs.content(LOG_FILENAME)
    assert log_file is not None
    on_brick = parse_log(log_file)
    np.testing.assert_array_equal(np.array(data["data"]["y_deg"]), on_brick.y_deg)
    np.testing.assert_array_equal(np.array(data["data"]["u"]), on_brick.u)
    assert data["n_samples"] == 150
    spec = spec_from_dict(
        {**PULSE_RUN, "duration_s": 1.5, "controller": LtiController.open_loop().to_dict()}
    )
    expected = simulate(spec, NxtPlant.from_seed(SEED)).columns
    np.testing.assert_array_equal(_columns(data), expected)


def test_a_lab2_pid_ramp_at_50_ms_runs_on_an_nxt_station(sqlite_url: str, tmp_path: Path) -> None:
    """Lab 2 at the longest sample period the pages offer: kp 0.5 on the 90 °/s ramp at
    Ts = 50 ms runs through the runner on the brick, 40 samples 50 ms apart, and its data is the
    in-process simulation of the same spec on the same seeded motor (the reference to the
    brick's float32 rounding)."""
    body = {
        "ts_ms": 50,
        "duration_s": 2.0,
        "reference": {"kind": "ramp", "slope_per_s": 90.0},
        "controller": {"kind": "pid", "kp": 0.5, "ki": 0.0, "kd": 0.0},
    }
    done = _run_on_nxt_station(sqlite_url, tmp_path, body)
    assert done.run["status"] == "completed", done.run
    assert done.data["n_samples"] == 40
    np.testing.assert_allclose(np.diff(done.data["data"]["t_s"]), 0.05)
    assert done.spec["ts_ms"] == 50
    expected = simulate(spec_from_dict(done.spec), NxtPlant.from_seed(SEED)).columns
    t_s, r, y_deg, u = _columns(done.data)
    np.testing.assert_array_equal(np.array([t_s, y_deg, u]), expected[[0, 2, 3]])
    np.testing.assert_allclose(r, expected[1], rtol=2e-7)  # the brick's float32 ramp
    assert done.data["data"]["y_deg"][-1] > 90.0  # it follows the ramp (r = 175.5° at the end)


def test_a_link_lost_mid_run_leaves_the_run_interrupted_with_the_bricks_log(
    sqlite_url: str, tmp_path: Path
) -> None:
    """The brick goes out of range for 2 s mid-run: its watchdog stops the motor, the agent gets
    the log once the link is back, and the run is ``interrupted`` with the reason and the
    samples the brick logged (more than the live stream had delivered)."""
    _need_nbc()
    engine = make_engine(sqlite_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db, n_stations=1)
    engine.dispose()
    image = runner_image(tmp_path)
    body = {**PULSE_RUN, "duration_s": 4.0, "station_id": lab.station_ids["S01"]}
    vbrick = VirtualBrick(NxtPlant.from_seed(SEED))
    with (
        VirtualBrickServer(vbrick, realtime=True) as brick,
        LinkProxy(brick.url) as link,
        serve(settings_for(sqlite_url)) as server,
    ):
        device = NxtDevice(link.url, image=image, timeout_s=1.0, watchdog_ms=500, recover_s=5.0)
        station = StationConfig(
            token=lab.station_tokens["S01"], name="S01", kind="nxt", device_factory=lambda: device
        )
        agents = Agents(server.ws_url, [station])
        try:
            wait_online(server, 1)
            headers = bearer(server.base_url, "alice", "pw-alice")
            base = server.base_url
            run_id = httpx.post(f"{base}/api/v1/runs", json=body, headers=headers).json()["id"]
            wait_for_run(base, headers, run_id, {"running"}, 30)
            time.sleep(1.0)
            link.cut(2.0)
            run = wait_for_run(base, headers, run_id, {"completed", "failed", "interrupted"}, 30)
            data = httpx.get(f"{base}/api/v1/runs/{run_id}/data?format=json", headers=headers)
        finally:
            agents.stop()
    assert run["status"] == "interrupted", run
    assert "watchdog" in run["status_reason"] and "log was recovered" in run["status_reason"]
    stored = data.json()
    on_brick = parse_log(vbrick.fs.content(LOG_FILENAME) or b"")
    assert stored["n_samples"] == len(on_brick.y_deg) < 400
    np.testing.assert_array_equal(np.array(stored["data"]["y_deg"]), on_brick.y_deg)
    assert vbrick.plant.power == 0


def _wait_welcomed(registry: AgentRegistry, station_id: int) -> None:
    deadline = time.monotonic() + patient(20)
    while (conn := registry.get(station_id)) is None or not conn.ready:
        assert time.monotonic() < deadline, "the station's agent was never welcomed"
        time.sleep(0.02)


def test_identify_makes_the_brick_beep_also_during_a_run(sqlite_url: str, tmp_path: Path) -> None:
    """POST identify: the agent's NxtDevice sends PLAYTONE 880 Hz, 300 ms to the brick and the
    instructor hears back; during a run the brick beeps too and the run completes unharmed."""
    _need_nbc()
    engine = make_engine(sqlite_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db, n_stations=1)
    engine.dispose()
    s01 = lab.station_ids["S01"]
    body = {**PULSE_RUN, "duration_s": 2.0, "station_id": s01}
    image = runner_image(tmp_path)
    vbrick = VirtualBrick(NxtPlant.from_seed(SEED))
    with (
        VirtualBrickServer(vbrick, realtime=True) as brick,
        serve(settings_for(sqlite_url)) as server,
    ):
        station = StationConfig(
            token=lab.station_tokens["S01"],
            name="S01",
            kind="nxt",
            device_factory=lambda: NxtDevice(brick.url, image=image),
        )
        agents = Agents(server.ws_url, [station])
        try:
            _wait_welcomed(services_of(server.app).agents, s01)
            teacher = bearer(server.base_url, "instructor", "instructor")
            identify = f"{server.base_url}/api/v1/stations/{s01}/identify"
            idle = httpx.post(identify, headers=teacher, timeout=10)
            tones_idle = list(vbrick.tones)
            base = server.base_url
            run_id = httpx.post(f"{base}/api/v1/runs", json=body, headers=teacher).json()["id"]
            wait_for_run(base, teacher, run_id, {"running"}, 30)
            time.sleep(0.3)  # the run holds the brick's link now
            busy = httpx.post(identify, headers=teacher, timeout=10)
            run = wait_for_run(base, teacher, run_id, {"completed", "failed", "interrupted"}, 30)
        finally:
            agents.stop()
    assert (idle.status_code, idle.json()) == (200, {"ok": True, "detail": "beeped"})
    assert tones_idle == [(880, 300)]
    assert (busy.status_code, busy.json()) == (
        200,
        {"ok": True, "detail": "beeped (a run is going)"},
    )
    assert vbrick.tones == [(880, 300), (880, 300)]
    assert (run["status"], run["n_samples"]) == ("completed", 200)
