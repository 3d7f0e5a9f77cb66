"""The video websockets: the agents' ``/ws/agent/video`` and the viewers' endpoints.

- ``/ws/agent/video`` (station token, as ``/ws/agent``): binary frames (``camera_frames``) from
  the agent; the server answers ``{"type": "video", "on": bool, "max_fps": float | null}`` when
  somebody starts or stops watching (``app.realtime.camera``). A frame that does not decode is
  dropped (and logged).
- ``/ws/runs/{id}/video``: the pictures captured during the run, for those who may see the run
  (its team, staff). First ``{"type": "camera", "station_id", "run_id", "state": "live"}``, then
  binary frames, and ``{"type": "camera", "state": "ended"}`` once the station has moved on
  (the socket closes); a run that is over, simulated or not on a station yet gets
  ``{"type": "camera", "state": "none", "detail": why}`` and the socket closes (1000).
- ``/ws/stations/{id}/video``: every picture of the station, for staff only.
- ``/ws/lab/video``: every station's thumbnails (≤ 1 picture/s each), for staff only.

Refusals close with 1008 and the reason, as ``/ws/runs/{id}`` does.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Awaitable, Callable

from fastapi import APIRouter, WebSocket
from sqlalchemy.orm import Session, sessionmaker
from starlette.concurrency import run_in_threadpool
from starlette.websockets import WebSocketDisconnect

from app.realtime import agent_db, wsproto
from app.realtime.camera import RANK, THUMB_FPS, CameraRelay, Want
from app.realtime.hub import Viewer
from app.realtime.viewer_ws import CLOSE_POLICY, close_socket, send_payload, serve_viewer, user_of
from app.runs import service as runs
from app.runs.models import FINISHED, Run
from app.services import services_of
from hardware.station import messages
from hardware.station.camera_frames import VideoFrameError, decode_video_frame

log = logging.getLogger(__name__)
router = APIRouter()


def _bearer(websocket: WebSocket) -> str | None:
    scheme, _, token = websocket.headers.get("authorization", "").partition(" ")
    return token.strip() if scheme.lower() == "bearer" and token.strip() else None


@router.websocket("/ws/agent/video")
async def agent_video_socket(websocket: WebSocket) -> None:
    """A station agent's video link (see the module)."""
    services = services_of(websocket.app)
    token = _bearer(websocket)
    found = (
        await run_in_threadpool(agent_db.authenticate, services.sessions, token) if token else None
    )
    await websocket.accept()
    if found is None:
        await websocket.close(code=messages.CLOSE_UNAUTHORIZED, reason="unknown station token")
        return
    station_id, _ = found
    await _serve_link(websocket, services.camera, station_id)


def _video_message(want: Want) -> str:
    max_fps = THUMB_FPS if want == "thumbs" else None
    return messages.encode({"type": "video", "on": want != "off", "max_fps": max_fps})


async def _serve_link(websocket: WebSocket, relay: CameraRelay, station_id: int) -> None:
    state: dict[str, Want] = {"want": "all"}  # what the agent assumes until told otherwise
    loop = asyncio.get_running_loop()
    sends: set[asyncio.Task[None]] = set()

    def tell(want: Want) -> None:
        if state["want"] == want:
            return
        state["want"] = want
        task = loop.create_task(_send_quietly(websocket, _video_message(want)))
        sends.add(task)
        task.add_done_callback(sends.discard)

    def asked(want: Want) -> None:  # a viewer came: more pictures, never fewer
        if RANK[want] > RANK[state["want"]]:
            tell(want)

    link = await relay.attach(station_id, asked)
    bad = 0
    reason = "the station's camera link closed"
    try:
        while (event := await websocket.receive())["type"] != "websocket.disconnect":
            payload = event.get("bytes")
            if payload is None:
                continue
            try:
                frame = decode_video_frame(payload)
            except VideoFrameError as err:
                bad += 1
                if bad in (1, 100, 10_000):
                    log.warning(
                        "station %s: video frame dropped (%s; %d so far)", station_id, err, bad
                    )
                continue
            if frame.lost:
                reason = frame.reason or "camera lost"
            tell(await relay.ingest(link, payload))
    except (WebSocketDisconnect, RuntimeError):
        pass
    finally:
        await relay.detach(link, reason)
        for task in list(sends):
            task.cancel()


