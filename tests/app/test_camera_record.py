"""Keeping a run's video: the course's policy (off by default), the recording, the download
(MJPEG in AVI), who may fetch it and the retention."""

from __future__ import annotations

import io
import os
import time
from collections.abc import Iterator
from pathlib import Path

import av
import httpx
import numpy as np
import pytest

from app.core.db import make_engine, make_sessionmaker
from app.realtime.camera_record import _mux, _open, _Recording
from app.services import services_of
from hardware.station.camera import VirtualCamera, pointer_angle
from hardware.station.camera_frames import encode_video_frame
from tests.support.api import bearer, wait_for_run
from tests.support.camera import SMALL, CameraAgent
from tests.support.factories import PULSE_RUN, Lab, make_lab
from tests.support.live import LiveServer, serve, settings_for, wait_online

RUN_S = 3.0


@pytest.fixture
def recording_lab(
    sqlite_url: str, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[tuple[LiveServer, Lab, CameraAgent, int]]:
    """A live server (its own var dir), a small lab, S01 filming; the course's id."""
    engine = make_engine(sqlite_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db)
    engine.dispose()
    var = tmp_path_factory.mktemp("var")
    with serve(settings_for(sqlite_url, var_dir=var)) as server:
        agent = CameraAgent(server.ws_url, lab.station_tokens["S01"])
        try:
            wait_online(server, 1)
            staff = bearer(server.base_url, "instructor", "instructor")
            course_id = httpx.get(f"{server.base_url}/api/v1/courses", headers=staff).json()[0][
                "id"
            ]
            yield server, lab, agent, course_id
        finally:
            agent.stop()


def _run(server: LiveServer, lab: Lab, headers: dict[str, str]) -> int:
    body = {**PULSE_RUN, "duration_s": RUN_S, "station_id": lab.station_ids["S01"]}
    run_id = int(
        httpx.post(f"{server.base_url}/api/v1/runs", json=body, headers=headers).json()["id"]
    )
    wait_for_run(server.base_url, headers, run_id, {"completed"}, 30)
    return run_id


def _video(server: LiveServer, run_id: int, headers: dict[str, str]) -> httpx.Response:
    deadline = time.monotonic() + 10  # the file is closed a moment after the run's end
    while True:
        reply = httpx.get(f"{server.base_url}/api/v1/runs/{run_id}/video", headers=headers)
        if reply.status_code != 404 or time.monotonic() > deadline:
            return reply
        time.sleep(0.2)


def test_nothing_is_recorded_by_default(
    recording_lab: tuple[LiveServer, Lab, CameraAgent, int],
) -> None:
    server, lab, _agent, course_id = recording_lab
    alice = bearer(server.base_url, "alice", "pw-alice")
    policy = httpx.get(f"{server.base_url}/api/v1/courses/{course_id}/video", headers=alice)
    assert policy.json() == {"recording": False, "retention_days": 7}
    run_id = _run(server, lab, alice)
    time.sleep(1.0)
    reply = httpx.get(f"{server.base_url}/api/v1/runs/{run_id}/video", headers=alice)
    assert reply.status_code == 404
    assert not list((server.settings.var_dir / "video").rglob("*.avi"))


def test_a_recorded_run_downloads_as_an_avi_in_step_with_its_samples(
    recording_lab: tuple[LiveServer, Lab, CameraAgent, int],
) -> None:
    """With recording on (the course's instructor), a run nobody watched is kept: an AVI of
    its camera's JPEGs, each at its run time, the pointer where the log says the motor was;
    team B may not fetch it; past the retention it is gone."""
    server, lab, agent, course_id = recording_lab
    base = server.base_url
    staff = bearer(base, "instructor", "instructor")
    alice = bearer(base, "alice", "pw-alice")
    carol = bearer(base, "carol", "pw-carol")
    url = f"{base}/api/v1/courses/{course_id}/video"
    refused = httpx.put(url, json={"recording": True}, headers=alice)
    assert refused.status_code == 404  # a student does not manage the course
    bad = httpx.put(url, json={"recording": True, "retention_days": 0}, headers=staff)
    assert bad.status_code == 422 and "retention_days" in bad.text
    on = httpx.put(url, json={"recording": True, "retention_days": 3}, headers=staff)
    assert on.json() == {"recording": True, "retention_days": 3}

    run_id = _run(server, lab, alice)
    reply = _video(server, run_id, alice)
    assert reply.status_code == 200, reply.text
    assert reply.headers["content-type"] == "video/x-msvideo"
    assert reply.content[:4] == b"RIFF" and reply.content[8:12] == b"AVI "
    with av.open(io.BytesIO(reply.content), "r") as video:
        stream = video.streams.video[0]
        assert stream.codec_context.name == "mjpeg"
        packets = [
            (float(p.pts * p.time_base), bytes(p))
            for p in video.demux(stream)
            if p.size and p.pts is not None and p.time_base is not None
        ]
    assert len(packets) >= 0.6 * RUN_S * 10, len(packets)  # from about the run's start
    data = httpx.get(f"{base}/api/v1/runs/{run_id}/data?format=json", headers=alice).json()["data"]
    t, y = np.asarray(data["t_s"]), np.asarray(data["y_deg"])
    for at, jpeg in packets[::5]:
        assert 0.0 <= at <= RUN_S + 0.2
        shown = pointer_angle(jpeg, agent.camera.geometry)
        assert shown is not None
        near = y[(t >= at - 0.1) & (t <= at + 0.1)]
        assert min(abs((shown - v + 180) % 360 - 180) for v in near) < 3.0
    assert _video(server, run_id, carol).status_code == 404

    recorder = services_of(server.app).camera.recorder
    assert recorder is not None
    path = recorder.path_of(course_id, run_id)
    old = time.time() - 4 * 86_400
    os.utime(path, (old, old))
    assert httpx.get(f"{base}/api/v1/runs/{run_id}/video", headers=alice).status_code == 404
    assert not path.exists()


def test_a_first_picture_taken_after_the_start_plays_at_its_run_time(tmp_path: Path) -> None:
    """The AVI muxer pads gaps only after its first chunk: the run's first picture (the probe,
    taken up to PROBE_S after the start) must still play at its run time, not at 0 s."""
    camera = VirtualCamera(SMALL, lambda: (0.0, ""))
    rec = _Recording(7, 1, 3, tmp_path / "run-7.avi")
    frames = [
        encode_video_frame(
            picture=camera.render(angle, ""),
            width=320,
            height=240,
            seq=i,
            captured_s=at,
            run_id=7,
            run_t_s=at,
        )
        for i, (at, angle) in enumerate([(0.18, 20.0), (0.2, 25.0), (0.3, 40.0)])
    ]
    container, stream = _open(rec.path, frames[0])
    for frame in frames:
        _mux(container, stream, rec, frame)
    container.close()
    with av.open(str(rec.path), "r") as video:
        played = [
            (float(p.pts * p.time_base), pointer_angle(bytes(p), camera.geometry))
            for p in video.demux(video.streams.video[0])
            if p.size and p.pts is not None and p.time_base is not None
        ]
    assert [at for at, _ in played] == [0.18, 0.2, 0.3]
    assert all(
        shown is not None and abs(shown - want) < 3.0
        for (_, shown), want in zip(played, [20.0, 25.0, 40.0], strict=True)
    )
