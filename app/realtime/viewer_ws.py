"""Browser and script viewers: ``/ws/runs/{id}`` (live samples) and ``/ws/stations``."""

from __future__ import annotations

import asyncio
import contextlib

from fastapi import APIRouter, WebSocket
from sqlalchemy.orm import Session, sessionmaker
from starlette.concurrency import run_in_threadpool
from starlette.websockets import WebSocketDisconnect, WebSocketState

from app.realtime import wsproto
from app.realtime.hub import Payload, Viewer
from app.runs import service as runs
from app.runs import storage
from app.runs.events import end_message
from app.runs.models import FINISHED, Run, RunData, RunStatus
from app.scheduling import queue_push
from app.services import Services, services_of
from app.users import service as users
from app.users.models import User
from hardware.station import frames, messages

router = APIRouter()
CLOSE_POLICY = 1008


def _viewer_user(websocket: WebSocket, db: Session) -> User | None:
    scheme, _, token = websocket.headers.get("authorization", "").partition(" ")
    token = token.strip() if scheme.lower() == "bearer" else websocket.query_params.get("token", "")
    if token:
        return users.user_for_api_token(db, token=token)
    if "session" not in websocket.scope:
        return None
    return users.session_user(db, session=websocket.session)


def _load(
    factory: sessionmaker[Session], websocket: WebSocket, run_id: int
) -> tuple[Run | None, RunData | None]:
    with factory() as db:
        user = _viewer_user(websocket, db)
        run = db.get(Run, run_id)
        if user is None or run is None or not runs.can_see(db, user=user, run=run):
            return None, None
        db.commit()
        return run, db.get(RunData, run_id) if run.status in FINISHED else None


def _hello(run: Run) -> str:
    return messages.encode(
        {
            "type": "run",
            "run_id": run.id,
            "status": run.status,
            "ts_ms": run.ts_ms,
            "duration_s": run.duration_s,
            "columns": list(messages.LOG_COLUMNS),
            "simulated": run.simulated,
            "station_id": run.station_id,
            "twin_of_station_id": run.twin_of_station_id,
        }
    )


def _stored_frame(data: RunData) -> bytes:
    columns = storage.unpack(data)
    return frames.encode_frame(
        run_id=data.run_id, seq=0, first_index=0, columns=columns, is_log=True
    )


async def _send(websocket: WebSocket, payload: Payload) -> None:
    if isinstance(payload, bytes):
        await websocket.send_bytes(payload)
    else:
        await websocket.send_text(payload)


async def _until_disconnect(websocket: WebSocket) -> None:
    with contextlib.suppress(WebSocketDisconnect, RuntimeError):
        while (await websocket.receive())["type"] != "websocket.disconnect":
            pass


async def _serve_viewer(websocket: WebSocket, viewer: Viewer) -> None:
    listen = asyncio.create_task(_until_disconnect(websocket))
    flush = asyncio.create_task(viewer.wait())
    await asyncio.wait({listen, flush}, return_when=asyncio.FIRST_COMPLETED)
    listen.cancel()
    viewer.cancel()


def _user_only(factory: sessionmaker[Session], websocket: WebSocket) -> User | None:
    with factory() as db:
        user = _viewer_user(websocket, db)
        db.commit()
        return user


@router.websocket("/ws/runs/{run_id}")
async def run_socket(websocket: WebSocket, run_id: int) -> None:
    """Live frames of a run: first what it produced so far, then live ones, then an end message.

    While the run is queued, ``{"type": "queue", "position", "eta"}`` messages say where it
    stands (first on connecting, then whenever that changes).

    A finished run is sent at once from storage (one LOG frame) followed by its end message.
    """
    services = services_of(websocket.app)
    await websocket.accept()
    run, data = await run_in_threadpool(_load, services.sessions, websocket, run_id)
    if run is not None and run.status not in FINISHED:
        writer = websocket.scope.get("extensions", {}).get(wsproto.EXTENSION)
        prologue = [_hello(run), *await _queue_prologue(services, run)]
        viewer = await services.live.watch(
            run_id, lambda p: _send(websocket, p), prologue=prologue, writer=writer
        )
        # The run may have ended between the load and the subscription: check once more.
        run, data = await run_in_threadpool(_load, services.sessions, websocket, run_id)
        if run is not None and run.status not in FINISHED:
            try:
                await _serve_viewer(websocket, viewer)
            finally:
                await services.live.unwatch(run_id, viewer)
            await _close(websocket)
            return
        await services.live.unwatch(run_id, viewer)
    if run is None:
        await websocket.close(code=CLOSE_POLICY, reason="no such run, or not yours")
        return
    await _send_stored(websocket, run, data)


async def _queue_prologue(services: Services, run: Run) -> list[Payload]:
    """A queued run's viewer first hears where it stands (later changes are pushed)."""
    if run.status != RunStatus.QUEUED:
        return []
    known = await services.forecasts.wait_for({run.id})
    if known is not None:
        estimate = known.get(run.id)
    else:
        estimate = await run_in_threadpool(
            queue_push.estimate_for,
            services.sessions,
            run_id=run.id,
            timeout_s=services.settings.agent_timeout_s,
        )
    return [queue_push.queue_message(estimate)] if estimate is not None else []


async def _send_stored(websocket: WebSocket, run: Run, data: RunData | None) -> None:
    with contextlib.suppress(WebSocketDisconnect, RuntimeError):
        await websocket.send_text(_hello(run))
        if data is not None:
            await websocket.send_bytes(_stored_frame(data))
        await websocket.send_text(end_message(run))
    await _close(websocket)


async def _close(websocket: WebSocket) -> None:
    if websocket.application_state != WebSocketState.DISCONNECTED:
        with contextlib.suppress(RuntimeError, WebSocketDisconnect):
            await websocket.close()


@router.websocket("/ws/stations")
async def stations_socket(websocket: WebSocket) -> None:
    """Every station's status, on connect and whenever it changes (``app.stations.feed``)."""
    services = services_of(websocket.app)
    await websocket.accept()
    user = await run_in_threadpool(_user_only, services.sessions, websocket)
    if user is None:
        await websocket.close(code=CLOSE_POLICY, reason="log in first")
        return
    viewer = await services.station_feed.subscribe(lambda p: _send(websocket, p))
    try:
        await _serve_viewer(websocket, viewer)
    finally:
        services.station_feed.unsubscribe(viewer)
        await _close(websocket)


# Shared with the lab wall's endpoint (app.realtime.wall_ws).
user_of, send_payload, serve_viewer, close_socket = _user_only, _send, _serve_viewer, _close
