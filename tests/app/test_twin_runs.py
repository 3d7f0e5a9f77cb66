"""Runs on a station's simulated twin: labelled everywhere, reproducible, never on the station."""

from __future__ import annotations

import asyncio
import csv
import io
import json
import time
from collections.abc import Iterator
from typing import Any

import httpx
import numpy as np
import pytest
import scipy.io
from websockets.asyncio.client import connect

from app.core.db import make_engine, make_sessionmaker
from app.stations.models import StationCalibration
from hardware.sim.loop import simulate
from hardware.sim.plant import NxtPlant, params_for_model
from hardware.station.agent import StationConfig
from hardware.station.frames import decode_frame
from tests.support.api import bearer, read_run, wait_for_run
from tests.support.factories import PULSE_RUN, Lab, make_lab, station_spec
from tests.support.live import Agents, LiveServer, serve, settings_for, wait_online

BASELINE = {"k": 7.5, "zeta": 0.9, "wn_rad_s": 35.0}
SHORT_RUN = {**PULSE_RUN, "duration_s": 1.5}


def _lab_with_baseline(db_url: str) -> Lab:
    """A small lab in which S02 (not S01) has a calibration."""
    engine = make_engine(db_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db)
        db.add(
            StationCalibration(
                station_id=lab.station_ids["S02"], deadzone=0.0, residual_rms_deg=0.4, **BASELINE
            )
        )
        db.commit()
    engine.dispose()
    return lab


@pytest.fixture
def unpaced(db_url: str) -> Iterator[tuple[LiveServer, Lab]]:
    """A live server whose twins run as fast as possible; no agents."""
    lab = _lab_with_baseline(db_url)
    with serve(settings_for(db_url, twin_realtime=False)) as server:
        yield server, lab


@pytest.fixture
def paced(db_url: str) -> Iterator[tuple[LiveServer, Lab]]:
    """A live server with real-time twins, one at a time."""
    lab = _lab_with_baseline(db_url)
    with serve(settings_for(db_url, twin_realtime=True, twin_max_concurrent=1)) as server:
        yield server, lab


def _submit(server: LiveServer, headers: dict[str, str], body: dict[str, Any]) -> dict[str, Any]:
    reply = httpx.post(f"{server.base_url}/api/v1/runs", json=body, headers=headers)
    assert reply.status_code == 201, reply.text
    run: dict[str, Any] = reply.json()
    return run


def _data(server: LiveServer, headers: dict[str, str], run_id: int, fmt: str) -> httpx.Response:
    reply = httpx.get(f"{server.base_url}/api/v1/runs/{run_id}/data?format={fmt}", headers=headers)
    assert reply.status_code == 200, reply.text
    return reply


def test_a_twin_run_is_the_simulator_with_the_baseline_and_says_so(
    unpaced: tuple[LiveServer, Lab],
) -> None:
    """The twin of S02 runs with S02's baseline (no agent anywhere); JSON, CSV and MAT say
    "simulated twin" and the samples equal hardware.sim.loop.simulate with those parameters."""
    server, lab = unpaced
    alice = bearer(server.base_url, "alice", "pw-alice")
    s02 = lab.station_ids["S02"]
    queued = _submit(server, alice, {**PULSE_RUN, "station_id": s02, "simulate": True})
    assert (queued["simulated"], queued["twin_of_station_id"]) == (True, s02)
    assert queued["twin"]["k"] == BASELINE["k"] and queued["twin"]["station_name"] == "S02"
    run = wait_for_run(server.base_url, alice, queued["id"], {"completed"}, 30)
    assert (run["station_id"], run["requested_station_id"]) == (None, None)
    expected = simulate(station_spec(PULSE_RUN), NxtPlant(params_for_model(7.5, 35.0))).columns
    as_json = _data(server, alice, run["id"], "json").json()
    assert (as_json["simulated"], as_json["twin_of"]["station_id"]) == (True, s02)
    stored = np.array([as_json["data"][name] for name in as_json["columns"]])
    np.testing.assert_array_equal(stored, expected)
    text = _data(server, alice, run["id"], "csv").text
    assert text.splitlines()[0] == "# simulated twin of station S02 (model k=7.5, wn=35)"
    rows = list(csv.reader(io.StringIO(text.split("\n", 1)[1])))
    assert rows[0] == ["t_s", "r", "y_deg", "u"] and len(rows) == 1001
    mat = scipy.io.loadmat(io.BytesIO(_data(server, alice, run["id"], "mat").content))
    assert (str(mat["twin_of_station"][0]), float(mat["twin_k"][0, 0])) == ("S02", 7.5)
    assert bool(mat["simulated"][0, 0]) is True
    fit = httpx.post(
        f"{server.base_url}/api/v1/fits/csv",
        content=text,
        headers={**alice, "Content-Type": "text/csv"},
    )
    assert fit.status_code == 200, fit.text
    assert fit.json()["k"] == pytest.approx(7.5, rel=0.03)


