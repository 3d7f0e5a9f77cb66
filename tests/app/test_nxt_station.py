"""A station driving a (virtual) NXT brick through the real path: REST → dispatcher → agent
websocket → ``nxtlab agent --device nxt`` → LCP over TCP → the runner on the brick → log."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import httpx
import numpy as np
import pytest

from app.core.db import make_engine, make_sessionmaker
from hardware.control.spec import LtiController, spec_from_dict
from hardware.nxt.runner.protocol import LOG_FILENAME
from hardware.nxt.runner.replies import parse_log
from hardware.sim.loop import simulate
from hardware.sim.plant import NxtPlant
from hardware.sim.vbrick import VirtualBrick
from hardware.sim.vbrick_server import VirtualBrickServer
from tests.support.api import bearer, wait_for_run
from tests.support.factories import PULSE_RUN, make_lab
from tests.support.live import serve, settings_for, wait_online

SEED = 7


def _need_nbc() -> None:
    if shutil.which("nbc") is None:
        if os.environ.get("CI"):
            pytest.fail("nbc is not installed in CI (apt-get install nbc)")
        pytest.skip("nbc is not installed")


def test_a_run_on_an_nxt_station_completes_with_the_bricks_log(
    sqlite_url: str, tmp_path: Path
) -> None:
    """The pulse run on a brick station completes; its stored data is the log file on the brick,
    close to the simulation of the same seeded motor; the station reports itself as an NXT."""
    _need_nbc()
    engine = make_engine(sqlite_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db, n_stations=1)
    engine.dispose()
    body = {**PULSE_RUN, "duration_s": 1.5, "station_id": lab.station_ids["S01"]}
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
            run_id = httpx.post(
                f"{server.base_url}/api/v1/runs", json=body, headers=headers
            ).json()["id"]
            run = wait_for_run(server.base_url, headers, run_id, {"completed", "failed"}, 60)
            data = httpx.get(
                f"{server.base_url}/api/v1/runs/{run_id}/data?format=json", headers=headers
            ).json()
            station = httpx.get(
                f"{server.base_url}/api/v1/stations/{lab.station_ids['S01']}", headers=headers
            ).json()
        finally:
            agent.send_signal(signal.SIGTERM)
            agent.wait(timeout=30)
    assert run["status"] == "completed", run
    assert (run["simulated"], station["kind"], station["firmware"]) == (False, "nxt", "1.29")
    log_file = vbrick.fs.content(LOG_FILENAME)
    assert log_file is not None
    on_brick = parse_log(log_file)
    np.testing.assert_array_equal(np.array(data["data"]["y_deg"]), on_brick.y_deg)
    np.testing.assert_array_equal(np.array(data["data"]["u"]), on_brick.u)
    assert data["n_samples"] == 150
    spec = spec_from_dict(
        {**PULSE_RUN, "duration_s": 1.5, "controller": LtiController.open_loop().to_dict()}
    )
    expected = simulate(spec, NxtPlant.from_seed(SEED)).columns
    assert abs(on_brick.y_deg[-1] - expected[2][-1]) <= 0.05 * expected[2][-1]
