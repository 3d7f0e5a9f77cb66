"""The stations' video through the real parts: an agent with a virtual camera, its second
connection, the relay, the bus, the viewers' websockets and the REST picture."""

from __future__ import annotations

import asyncio
import contextlib
import math
import time
from collections.abc import Callable, Iterator

import httpx
import numpy as np
import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed, ConnectionClosedOK

from app.core.db import make_engine, make_sessionmaker
from app.realtime.camera import THUMB_FPS
from app.services import services_of
from hardware.station.camera_frames import VideoFrame
from tests.support.api import bearer, wait_for_run
from tests.support.camera import CameraAgent, VideoClient, angle_error
from tests.support.factories import PULSE_RUN, Lab, make_lab
from tests.support.live import LiveServer, serve, settings_for, wait_online
from tests.support.patience import patient
from tests.support.redis_keys import redis_url

RUN_S = 3.0


def _eventually(condition: Callable[[], bool], what: str) -> None:
    end = time.monotonic() + patient(10)
    while not condition() and time.monotonic() < end:
        time.sleep(0.05)
    assert condition(), what


@pytest.fixture
def camera_lab(db_url: str) -> Iterator[tuple[LiveServer, Lab, CameraAgent]]:
    """A live server with a small lab and S01's agent filming its simulated motor."""
    engine = make_engine(db_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db)
    engine.dispose()
    with serve(settings_for(db_url)) as server:
        agent = CameraAgent(server.ws_url, lab.station_tokens["S01"])
        try:
            wait_online(server, 1)
            yield server, lab, agent
        finally:
            agent.stop()


def _start_run(server: LiveServer, lab: Lab, headers: dict[str, str]) -> int:
    body = {**PULSE_RUN, "duration_s": RUN_S, "station_id": lab.station_ids["S01"]}
    reply = httpx.post(f"{server.base_url}/api/v1/runs", json=body, headers=headers)
    assert reply.status_code == 201, reply.text
    run_id = int(reply.json()["id"])
    wait_for_run(server.base_url, headers, run_id, {"running"}, 20)
    return run_id


def _stored(server: LiveServer, headers: dict[str, str], run_id: int) -> dict[str, list[float]]:
    reply = httpx.get(f"{server.base_url}/api/v1/runs/{run_id}/data?format=json", headers=headers)
    data: dict[str, list[float]] = reply.json()["data"]
    return data


def test_a_runs_team_sees_its_pictures_in_step_with_the_samples(
    camera_lab: tuple[LiveServer, Lab, CameraAgent],
) -> None:
    """Alice (team A) watches her run's video: JPEG pictures captured during the run, each
    stamped with the run's time, whose pointer stands where the stored log says the motor was
    within one frame period; the REST picture is a JPEG of the same camera."""
    server, lab, agent = camera_lab
    alice = bearer(server.base_url, "alice", "pw-alice")
    run_id = _start_run(server, lab, alice)

    picture_url = f"{server.base_url}/api/v1/runs/{run_id}/video/frame"

    async def watch() -> tuple[VideoClient, httpx.Response]:
        url = f"{server.ws_url}/ws/runs/{run_id}/video"
        async with connect(url, additional_headers=alice) as ws:
            client = VideoClient(ws)
            await client.frames_until(12)  # 1.2 s of the 3 s run
            picture = await asyncio.to_thread(httpx.get, picture_url, headers=alice)
            with contextlib.suppress(ConnectionClosedOK):  # the server ends it with the run
                async with asyncio.timeout(patient(20)):
                    while True:
                        await client.next()
            return client, picture

    client, picture = asyncio.run(watch())
    wait_for_run(server.base_url, alice, run_id, {"completed"}, 20)
    after = httpx.get(picture_url, headers=alice)
    hello, ended = client.texts[0], client.texts[-1]
    assert ended == {"type": "camera", "state": "ended", "detail": "the run is over"}
    assert hello == {
        "type": "camera", "state": "live", "station_id": lab.station_ids["S01"], "run_id": run_id
    }  # fmt: skip
    assert picture.status_code == 200
    assert picture.headers["content-type"] == "image/jpeg"
    assert picture.content[:2] == b"\xff\xd8"
    assert after.status_code == 404  # the run is over: no picture of it any more
    data = _stored(server, alice, run_id)
    t, y = np.asarray(data["t_s"]), np.asarray(data["y_deg"])
    frames = client.frames
    assert all(f.run_id == run_id and f.station_id == lab.station_ids["S01"] for f in frames)
    assert all(0.0 <= f.run_t_s <= RUN_S + 0.2 for f in frames)
    assert [f.seq for f in frames] == sorted(f.seq for f in frames)
    assert (frames[0].width, frames[0].height) == (320, 240)
    errors = [angle_error(f, agent.camera, t, y) for f in frames]
    assert max(errors) < 3.0, errors
    assert np.ptp(y[t <= frames[-1].run_t_s]) > 30  # the motor really turned meanwhile


