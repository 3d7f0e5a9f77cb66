"""Websocket handshakes from another origin's page are refused (attack tests, real sockets)."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Iterator
from typing import Any

import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.typing import Origin

from app.core.db import make_engine, make_sessionmaker
from hardware.station import messages
from tests.support.factories import make_lab
from tests.support.forms import session_cookie
from tests.support.live import LiveServer, serve, settings_for

EVIL = Origin("http://evil.example")
PORTAL = Origin("https://portal.example")
BROWSER_SOCKETS = ["/ws/lab", "/ws/stations", "/ws/runs/1"]


@pytest.fixture
def server(sqlite_url: str) -> Iterator[LiveServer]:
    """A live server with a small lab that also trusts pages of ``PORTAL``."""
    engine = make_engine(sqlite_url)
    with make_sessionmaker(engine)() as db:
        make_lab(db)
    engine.dispose()
    with serve(settings_for(sqlite_url, allowed_origins=f"{PORTAL}, http://other.example")) as s:
        yield s


async def _first_message(url: str, origin: Origin | None, headers: dict[str, str]) -> Any:
    async with connect(url, origin=origin, additional_headers=headers) as ws:
        return json.loads(await asyncio.wait_for(ws.recv(), 10))


async def _refusal(url: str, origin: Origin, headers: dict[str, str]) -> int:
    """The HTTP status of a refused handshake (fails if the handshake is accepted)."""
    with pytest.raises(InvalidStatus) as refused:
        async with connect(url, origin=origin, additional_headers=headers):
            pass
    return refused.value.response.status_code


def test_a_foreign_page_cannot_read_the_instructors_lab_stream(server: LiveServer) -> None:
    """With the instructor's cookie, a handshake from another origin is refused (403)."""
    cookie = session_cookie(server.base_url, "instructor", "instructor")
    assert asyncio.run(_refusal(f"{server.ws_url}/ws/lab", EVIL, cookie)) == 403


@pytest.mark.parametrize("path", BROWSER_SOCKETS)
def test_every_browser_socket_checks_the_origin(server: LiveServer, path: str) -> None:
    """The run stream, the stations feed and the lab wall all refuse a foreign origin,
    also a sandboxed page's ``null`` origin."""
    cookie = session_cookie(server.base_url, "instructor", "instructor")
    assert asyncio.run(_refusal(f"{server.ws_url}{path}", EVIL, cookie)) == 403
    assert asyncio.run(_refusal(f"{server.ws_url}{path}", Origin("null"), cookie)) == 403


def test_the_own_origin_and_listed_origins_are_served(server: LiveServer) -> None:
    """The lab's own pages and NXTLAB_ALLOWED_ORIGINS' pages get the wall's snapshot."""
    cookie = session_cookie(server.base_url, "instructor", "instructor")
    url = f"{server.ws_url}/ws/lab"
    for origin in (Origin(server.base_url), PORTAL):
        assert asyncio.run(_first_message(url, origin, cookie))["type"] == "stations"


def test_clients_without_an_origin_are_still_served(server: LiveServer) -> None:
    """Scripts and agents send no Origin: a script with the cookie reads the wall, and an
    agent's handshake reaches the token check (closed as unauthorized, not refused)."""
    cookie = session_cookie(server.base_url, "instructor", "instructor")
    first = asyncio.run(_first_message(f"{server.ws_url}/ws/lab", None, cookie))
    assert first["type"] == "stations"

    async def agent_with_a_wrong_token() -> int | None:
        headers = {"Authorization": "Bearer not-a-station-token"}
        async with connect(f"{server.ws_url}/ws/agent", additional_headers=headers) as ws:
            with pytest.raises(ConnectionClosed) as closed:
                await ws.recv()
        return closed.value.rcvd.code if closed.value.rcvd else None

    assert asyncio.run(agent_with_a_wrong_token()) == messages.CLOSE_UNAUTHORIZED
