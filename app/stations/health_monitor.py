"""The periodic health check: a background task of the server process.

Every few seconds it looks for stations that are due and queues a health run for each (the
dispatcher then gives it to the station before any student's run). Due is a connected, idle,
calibrated station not in maintenance whose last check is older than ``health_interval_s``,
or, when it is faulted by a failed check or a lost run, older than ``health_retry_s`` (so a
station that recovers returns to service by itself, and a broken one is not tested without
pause). ``health_interval_s = 0`` disables the task.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable
from datetime import datetime, timedelta

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker
from starlette.concurrency import run_in_threadpool

from app.core.db import utcnow
from app.core.settings import Settings
from app.realtime import agent_db
from app.runs.models import RunPurpose
from app.stations import calibration
from app.stations.models import Station

log = logging.getLogger(__name__)
MAX_TICK_S = 30.0


def due_station_ids(
    db: Session, *, connected: set[int], now: datetime, settings: Settings
) -> list[int]:
    """The stations in ``connected`` (idle agents) that are due for a health check now."""
    found = db.scalars(
        select(Station).where(
            Station.id.in_(connected),
            Station.in_maintenance.is_(False),
            Station.current_run_id.is_(None),
        )
    ).all()
    with_baseline = calibration.baselines(db)
    return [
        s.id
        for s in found
        if s.id in with_baseline
        and _due(s, now, settings)
        and calibration.active_system_run(db, station_id=s.id) is None
    ]


def _due(station: Station, now: datetime, settings: Settings) -> bool:
    if station.fault_reason and not calibration.auto_cleared(station.fault_reason):
        return False  # an instructor's matter (a failed calibration)
    wait_s = settings.health_retry_s if station.fault_reason else settings.health_interval_s
    last = station.last_health_at
    return last is None or now - last >= timedelta(seconds=wait_s)


def queue_due_checks(
    factory: sessionmaker[Session], *, connected: set[int], settings: Settings
) -> list[int]:
    """Queue a health run on every due station (worker thread); returns the run ids."""
    with factory() as db:
        run_ids = []
        for station_id in due_station_ids(db, connected=connected, now=utcnow(), settings=settings):
            station = db.get(Station, station_id)
            assert station is not None
            run = calibration.queue(
                db,
                station=station,
                purpose=RunPurpose.HEALTH,
                user=None,
                tolerance=settings.health_tolerance,
            )
            run_ids.append(run.id)
        db.commit()
        return run_ids


class HealthMonitor:
    """Queues due health checks every tick and wakes the dispatcher for them."""

    def __init__(
        self, *, sessions: sessionmaker[Session], settings: Settings, wake: Callable[[], None]
    ) -> None:
        self.sessions, self.settings, self._wake_dispatcher = sessions, settings, wake
        self._wake = asyncio.Event()
        self._task: asyncio.Task[None] | None = None
        self._stopping = False

    @property
    def tick_s(self) -> float:
        """Seconds between looks: a quarter of the shorter period, within 0.1–30 s."""
        shortest = min(self.settings.health_interval_s, self.settings.health_retry_s)
        return min(max(shortest / 4, 0.1), MAX_TICK_S)

    def start(self) -> None:
        """Start the task, unless health checks are disabled (idempotent)."""
        if self._task is None and self.settings.health_interval_s > 0:
            self._stopping = False
            self._task = asyncio.create_task(self._loop(), name="health-monitor")

    async def stop(self) -> None:
        """Stop after the current look (never mid-transaction)."""
        if self._task is not None:
            self._stopping = True
            self._wake.set()
            await self._task
            self._task = None

    async def check_once(self) -> list[int]:
        """Queue the due checks now; returns the new health runs' ids."""
        idle = await run_in_threadpool(
            agent_db.idle, self.sessions, timeout_s=self.settings.agent_timeout_s
        )
        if not idle:
            return []
        run_ids: list[int] = await run_in_threadpool(
            queue_due_checks, self.sessions, connected=set(idle), settings=self.settings
        )
        if run_ids:
            log.info("health checks queued: runs %s", run_ids)
            self._wake_dispatcher()
        return run_ids

    async def _loop(self) -> None:
        while True:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._wake.wait(), self.tick_s)
            self._wake.clear()
            if self._stopping:
                return
            try:
                await self.check_once()
            except Exception:
                log.exception("health check pass failed; retrying on the next tick")