def test_a_twin_without_a_station_or_a_baseline(unpaced: tuple[LiveServer, Lab]) -> None:
    """No station given: the first calibrated one's twin; an uncalibrated station's twin is the
    paper's model (the nominal motor); an unknown station is 422 naming the field."""
    server, lab = unpaced
    alice = bearer(server.base_url, "alice", "pw-alice")
    anyone = _submit(server, alice, {**SHORT_RUN, "simulate": True})
    assert anyone["twin_of_station_id"] == lab.station_ids["S02"]
    s01 = lab.station_ids["S01"]
    paper = _submit(server, alice, {**SHORT_RUN, "simulate": True, "station_id": s01})
    assert (paper["twin"]["calibration_id"], paper["twin"]["k"]) == (None, 8.34)
    assert "the paper's model" in paper["twin"]["label"]
    done = wait_for_run(server.base_url, alice, paper["id"], {"completed"}, 30)
    expected = simulate(station_spec(SHORT_RUN), NxtPlant()).columns
    as_json = _data(server, alice, done["id"], "json").json()
    np.testing.assert_array_equal(as_json["data"]["y_deg"], expected[2])
    bad = httpx.post(
        f"{server.base_url}/api/v1/runs",
        json={**SHORT_RUN, "simulate": True, "station_id": 999},
        headers=alice,
    )
    assert bad.status_code == 422, bad.text
    assert bad.json()["detail"][0]["loc"] == ["body", "station_id"]


async def _watch(server: LiveServer, headers: dict[str, str], run_id: int) -> list[Any]:
    received: list[Any] = []
    url = f"{server.ws_url}/ws/runs/{run_id}"
    async with connect(url, additional_headers=headers, compression=None) as ws:
        async for message in ws:
            received.append(json.loads(message) if isinstance(message, str) else message)
            if isinstance(received[-1], dict) and received[-1]["type"] == "end":
                break
    return received


def test_twin_runs_stream_live_wait_their_turn_and_leave_the_station_free(
    paced: tuple[LiveServer, Lab],
) -> None:
    """With one twin at a time the second waits queued; viewers get live frames; meanwhile a
    real run on S02 starts and ends on the station whose twin is running."""
    server, lab = paced
    alice = bearer(server.base_url, "alice", "pw-alice")
    s02 = lab.station_ids["S02"]
    # The first lasts long enough to be seen running whatever the machine's load.
    first = _submit(
        server, alice, {**SHORT_RUN, "simulate": True, "station_id": s02, "duration_s": 6.0}
    )
    second = _submit(server, alice, {**SHORT_RUN, "simulate": True, "station_id": s02})
    wait_for_run(server.base_url, alice, first["id"], {"running"}, 10)
    waiting = read_run(server.base_url, alice, second["id"])
    assert (waiting["status"], waiting["queue_position"]) == ("queued", 1)
    agents = Agents(
        server.ws_url, [StationConfig(token=lab.station_tokens["S02"], name="S02", realtime=False)]
    )
    try:
        wait_online(server, 1)
        real = _submit(server, alice, {**SHORT_RUN, "station_id": s02})
        received = asyncio.run(_watch(server, alice, second["id"]))
        real_done = wait_for_run(server.base_url, alice, real["id"], {"completed"}, 10)
    finally:
        agents.stop()
    assert (real_done["station_id"], real_done["simulated"]) == (s02, True)
    assert real_done["twin_of_station_id"] is None
    assert received[0]["type"] == "run" and received[0]["twin_of_station_id"] == s02
    assert received[-1] == {"type": "end", "status": "completed", "reason": None, "n_samples": 150}
    live = [decode_frame(m) for m in received if isinstance(m, bytes)]
    assert len(live) > 20, "the twin's samples arrived in one lump, not live"
    assert sum(f.n_samples for f in live) == 150
    first_done = read_run(server.base_url, alice, first["id"])
    assert first_done["status"] == "completed" and first_done["finished_at"] is not None
    assert first_done["finished_at"] <= read_run(server.base_url, alice, second["id"])["started_at"]


def test_a_running_twin_can_be_cancelled(paced: tuple[LiveServer, Lab]) -> None:
    """Cancel stops the simulation: the run ends cancelled with the samples so far."""
    server, _lab = paced
    alice = bearer(server.base_url, "alice", "pw-alice")
    run = _submit(server, alice, {**PULSE_RUN, "simulate": True})
    wait_for_run(server.base_url, alice, run["id"], {"running"}, 10)
    time.sleep(0.3)
    httpx.post(f"{server.base_url}/api/v1/runs/{run['id']}/cancel", headers=alice)
    done = wait_for_run(server.base_url, alice, run["id"], {"cancelled"}, 10)
    assert 0 < done["n_samples"] < 1000
