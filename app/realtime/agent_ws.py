"""``/ws/agent``: the station agents' endpoint (protocol in ``hardware.station.messages``)."""

from __future__ import annotations

import asyncio
import logging
import uuid
from typing import Any

from fastapi import APIRouter, WebSocket
from starlette.concurrency import run_in_threadpool
from starlette.websockets import WebSocketDisconnect

from app.realtime import agent_db
from app.realtime.agent_session import AgentSession
from app.realtime.agents import AgentConnection
from hardware.station import messages

log = logging.getLogger(__name__)
router = APIRouter()
HELLO_TIMEOUT_S = 10.0


def _bearer(websocket: WebSocket) -> str | None:
    scheme, _, token = websocket.headers.get("authorization", "").partition(" ")
    return token.strip() if scheme.lower() == "bearer" and token.strip() else None


async def _receive_hello(websocket: WebSocket) -> dict[str, Any] | None:
    try:
        text = await asyncio.wait_for(websocket.receive_text(), HELLO_TIMEOUT_S)
        hello = messages.decode(text)
    except (TimeoutError, messages.MessageError, WebSocketDisconnect, KeyError):
        return None
    if hello.get("type") != "hello" or hello.get("protocol") != messages.PROTOCOL_VERSION:
        return None
    return hello


@router.websocket("/ws/agent")
async def agent_socket(websocket: WebSocket) -> None:
    """Authenticate a station's agent, then serve it until it goes away."""
    state = websocket.app.state
    token = _bearer(websocket)
    found = await run_in_threadpool(agent_db.authenticate, state.sessions, token) if token else None
    await websocket.accept()
    if found is None:
        await websocket.close(code=messages.CLOSE_UNAUTHORIZED, reason="unknown station token")
        return
    station_id, name = found
    hello = await _receive_hello(websocket)
    if hello is None:
        await websocket.close(code=messages.CLOSE_BAD_REQUEST, reason="expected hello, protocol 1")
        return
    conn = AgentConnection(station_id, uuid.uuid4().hex, websocket)
    session = AgentSession(conn=conn, state=state)
    await session.open(name=name, hello=hello)
    try:
        await session.serve()
    finally:
        await session.close()
