"""``/ws/agent``: the station agents' endpoint (protocol in ``hardware.station.messages``).

A connection is registered only inside the ``try``/``finally`` that unregisters it: whatever
goes wrong with one connection (a malformed hello, an invalid message, a failure while
opening), it never stays registered, and the station's next valid hello is welcomed.
"""

from __future__ import annotations

import asyncio
import logging
import uuid

from fastapi import APIRouter, WebSocket
from starlette.concurrency import run_in_threadpool
from starlette.websockets import WebSocketDisconnect

from app.realtime import agent_db
from app.realtime import agent_messages as wire
from app.realtime.agent_session import AgentSession
from app.realtime.agents import AgentConnection
from app.services import services_of
from hardware.station import messages

log = logging.getLogger(__name__)
router = APIRouter()
HELLO_TIMEOUT_S = 10.0


def _bearer(websocket: WebSocket) -> str | None:
    scheme, _, token = websocket.headers.get("authorization", "").partition(" ")
    return token.strip() if scheme.lower() == "bearer" and token.strip() else None


async def _receive_hello(websocket: WebSocket) -> wire.Hello | None:
    """The validated hello; None when the agent left first. Raises ``BadMessage``."""
    try:
        event = await asyncio.wait_for(websocket.receive(), HELLO_TIMEOUT_S)
    except TimeoutError as err:
        raise wire.BadMessage(f"no hello within {HELLO_TIMEOUT_S:g} s") from err
    except (WebSocketDisconnect, RuntimeError):
        return None
    if event["type"] == "websocket.disconnect":
        return None
    if event.get("text") is None:
        raise wire.BadMessage("expected a hello text message")
    return wire.parse_hello(event["text"])


@router.websocket("/ws/agent")
async def agent_socket(websocket: WebSocket) -> None:
    """Authenticate a station's agent, then serve it until it goes away."""
    services = services_of(websocket.app)
    token = _bearer(websocket)
    found = (
        await run_in_threadpool(agent_db.authenticate, services.sessions, token) if token else None
    )
    await websocket.accept()
    if found is None:
        await websocket.close(code=messages.CLOSE_UNAUTHORIZED, reason="unknown station token")
        return
    station_id, name = found
    try:
        hello = await _receive_hello(websocket)
    except wire.BadMessage as err:
        log.warning("station %s: hello refused, %s", station_id, err.reason)
        reason = wire.close_reason(err.reason)
        await websocket.close(code=messages.CLOSE_BAD_REQUEST, reason=reason)
        return
    if hello is None:
        return
    conn = AgentConnection(station_id, uuid.uuid4().hex, websocket)
    session = AgentSession(conn=conn, services=services)
    try:
        await session.open(name=name, hello=hello)
        await session.serve()
    finally:
        await session.close()
