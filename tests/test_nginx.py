"""deploy/nginx/nxtlab.conf in front of a live server: Debian's nginx, run by the test itself."""

from __future__ import annotations

import asyncio
import json
import os
import re
import signal
import socket
import subprocess
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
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
from tests.support.live import Agents, LiveServer, OnLocalhost, free_port, serve, settings_for
from tests.support.patience import patient

ROOT = Path(__file__).resolve().parents[1]
SITE = ROOT / "deploy" / "nginx" / "nxtlab.conf"
NGINX = Path("/usr/sbin/nginx")
SHORT_RUN = {**PULSE_RUN, "duration_s": 2.0}
CLASS_ROW = b"student,Student Name,student@uni.example,A,Team 1\n"

# The top level around the site: everything nginx writes stays in the test's directory, so it
# runs without root. Started as root, its worker must be root too to reach that directory.
MAIN_CONF = """\
{user}
worker_processes 1;
worker_shutdown_timeout 5s;
pid {dir}/nginx.pid;
error_log {dir}/error.log warn;
events {{
    worker_connections 256;
}}
http {{
    access_log {dir}/access.log;
    client_body_temp_path {dir}/client_body;
    proxy_temp_path {dir}/proxy;
    fastcgi_temp_path {dir}/fastcgi;
    uwsgi_temp_path {dir}/uwsgi;
    scgi_temp_path {dir}/scgi;
    include {site};
}}
"""


@dataclass(frozen=True)
class Proxied(OnLocalhost):
    """A live server with the small lab, and nginx in front of it on ``port``."""

    server: LiveServer
    lab: Lab
    port: int


def _require_nginx() -> None:
    """Without Debian's nginx fail in CI (never skip silently there), else skip."""
    if not NGINX.exists():
        message = f"{NGINX} is missing: apt-get install -y --no-install-recommends nginx"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)


def _site(upstream_port: int, listen_port: int) -> str:
    """The deployed site with only its upstream and its listening port moved to the test's."""
    text = SITE.read_text()
    for active, replacement in (
        ("server 127.0.0.1:8000;", f"server 127.0.0.1:{upstream_port};"),
        ("listen 80;", f"listen 127.0.0.1:{listen_port};"),
    ):
        pattern = rf"(?m)^([ \t]*){re.escape(active)}"
        text, n = re.subn(pattern, rf"\g<1>{replacement}", text)
        assert n == 1, f"{SITE.name} should have one active `{active}`, has {n}"
    return text


def _wait_until_listening(process: subprocess.Popen[bytes], port: int, log: Path) -> None:
    deadline = time.monotonic() + patient(20)
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise RuntimeError(f"nginx exited: {log.read_text(errors='replace')}")
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=1):
                return
        except OSError:
            time.sleep(0.05)
    raise TimeoutError(f"nginx did not listen on {port}: {log.read_text(errors='replace')}")


@contextmanager
def _nginx(directory: Path, upstream_port: int) -> Iterator[int]:
    """Run nginx with the site in front of ``upstream_port``; yields the port nginx listens on.
    Stops it gracefully (SIGQUIT) when the block ends."""
    port = free_port()
    site = directory / "nxtlab.conf"
    site.write_text(_site(upstream_port, port))
    conf = directory / "nginx.conf"
    user = "user root;" if os.geteuid() == 0 else ""
    conf.write_text(MAIN_CONF.format(user=user, dir=directory, site=site))
    log = directory / "error.log"
    with (directory / "nginx.out").open("wb") as out:
        process = subprocess.Popen(
            [NGINX, "-p", f"{directory}/", "-e", log, "-c", conf, "-g", "daemon off;"],
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    try:
        _wait_until_listening(process, port, log)
        yield port
    finally:
        process.send_signal(signal.SIGQUIT)
        try:
            process.wait(timeout=patient(15))
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


@pytest.fixture
def proxied(sqlite_url: str, tmp_path: Path) -> Iterator[Proxied]:
    """nginx with deploy/nginx/nxtlab.conf in front of a live server with the small lab."""
    _require_nginx()
    engine = make_engine(sqlite_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db)
    engine.dispose()
    with serve(settings_for(sqlite_url)) as server, _nginx(tmp_path, server.port) as port:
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
