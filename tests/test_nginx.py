"""deploy/nginx/nxtlab.conf in front of a live server: Debian's nginx, run by the test itself."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest
from websockets.asyncio.client import connect
from websockets.typing import Origin

from app.core.db import make_engine, make_sessionmaker
from app.main import MIB
from hardware.station.agent import StationConfig
from hardware.station.frames import decode_frame
from tests.support.api import bearer, read_run
from tests.support.factories import PULSE_RUN, Lab, make_lab
from tests.support.forms import session_cookie
from tests.support.live import Agents, LiveServer, OnLocalhost, serve, settings_for
from tests.support.nginx import SITES, require_nginx, run_nginx
from tests.support.patience import patient

SITE = SITES / "nxtlab.conf"
SHORT_RUN = {**PULSE_RUN, "duration_s": 2.0}
CLASS_ROW = b"student,Student Name,student@uni.example,A,Team 1\n"


@dataclass(frozen=True)
class Proxied(OnLocalhost):
    """A live server with the small lab, and nginx in front of it on ``port``."""

    server: LiveServer
    lab: Lab
    port: int


@pytest.fixture
def proxied(sqlite_url: str, tmp_path: Path) -> Iterator[Proxied]:
    """nginx with deploy/nginx/nxtlab.conf in front of a live server with the small lab."""
    require_nginx()
    engine = make_engine(sqlite_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db)
    engine.dispose()
    with (
        serve(settings_for(sqlite_url)) as server,
        run_nginx(tmp_path, SITE, {"127.0.0.1:8000": server.port}) as port,
    ):
        yield Proxied(server, lab, port)


async def _watch(
    proxied: Proxied, cookie: dict[str, str], run_id: int, *, on_queued: Callable[[], None]
) -> list[Any]:
    """What a run page receives, up to the end message; ``on_queued`` is called once the page
    has been told its run is queued."""
    received: list[Any] = []
    url = f"{proxied.ws_url}/ws/runs/{run_id}"
    origin = Origin(proxied.base_url)
    async with connect(url, origin=origin, additional_headers=cookie, compression=None) as ws:
        async for message in ws:
            received.append(json.loads(message) if isinstance(message, str) else message)
            if len(received) == 1:
                on_queued()
            if isinstance(received[-1], dict) and received[-1]["type"] == "end":
                break
    return received


def test_a_page_and_the_api_answer_through_nginx(proxied: Proxied) -> None:
    """The login page and an authenticated API call answer through the proxy."""
    page = httpx.get(f"{proxied.base_url}/login")
    headers = bearer(proxied.base_url, "instructor", "instructor")
    stations = httpx.get(f"{proxied.base_url}/api/v1/stations", headers=headers)
    assert page.status_code == 200
    assert page.headers["server"].startswith("nginx")
    assert 'name="csrf_token"' in page.text
    assert "content-security-policy" in page.headers
    assert stations.status_code == 200, stations.text
    assert sorted(s["name"] for s in stations.json()) == ["S01", "S02"]


def test_a_station_runs_and_a_page_watches_live_through_nginx(proxied: Proxied) -> None:
    """A queued run's page (session cookie, the page's Origin) and then a station agent connect
    through nginx: the run completes and the page gets its live frames and the end message."""
    headers = bearer(proxied.base_url, "alice", "pw-alice")
    created = httpx.post(f"{proxied.base_url}/api/v1/runs", json=SHORT_RUN, headers=headers)
    assert created.status_code == 201, created.text
    run_id = created.json()["id"]
    cookie = session_cookie(proxied.base_url, "alice", "pw-alice")
    station = StationConfig(token=proxied.lab.station_tokens["S01"], name="S01")
    agents: list[Agents] = []

    def connect_station() -> None:
        agents.append(Agents(proxied.ws_url, [station]))

    try:
        watching = _watch(proxied, cookie, run_id, on_queued=connect_station)
        received = asyncio.run(asyncio.wait_for(watching, patient(30)))
    finally:
        for started in agents:
            started.stop()
    assert received[0]["type"] == "run" and received[0]["status"] == "queued"
    assert received[-1] == {"type": "end", "status": "completed", "reason": None, "n_samples": 200}
    live = [decode_frame(m) for m in received if isinstance(m, bytes)]
    assert len(live) > 5, "the live stream arrived in one lump, not live"
    assert sum(f.n_samples for f in live) == 200
    run = read_run(proxied.base_url, headers, run_id)
    assert (run["status"], run["station_id"]) == ("completed", proxied.lab.station_ids["S01"])


def test_nginx_passes_the_apps_largest_bodies_and_refuses_larger_ones(proxied: Proxied) -> None:
    """A 2 MB class list and a 16 MiB fit (the app's largest cap) reach the app, which answers
    them itself; one byte more is refused by nginx (its own 413 page, not the app's JSON)."""
    headers = bearer(proxied.base_url, "instructor", "instructor")
    course_id = httpx.get(f"{proxied.base_url}/api/v1/courses", headers=headers).json()[0]["id"]
    class_list = (b"username,display_name,email,group,team\n" + CLASS_ROW * 40_000)[:2_000_000]
    imported = httpx.post(
        f"{proxied.base_url}/api/v1/courses/{course_id}/import",
        params={"dry_run": "true"},
        content=class_list,
        headers={**headers, "Content-Type": "text/csv"},
    )
    fits = f"{proxied.base_url}/api/v1/fits"
    json_headers = {**headers, "Content-Type": "application/json"}
    at_cap = httpx.post(fits, content=b" " * (16 * MIB), headers=json_headers, timeout=60)
    over = httpx.post(fits, content=b" " * (16 * MIB + 1), headers=json_headers, timeout=60)
    assert imported.status_code == 422
    assert "larger than 1000 kB" in imported.text  # the app's own check, past nginx
    assert at_cap.status_code == 422
    assert at_cap.headers["content-type"] == "application/json"
    assert over.status_code == 413
    assert over.headers["content-type"].startswith("text/html")
    assert "nginx" in over.text
