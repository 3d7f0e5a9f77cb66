"""``/ws/stations``: every station's status, pushed to the browsers that show it.

One ``StationFeed`` per server process serves every ``/ws/stations`` viewer (the instructor's
Stations page, the students' station pickers). The hub's ``stations_changed`` (agents coming
and going, runs starting and ending, maintenance; from any process) marks the list dirty; the
feed then reads it once for all viewers and sends it when it differs from the last one sent.
While anyone watches it also looks every ``REFRESH_S`` (a station falling silent turns offline
without an event). Messages, JSON text::

    {"type": "stations.changed", "server_time": ISO, "stations": [StationRead, ...]}
        (on connect, then on every change; StationRead as ``GET /api/v1/stations``)

``last_seen_at`` alone changing (every heartbeat) is not a change; it is sent with the next one,
or after ``RESEND_S`` at the latest.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging

from sqlalchemy.orm import Session, sessionmaker
from starlette.concurrency import run_in_threadpool

from app.core.db import utcnow
from app.core.settings import Settings
from app.realtime.hub import Hub, Payload, Sender, Viewer, fan_out
from app.stations import calibration, service
from app.stations.schemas import StationRead

log = logging.getLogger(__name__)
REFRESH_S = 2.0
RESEND_S = 30.0


def read_all(db: Session, *, timeout_s: float) -> list[StationRead]:
    """Every station by name, with its derived status, baseline and last health check."""
    baselines = calibration.baselines(db)
    return [
        service.to_read_with_health(s, baseline=baselines.get(s.id), timeout_s=timeout_s)
        for s in service.list_stations(db)
    ]


class StationFeed:
    """All ``/ws/stations`` viewers of this process and the station list they share."""

    def __init__(self, *, hub: Hub, sessions: sessionmaker[Session], settings: Settings) -> None:
        self.hub, self.sessions, self.settings = hub, sessions, settings
        self._viewers: set[Viewer] = set()
        self._message: str | None = None
        self._compare: str | None = None
        self._sent_at = 0.0
        self._dirty = True
        self._wake = asyncio.Event()
        self._task: asyncio.Task[None] | None = None
        self._stopping = False
        hub.station_listeners.append(self.changed)

    def changed(self) -> None:
        """Some station changed: read the list again now."""
        self._dirty = True
        self._wake.set()

    async def subscribe(self, send: Sender) -> Viewer:
        """A new viewer: the current list first, then every change."""
        if self._dirty or self._message is None or not self._running():
            await self._refresh()
        backlog: list[Payload] = [self._message] if self._message else []
        viewer = Viewer(send, max_frames=self.hub.max_frames, backlog=backlog)
        self._viewers.add(viewer)
        if not self._running():
            self._stopping = False
            self._task = asyncio.create_task(self._run(), name="station-feed")
        return viewer

    def unsubscribe(self, viewer: Viewer) -> None:
        """Remove a viewer and stop its sender; the feed stops with the last viewer."""
        self._viewers.discard(viewer)
        viewer.cancel()
        if not self._viewers:
            self._wake.set()

    async def stop(self) -> None:
        """End the feed after its current pass (never mid-way through a database read)."""
        self._stopping = True
        self._wake.set()
        if self._task is not None:
            with contextlib.suppress(asyncio.CancelledError):
                await self._task

    def _running(self) -> bool:
        return self._task is not None and not self._task.done()

    async def _run(self) -> None:
        while self._viewers and not self._stopping:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._wake.wait(), REFRESH_S)
            self._wake.clear()
            if not self._viewers or self._stopping:
                return
            try:
                await self._refresh()
            except Exception:
                log.exception("station feed pass failed; retrying on the next one")

    async def _refresh(self) -> None:
        self._dirty = False
        stations = await run_in_threadpool(self._build)
        compare = json.dumps(
            [s.model_dump(mode="json", exclude={"last_seen_at"}) for s in stations]
        )
        now = asyncio.get_running_loop().time()
        self._message = json.dumps(
            {
                "type": "stations.changed",
                "server_time": utcnow().isoformat(),
                "stations": [s.model_dump(mode="json") for s in stations],
            }
        )
        if compare == self._compare and now - self._sent_at < RESEND_S:
            return
        self._compare, self._sent_at = compare, now
        fan_out(self._viewers, self._message)

    def _build(self) -> list[StationRead]:
        with self.sessions() as db:
            stations = read_all(db, timeout_s=self.settings.agent_timeout_s)
            db.rollback()
            return stations