async def _send_quietly(websocket: WebSocket, text: str) -> None:
    try:
        await websocket.send_text(text)
    except (RuntimeError, WebSocketDisconnect, OSError) as err:
        log.debug("video link gone (%s)", err)


def _run_for(
    factory: sessionmaker[Session], websocket: WebSocket, run_id: int
) -> tuple[Run | None, str | None]:
    """(the run if the viewer may see it, why there is no video of it or None)."""
    user = user_of(factory, websocket)
    with factory() as db:
        run = db.get(Run, run_id)
        if user is None or run is None or not runs.can_see(db, user=user, run=run):
            return None, None
        db.expunge(run)
    if run.twin_of_station_id is not None or (run.simulated and run.station_id is None):
        return run, "a simulated run has no camera"
    if run.status in FINISHED:
        return run, "the run is over (its video is not kept)"
    if run.station_id is None:
        return run, "the run has no station yet"
    return run, None


async def _watch(
    websocket: WebSocket,
    hello: dict[str, object],
    subscribe: Callable[[], Awaitable[Viewer]],
    unsubscribe: Callable[[Viewer], Awaitable[None]],
) -> None:
    await websocket.send_text(messages.encode({"type": "camera", "state": "live", **hello}))
    viewer = await subscribe()
    try:
        await serve_viewer(websocket, viewer)
    finally:
        await unsubscribe(viewer)
        await close_socket(websocket)


@router.websocket("/ws/runs/{run_id}/video")
async def run_video_socket(websocket: WebSocket, run_id: int) -> None:
    """The pictures of one run, for those who may see the run (see the module)."""
    services = services_of(websocket.app)
    await websocket.accept()
    run, why = await run_in_threadpool(_run_for, services.sessions, websocket, run_id)
    if run is None:
        await websocket.close(code=CLOSE_POLICY, reason="no such run, or not yours")
        return
    if why is not None or run.station_id is None:
        message = {"type": "camera", "state": "none", "run_id": run_id, "detail": why}
        await _send_quietly(websocket, messages.encode(message))
        await close_socket(websocket)
        return
    station_id, relay = run.station_id, services.camera
    writer = websocket.scope.get("extensions", {}).get(wsproto.EXTENSION)
    await _watch(
        websocket,
        {"station_id": station_id, "run_id": run_id},
        lambda: relay.watch(
            station_id, lambda p: send_payload(websocket, p), run_id=run_id, writer=writer
        ),
        lambda viewer: relay.unwatch(station_id, viewer),
    )


@router.websocket("/ws/stations/{station_id}/video")
async def station_video_socket(websocket: WebSocket, station_id: int) -> None:
    """Every picture of a station, idle or not: staff only (1008 else)."""
    services = services_of(websocket.app)
    await websocket.accept()
    user = await run_in_threadpool(user_of, services.sessions, websocket)
    if user is None or not user.is_staff:
        reason = "log in first" if user is None else "a station's camera is for the lab's staff"
        await websocket.close(code=CLOSE_POLICY, reason=reason)
        return
    relay = services.camera
    writer = websocket.scope.get("extensions", {}).get(wsproto.EXTENSION)
    await _watch(
        websocket,
        {"station_id": station_id, "run_id": None},
        lambda: relay.watch(
            station_id, lambda p: send_payload(websocket, p), run_id=None, writer=writer
        ),
        lambda viewer: relay.unwatch(station_id, viewer),
    )


@router.websocket("/ws/lab/video")
async def wall_video_socket(websocket: WebSocket) -> None:
    """Every station's thumbnails for the lab wall: staff only (1008 else)."""
    services = services_of(websocket.app)
    await websocket.accept()
    user = await run_in_threadpool(user_of, services.sessions, websocket)
    if user is None or not user.is_staff:
        reason = "log in first" if user is None else "the lab wall is for instructors"
        await websocket.close(code=CLOSE_POLICY, reason=reason)
        return
    relay = services.camera
    writer = websocket.scope.get("extensions", {}).get(wsproto.EXTENSION)
    await _watch(
        websocket,
        {"station_id": None, "run_id": None},
        lambda: relay.watch_wall(lambda p: send_payload(websocket, p), writer=writer),
        relay.unwatch_wall,
    )