def test_pictures_stop_when_nobody_watches(camera_lab: tuple[LiveServer, Lab, CameraAgent]) -> None:
    """With no viewer the agent stops capturing; the first viewer brings pictures back."""
    server, _lab, agent = camera_lab
    staff = bearer(server.base_url, "instructor", "instructor")
    link = agent.agent.video
    assert link is not None

    _eventually(lambda: not link.wanted.is_set(), "the agent still captures with nobody watching")
    sent = link.sent

    async def watch_station() -> list[VideoFrame]:
        url = f"{server.ws_url}/ws/stations/{_lab.station_ids['S01']}/video"
        async with connect(url, additional_headers=staff) as ws:
            client = VideoClient(ws)
            return await client.frames_until(3)

    frames = asyncio.run(watch_station())
    assert link.sent > sent
    assert all(f.run_id == 0 and math.isnan(f.run_t_s) for f in frames)  # idle pictures
    _eventually(lambda: not link.wanted.is_set(), "the agent kept capturing after the viewer left")
    assert services_of(server.app).camera.published > 0


def test_a_camera_unplugged_mid_run_leaves_the_run_complete(
    camera_lab: tuple[LiveServer, Lab, CameraAgent],
) -> None:
    """Pulled out during the run, the camera's viewers are told it is lost (with the reason);
    the run completes with every sample."""
    server, lab, agent = camera_lab
    alice = bearer(server.base_url, "alice", "pw-alice")
    run_id = _start_run(server, lab, alice)

    async def watch() -> VideoClient:
        url = f"{server.ws_url}/ws/runs/{run_id}/video"
        async with connect(url, additional_headers=alice) as ws:
            client = VideoClient(ws)
            await client.frames_until(3)
            agent.camera.unplug()
            async with asyncio.timeout(patient(10)):
                while not client.frames[-1].lost:
                    await client.next()
            return client

    client = asyncio.run(watch())
    run = wait_for_run(server.base_url, alice, run_id, {"completed", "failed"}, 20)
    assert run["status"] == "completed"
    assert client.frames[-1].reason == "virtual camera unplugged"
    assert len(_stored(server, alice, run_id)["t_s"]) == round(RUN_S / 0.01)


def test_another_teams_video_is_refused(camera_lab: tuple[LiveServer, Lab, CameraAgent]) -> None:
    """Carol (team B) may not see team A's run's video (websocket 1008, REST 404), nor a
    station's idle view (staff only: websocket 1008, REST 403); nobody without credentials."""
    server, lab, _agent = camera_lab
    alice = bearer(server.base_url, "alice", "pw-alice")
    carol = bearer(server.base_url, "carol", "pw-carol")
    run_id = _start_run(server, lab, alice)
    station = lab.station_ids["S01"]

    async def refused(path: str, headers: dict[str, str]) -> tuple[int | None, str]:
        async with connect(f"{server.ws_url}{path}", additional_headers=headers) as ws:
            with pytest.raises(ConnectionClosed) as closed:
                await asyncio.wait_for(ws.recv(), patient(10))
            assert closed.value.rcvd is not None
            return closed.value.rcvd.code, closed.value.rcvd.reason

    async def all_refusals() -> list[tuple[int | None, str]]:
        return [
            await refused(f"/ws/runs/{run_id}/video", carol),
            await refused(f"/ws/runs/{run_id}/video", {}),
            await refused(f"/ws/stations/{station}/video", alice),
            await refused("/ws/lab/video", carol),
        ]

    assert asyncio.run(all_refusals()) == [
        (1008, "no such run, or not yours"),
        (1008, "no such run, or not yours"),
        (1008, "a station's camera is for the lab's staff"),
        (1008, "the lab wall is for instructors"),
    ]
    base = server.base_url
    run_picture = httpx.get(f"{base}/api/v1/runs/{run_id}/video/frame", headers=carol)
    assert run_picture.status_code == 404
    assert "image" not in run_picture.headers["content-type"]
    station_picture = httpx.get(f"{base}/api/v1/stations/{station}/video/frame", headers=alice)
    assert station_picture.status_code == 403
    assert httpx.get(f"{base}/api/v1/stations/{station}/video/frame").status_code == 401


