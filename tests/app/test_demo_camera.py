"""The demo's stations have video: a station on a virtual brick hosted beside its agent
(``nxtlab agent --device vbrick --camera virtual``, what ``nxtlab demo`` runs) drives the brick
over LCP and films its motor at the simulator's true angle."""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import Iterator

import httpx
import numpy as np
import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosedOK

from app.core.db import make_engine, make_sessionmaker
from hardware.sim.vbrick_fleet import Fleet
from hardware.sim.vbrick_stations import vbrick_stations
from hardware.station.agent import StationConfig
from hardware.station.camera import VirtualCamera, pointer_angle
from tests.support.api import bearer, wait_for_run
from tests.support.camera import SMALL, VideoClient, angle_error
from tests.support.factories import PULSE_RUN, Lab, make_lab
from tests.support.live import Agents, LiveServer, serve, settings_for, wait_online
from tests.support.patience import patient

RUN_S = 3.0
GEOMETRY = VirtualCamera(SMALL, lambda: (0.0, "")).geometry


@pytest.fixture
def brick_lab(db_url: str) -> Iterator[tuple[LiveServer, Lab, Fleet]]:
    """A live server with a small lab; S01 is a demo station: its agent drives a virtual brick
    (seed 1) in the same process over LCP, with a virtual camera."""
    engine = make_engine(db_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db)
    engine.dispose()
    station = StationConfig(token=lab.station_tokens["S01"], name="S01", seed=1, camera=SMALL)
    with serve(settings_for(db_url)) as server:
        fleet, stations = vbrick_stations([station])
        agents = Agents(server.ws_url, stations)
        try:
            wait_online(server, 1)
            yield server, lab, fleet
        finally:
            agents.stop()
            fleet.close()


def _angle_diff(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


def test_a_demo_station_films_its_bricks_motor_at_the_true_angle(
    brick_lab: tuple[LiveServer, Lab, Fleet],
) -> None:
    """Alice watches her run on the brick: each picture's pointer stands where the brick's log
    says the motor was (within one frame period); afterwards, at rest, the station's idle
    picture (staff) shows the brick's plant's true angle."""
    server, lab, fleet = brick_lab
    alice = bearer(server.base_url, "alice", "pw-alice")
    staff = bearer(server.base_url, "instructor", "instructor")
    body = {**PULSE_RUN, "duration_s": RUN_S, "station_id": lab.station_ids["S01"]}
    reply = httpx.post(f"{server.base_url}/api/v1/runs", json=body, headers=alice)
    assert reply.status_code == 201, reply.text
    run_id = int(reply.json()["id"])
    wait_for_run(server.base_url, alice, run_id, {"running"}, 30)

    async def watch_run() -> VideoClient:
        async with connect(
            f"{server.ws_url}/ws/runs/{run_id}/video", additional_headers=alice
        ) as ws:
            client = VideoClient(ws)
            with contextlib.suppress(ConnectionClosedOK):  # the server ends it with the run
                async with asyncio.timeout(patient(30)):
                    while True:
                        await client.next()
            return client

    client = asyncio.run(watch_run())
    run = wait_for_run(server.base_url, alice, run_id, {"completed", "failed"}, 30)
    assert run["status"] == "completed", run
    data = httpx.get(
        f"{server.base_url}/api/v1/runs/{run_id}/data?format=json", headers=alice
    ).json()["data"]
    t, y = np.asarray(data["t_s"]), np.asarray(data["y_deg"])
    frames = [f for f in client.frames if not f.lost]
    assert len(frames) >= 10, client.texts
    assert all(f.run_id == run_id for f in frames)
    camera = VirtualCamera(SMALL, lambda: (0.0, ""))
    errors = [angle_error(f, camera, t, y) for f in frames if f.run_t_s <= t[-1]]
    assert max(errors) < 3.0, errors
    assert np.ptp(y) > 30  # the motor turned: a pointer standing still would not match

    plant = fleet.servers[0].brick.plant
    assert plant.speed_deg_s == 0.0  # at rest now
    station = lab.station_ids["S01"]

    async def watch_idle() -> list[float | None]:
        url = f"{server.ws_url}/ws/stations/{station}/video"
        async with connect(url, additional_headers=staff) as ws:
            idle = await VideoClient(ws).frames_until(3)
        return [pointer_angle(f.picture, GEOMETRY) for f in idle]

    shown = asyncio.run(watch_idle())
    assert all(s is not None for s in shown), shown
    truth = plant.true_angle_deg
    assert max(_angle_diff(s, truth) for s in shown if s is not None) < 3.0, (shown, truth)
    assert not math.isclose(truth % 360.0, 0.0, abs_tol=5.0)  # a pointer at 12 would not do
