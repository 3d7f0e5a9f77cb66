"""Dispatch queued runs to idle stations, and the watchdog that keeps no run stuck.

The lab's leader process runs the one ``Dispatcher`` (``app.scheduling.leader``): it sees every
station through the database (which agents are connected to some process and hold no run),
sends each claim to the process holding the station's agent over the station's control channel
(``app.realtime.control``), is the only watchdog, and computes the queue forecast once per pass
for every process's viewers. It wakes on every event that can free a station or add a run
(submission, agent hello, result, disconnect — from any process, over the bus) and once per
``dispatch_interval_s``. Database work runs in worker threads; claims are compare-and-set (see
``runs.lifecycle``).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from dataclasses import dataclass
from datetime import timedelta
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker
from starlette.concurrency import run_in_threadpool

from app.core.db import utcnow
from app.core.settings import Settings
from app.realtime import agent_db
from app.realtime.control import Request, StationControl
from app.realtime.live import LiveRuns
from app.runs import lifecycle
from app.runs.events import RunChanged
from app.runs.models import Run, RunStatus
from app.runs.transitions import Transitions
from app.scheduling import policy, queue_state, system_runs
from app.scheduling.queue_push import QueueNotifier
from app.stations.models import Station

log = logging.getLogger(__name__)
GONE = "station went away before the start"


@dataclass(frozen=True)
class Assignment:
    """A run claimed for a station, ready to send."""

    run_id: int
    station_id: int
    spec: dict[str, Any]


class Dispatcher:
    """Assigns runs, reacts to agents coming and going, and times out stuck runs."""

    def __init__(
        self,
        *,
        sessions: sessionmaker[Session],
        control: StationControl,
        transitions: Transitions,
        live: LiveRuns,
        settings: Settings,
    ) -> None:
        self.sessions, self.control, self.settings = sessions, control, settings
        self.transitions = transitions
        self._wake = asyncio.Event()
        self._task: asyncio.Task[None] | None = None
        self._stopping = False
        self._unreachable: dict[int, tuple[str, float]] = {}
        """Station → (its connection, until when) after a claim no process took: the station's
        row says online but its process is gone (killed); skipped until it reconnects or times
        out."""
        self.queue = QueueNotifier(sessions=sessions, live=live, timeout_s=settings.agent_timeout_s)

    def start(self) -> None:
        """Start the background loop (idempotent)."""
        if self._task is None:
            self._stopping = False
            self._task = asyncio.create_task(self._loop(), name="dispatcher")

    async def stop(self) -> None:
        """Stop the background loop after its current pass.

        Not a cancel: a pass cancelled mid-way would leave its worker thread using a database
        connection while the engine is being disposed.
        """
        if self._task is not None:
            self._stopping = True
            self._wake.set()
            await self._task
            self._task = None

    @property
    def running(self) -> bool:
        """Whether the background loop is running in this process."""
        return self._task is not None and not self._task.done()

    def wake(self) -> None:
        """Ask for a dispatch pass soon."""
        self._wake.set()

    async def _loop(self) -> None:
        interval_s = self.settings.dispatch_interval_s
        loop, last_watch = asyncio.get_running_loop(), 0.0
        while True:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._wake.wait(), interval_s)
            self._wake.clear()
            if self._stopping:
                return
            try:
                await self.dispatch_once()
                # The watchdog's timeouts are seconds long: once per interval is enough, and
                # keeping it off the wake-up path keeps a freed station's next start prompt.
                if loop.time() - last_watch >= interval_s:
                    last_watch = loop.time()
                    await self.watchdog_once()
                await self.queue.publish()
            except Exception:
                log.exception("dispatcher pass failed; retrying on the next pass")

    async def dispatch_once(self) -> int:
        """Assign queued runs to idle connected stations; returns how many were sent."""
        idle = await run_in_threadpool(self._idle)
        if not idle:
            return 0
        claimed, lost = await run_in_threadpool(self._claim, idle)
        if lost:
            self.wake()  # a run or station was taken meanwhile: look again with fresh rows
        for item in claimed:
            self.transitions.emit(
                RunChanged(item.run_id, RunStatus.ASSIGNED, item.station_id, None, 0)
            )
        sent = 0
        for item in claimed:
            sent += await self._send_assignment(item)
        return sent

    def _idle(self) -> set[int]:
        """Stations whose agent is connected to some process and that hold no run, less those
        whose process did not answer (until their connection changes or times out)."""
        idle = agent_db.idle(self.sessions, timeout_s=self.settings.agent_timeout_s)
        now = time.monotonic()
        for station_id, (connection, until) in list(self._unreachable.items()):
            if idle.get(station_id) != connection or now >= until:
                del self._unreachable[station_id]
        return set(idle) - set(self._unreachable)

    async def _send_assignment(self, item: Assignment) -> int:
        request = Request("assign", run_id=item.run_id, spec=item.spec)
        if await self.control.send(item.station_id, request):
            return 1
        await self.transitions.requeue(run_id=item.run_id, reason=GONE, station_id=item.station_id)
        connection = await run_in_threadpool(self._connection_of, item.station_id)
        if connection is not None:
            until = time.monotonic() + self.settings.agent_timeout_s
            self._unreachable[item.station_id] = (connection, until)
        return 0

    def _connection_of(self, station_id: int) -> str | None:
        with self.sessions() as db:
            return db.scalar(select(Station.connection_id).where(Station.id == station_id))

    def _claim(self, idle: set[int]) -> tuple[list[Assignment], bool]:
        """Claim what the queue policy picks for the idle stations: (claims, whether a claim
        was lost to another process, so that the pass should be repeated)."""
        with self.sessions() as db:
            # -- hook: the server's calibration and health runs go first, also on stations in
            #    maintenance or faulted (app/scheduling/system_runs.py); the rest is for users.
            system = [Assignment(*c) for c in system_runs.claim(db, idle)]
            idle = idle - {a.station_id for a in system}
            # -- end of hook
            rows = db.execute(
                select(Station.id, Station.simulated).where(
                    Station.id.in_(idle),
                    Station.current_run_id.is_(None),
                    Station.in_maintenance.is_(False),
                    Station.fault_reason.is_(None),
                )
            ).all()
            simulated = {row.id: row.simulated for row in rows}
            if not simulated:
                return system, False
            now = utcnow()
            state = queue_state.load(db, now=now)
            picks = policy.choose(
                free=simulated,
                queued=state.queued,
                reservations=state.reservations,
                served=state.served,
                now=now,
            )
            claims: list[Assignment] = list(system)
            for queued, station_id in picks:
                if lifecycle.claim(
                    db, run_id=queued.id, station_id=station_id, simulated=simulated[station_id]
                ):
                    claims.append(Assignment(queued.id, station_id, self._spec(db, queued.id)))
            return claims, len(claims) - len(system) < len(picks)

    @staticmethod
    def _spec(db: Session, run_id: int) -> dict[str, Any]:
        spec = db.scalar(select(Run.spec).where(Run.id == run_id))
        return spec if spec is not None else {}

    async def watchdog_once(self) -> None:
        """Requeue runs assigned too long ago; interrupt runs far past their duration; their
        stations' agents are told to drop them."""
        stale_assigned, overdue = await run_in_threadpool(self._find_stuck)
        for run_id, station_id in stale_assigned:
            reason = "station did not start the run"
            if await self.transitions.requeue(run_id=run_id, reason=reason, station_id=None):
                await self._forget(station_id, run_id)
        for run_id, station_id in overdue:
            reason = "no result from the station in time"
            await self.transitions.interrupt(run_id=run_id, reason=reason, station_id=None)
            await self._forget(station_id, run_id)

    async def _forget(self, station_id: int | None, run_id: int) -> None:
        if station_id is not None:
            await self.control.send(station_id, Request("forget", run_id=run_id))

    def _find_stuck(self) -> tuple[list[tuple[int, int | None]], list[tuple[int, int | None]]]:
        now = utcnow()
        with self.sessions() as db:
            assigned = db.scalars(select(Run).where(Run.status == RunStatus.ASSIGNED)).all()
            running = db.scalars(select(Run).where(Run.status == RunStatus.RUNNING)).all()
        limit = timedelta(seconds=self.settings.assign_timeout_s)
        stale = [
            (r.id, r.station_id) for r in assigned if r.assigned_at and now - r.assigned_at > limit
        ]
        overdue = [
            (r.id, r.station_id)
            for r in running
            if r.started_at
            and now - r.started_at > timedelta(seconds=r.duration_s + self.settings.run_grace_s)
        ]
        return stale, overdue
