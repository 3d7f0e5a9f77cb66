"""Requests to a station's agent from any server process: the station's control channel.

The process that holds a station's agent connection listens on ``station:{id}`` (``attach``);
anyone may send it a :class:`Request` (``send``), or ask and wait for the answer (``ask``,
identify). No listener means no process holds the station's agent: the station is offline.

Requests, JSON on the channel::

    {"op": "assign", "run_id": int, "spec": {...}}   the dispatcher claimed the run for it
    {"op": "cancel", "run_id": int}                   stop the run (a cancel, an abort)
    {"op": "forget", "run_id": int}                   the server took the run back (watchdog)
    {"op": "identify", "reply": "reply:…"}            beep; answer on the reply channel
    {"op": "replaced", "connection_id": str}          a newer connection of the station opened
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import uuid
from collections.abc import Awaitable, Callable
from dataclasses import asdict, dataclass
from enum import Enum
from typing import Any, Literal

from app.realtime.bus import EventBus, Unsubscribe

log = logging.getLogger(__name__)
Op = Literal["assign", "cancel", "forget", "identify", "replaced"]


@dataclass(frozen=True)
class Request:
    """One request to a station's owner (see the module)."""

    op: Op
    run_id: int | None = None
    spec: dict[str, Any] | None = None
    connection_id: str | None = None
    reply: str | None = None

    def encode(self) -> bytes:
        return json.dumps({k: v for k, v in asdict(self).items() if v is not None}).encode()

    @classmethod
    def decode(cls, body: bytes) -> Request | None:
        try:
            fields = json.loads(body)
            return cls(**fields) if isinstance(fields, dict) else None
        except (ValueError, TypeError):
            return None


class Offline(Enum):
    """No process holds the station's agent."""

    OFFLINE = "offline"


OFFLINE = Offline.OFFLINE
Handler = Callable[[Request], Awaitable[dict[str, Any] | None]]


def _channel(station_id: int) -> str:
    return f"station:{station_id}"


class StationControl:
    """Sends requests to stations' owners, and serves the requests of this process's agents."""

    def __init__(self, bus: EventBus) -> None:
        self.bus = bus
        self._tasks: set[asyncio.Task[None]] = set()

    async def attach(self, station_id: int, handler: Handler) -> Unsubscribe:
        """Serve the station's requests with ``handler`` (its answer goes to the asker)."""

        def receive(body: bytes) -> None:
            request = Request.decode(body)
            if request is None:
                log.warning("station %s: unreadable control request ignored", station_id)
                return
            task = asyncio.create_task(self._serve(handler, request))
            self._tasks.add(task)
            task.add_done_callback(self._tasks.discard)

        return await self.bus.subscribe(_channel(station_id), receive)

    async def _serve(self, handler: Handler, request: Request) -> None:
        try:
            answer = await handler(request)
        except Exception:
            log.exception("control request %s failed", request.op)
            return
        if request.reply is not None and answer is not None:
            await self.bus.publish(request.reply, json.dumps(answer).encode())

    async def send(self, station_id: int, request: Request) -> bool:
        """Send ``request``; False when no process holds the station's agent."""
        return await self.bus.publish(_channel(station_id), request.encode()) > 0

    async def ask(
        self, station_id: int, request: Request, timeout_s: float
    ) -> dict[str, Any] | Offline | None:
        """Send ``request`` and wait ≤ ``timeout_s`` for the owner's answer: the answer,
        ``OFFLINE`` when no process holds the agent, None when no answer came in time."""
        reply = f"reply:{uuid.uuid4().hex}"
        answer: asyncio.Future[bytes] = asyncio.get_running_loop().create_future()

        def receive(body: bytes) -> None:
            if not answer.done():
                answer.set_result(body)

        unsubscribe = await self.bus.subscribe(reply, receive)
        try:
            asked = Request(request.op, request.run_id, request.spec, request.connection_id, reply)
            if not await self.send(station_id, asked):
                return OFFLINE
            body = await asyncio.wait_for(answer, timeout_s)
        except TimeoutError:
            return None
        finally:
            await unsubscribe()
        parsed = json.loads(body)
        return parsed if isinstance(parsed, dict) else None

    async def stop(self) -> None:
        """Cancel the requests still being served."""
        for task in list(self._tasks):
            task.cancel()
        for task in list(self._tasks):
            with contextlib.suppress(asyncio.CancelledError):
                await task