def test_the_wall_gets_at_most_one_picture_a_second_per_station(
    camera_lab: tuple[LiveServer, Lab, CameraAgent],
) -> None:
    """``/ws/lab/video`` thins each station's 10 pictures/s to thumbnails ≥ 1 s apart (on the
    agent's capture clock, less a frame period of jitter), stamped with the station."""
    server, lab, agent = camera_lab
    staff = bearer(server.base_url, "instructor", "instructor")

    link = agent.agent.video
    assert link is not None
    _eventually(lambda: not link.wanted.is_set(), "the camera captures for nobody")

    async def watch() -> tuple[list[VideoFrame], int]:
        async with connect(f"{server.ws_url}/ws/lab/video", additional_headers=staff) as ws:
            before = link.sent
            frames = await VideoClient(ws).frames_until(4)
            return frames, link.sent - before

    frames, sent = asyncio.run(watch())
    assert {f.station_id for f in frames} == {lab.station_ids["S01"]}
    gaps = np.diff([f.captured_s for f in frames])
    assert gaps.min() >= 0.85, gaps
    # Only a wall watched: the agent was asked for thumbnails' worth, and sent no more.
    assert link.max_fps == THUMB_FPS
    assert sent <= len(frames) + 2, sent


def test_a_viewer_on_another_server_process_gets_the_pictures(
    postgres_url: str, redis_prefix: str
) -> None:
    """Two server processes on one database and one Redis: the camera's agent on a, the run's
    viewer on b gets the run's pictures; a station viewer on b brings a paused camera back and
    its leaving pauses it again (who watches is known across processes)."""
    engine = make_engine(postgres_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db)
    engine.dispose()
    shared = {"redis_url": redis_url(), "redis_prefix": redis_prefix}
    with (
        serve(settings_for(postgres_url, server_id="cam-a", **shared)) as a,
        serve(settings_for(postgres_url, server_id="cam-b", start_dispatcher=False, **shared))
        as b,
    ):  # fmt: skip
        agent = CameraAgent(a.ws_url, lab.station_tokens["S01"])
        try:
            wait_online(a, 1)
            link = agent.agent.video
            assert link is not None
            _eventually(lambda: not link.wanted.is_set(), "the camera captures for nobody")
            staff = bearer(b.base_url, "instructor", "instructor")
            alice = bearer(b.base_url, "alice", "pw-alice")
            station = lab.station_ids["S01"]

            async def watch(path: str, headers: dict[str, str], n: int) -> list[VideoFrame]:
                async with connect(f"{b.ws_url}{path}", additional_headers=headers) as ws:
                    return await VideoClient(ws).frames_until(n)

            idle = asyncio.run(watch(f"/ws/stations/{station}/video", staff, 3))
            _eventually(lambda: not link.wanted.is_set(), "the camera kept capturing")
            run_id = _start_run(a, lab, alice)
            during = asyncio.run(watch(f"/ws/runs/{run_id}/video", alice, 5))
        finally:
            agent.stop()
    assert all(f.run_id == 0 and f.station_id == station for f in idle)
    assert all(f.run_id == run_id and 0 <= f.run_t_s <= RUN_S + 0.2 for f in during)
