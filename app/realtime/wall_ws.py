"""``/ws/lab``: the lab wall's stream, for instructors (format in ``app.realtime.wall``)."""

from __future__ import annotations

from fastapi import APIRouter, WebSocket
from starlette.concurrency import run_in_threadpool

from app.realtime import wsproto
from app.realtime.viewer_ws import CLOSE_POLICY, close_socket, send_payload, serve_viewer, user_of
from app.services import services_of

router = APIRouter()


@router.websocket("/ws/lab")
async def lab_socket(websocket: WebSocket) -> None:
    """Station snapshots and thinned samples of every running run; staff only (1008 else)."""
    services = services_of(websocket.app)
    await websocket.accept()
    user = await run_in_threadpool(user_of, services.sessions, websocket)
    if user is None or not user.is_staff:
        reason = "log in first" if user is None else "the lab wall is for instructors"
        await websocket.close(code=CLOSE_POLICY, reason=reason)
        return
    writer = websocket.scope.get("extensions", {}).get(wsproto.EXTENSION)
    viewer = await services.wall.subscribe(lambda p: send_payload(websocket, p), writer=writer)
    try:
        await serve_viewer(websocket, viewer)
    finally:
        services.wall.unsubscribe(viewer)
        await close_socket(websocket)
