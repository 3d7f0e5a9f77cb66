"""Dispatch queued runs to idle stations, and the watchdog that keeps no run stuck.

One ``Dispatcher`` per server process. It wakes on every event that can free a station or add
a run (submission, agent hello, result, disconnect) and once per ``dispatch_interval_s``.
Database work runs in worker threads; claims are compare-and-set (see ``runs.lifecycle``).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from dataclasses import dataclass
from datetime import timedelta
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker
from starlette.concurrency import run_in_threadpool

from app.core.db import utcnow
from app.core.settings import Settings
from app.realtime.agents import AgentConnection, AgentRegistry
from app.realtime.hub import Hub
from app.realtime.partial import assemble
from app.runs import lifecycle
from app.runs.models import Run, RunStatus
from app.scheduling import policy, queue_state, system_runs
from app.scheduling.queue_push import QueueNotifier
from app.stations import calibration
from app.stations.models import Station
from hardware.station import messages

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Assignment:
    """A run claimed for a station, ready to send."""

    run_id: int
    station_id: int
    spec: dict[str, Any]


def end_message(run: Run | None) -> str:
    """The text message that tells viewers a run is over."""
    if run is None:
        return messages.encode({"type": "end", "status": "unknown"})
    return messages.encode(
        {
            "type": "end",
            "status": run.status,
            "reason": run.status_reason,
            "n_samples": run.n_samples,
        }
    )


class Dispatcher:
    """Assigns runs, reacts to agents coming and going, and times out stuck runs."""

    def __init__(
        self,
        *,
        sessions: sessionmaker[Session],
        registry: AgentRegistry,
        hub: Hub,
        settings: Settings,
    ) -> None:
        self.sessions, self.registry, self.hub, self.settings = sessions, registry, hub, settings
        self._wake = asyncio.Event()
        self._task: asyncio.Task[None] | None = None
        self._sends: set[asyncio.Task[bool]] = set()
        self._stopping = False
        self.queue = QueueNotifier(sessions=sessions, hub=hub, timeout_s=settings.agent_timeout_s)

    def start(self) -> None:
        """Start the background loop (idempotent)."""
        if self._task is None:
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
        idle = self.registry.idle_station_ids()
        if not idle:
            return 0
        claimed, lost = await run_in_threadpool(self._claim, idle)
        if lost:
            self.wake()  # a run or station was taken meanwhile: look again with fresh rows
        sent = 0
        for item in claimed:
            conn = self.registry.get(item.station_id)
            if conn is not None:
                conn.run_id = item.run_id
        for item in claimed:
            sent += await self._send_assignment(item)
        return sent

    async def _send_assignment(self, item: Assignment) -> int:
        conn = self.registry.get(item.station_id)
        message = {"type": "run.assign", "run_id": item.run_id, "spec": item.spec}
        if conn is not None and await conn.send(message):
            self.hub.notify(item.run_id, messages.encode({"type": "status", "status": "assigned"}))
            return 1
        gone = "station went away before the start"
        await run_in_threadpool(self._requeue, item.run_id, gone, item.station_id)
        return 0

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

    def _requeue(self, run_id: int, reason: str, station_id: int | None = None) -> None:
        with self.sessions() as db:
            lifecycle.requeue(db, run_id=run_id, station_id=station_id, reason=reason)

    def interrupt_live(self, run_id: int, reason: str, station_id: int | None = None) -> Run | None:
        """Interrupt a run, storing the live samples received so far (worker thread).

        Only while the run is ``station_id``'s (None: the watchdog, for any station). A
        calibrated station that lost a run is faulted until a health check passes (when
        health checks are on).
        """
        names, columns = assemble(self.hub.live_frames(run_id))
        checks = self.settings.health_interval_s > 0
        then = calibration.on_lost if checks else calibration.on_finished
        with self.sessions() as db:
            lifecycle.interrupt(
                db,
                run_id=run_id,
                station_id=station_id,
                reason=reason,
                partial=(names, columns),
                then=then,
            )
            return db.get(Run, run_id)

    async def agent_lost(self, conn: AgentConnection) -> None:
        """The agent's connection ended: requeue a run it never started, interrupt a live one."""
        run_id, station_id = conn.run_id, conn.station_id
        conn.run_id = None
        if run_id is not None:
            reason = "station disconnected during the run"
            before = "station disconnected before start"
            await run_in_threadpool(self._requeue, run_id, before, station_id)
            run = await run_in_threadpool(self.interrupt_live, run_id, reason, station_id)
            if run is not None and run.status != RunStatus.QUEUED:
                self.hub.end(run_id, end_message(run))
        self.wake()

    async def reconcile(self, conn: AgentConnection, *, pending: set[int]) -> None:
        """After a hello: a run the station held that its agent neither runs nor has a result
        for was lost with it (the agent restarted): requeue it if it never started, else
        interrupt it."""
        held = await run_in_threadpool(self._held_run, conn.station_id)
        if held is None or held == conn.run_id or held in pending:
            return
        reason = "the station restarted and lost the run"
        await run_in_threadpool(self._requeue, held, reason, conn.station_id)
        run = await run_in_threadpool(self.interrupt_live, held, reason, conn.station_id)
        if run is not None and run.status != RunStatus.QUEUED:
            self.hub.end(held, end_message(run))

    def _held_run(self, station_id: int) -> int | None:
        with self.sessions() as db:
            station = db.get(Station, station_id)
            return station.current_run_id if station else None

    async def watchdog_once(self) -> None:
        """Requeue runs assigned too long ago; interrupt runs far past their duration."""
        stale_assigned, overdue = await run_in_threadpool(self._find_stuck)
        for run_id in stale_assigned:
            await run_in_threadpool(self._requeue, run_id, "station did not start the run")
            self._forget(run_id)
        for run_id in overdue:
            run = await run_in_threadpool(
                self.interrupt_live, run_id, "no result from the station in time"
            )
            self._forget(run_id)
            self.hub.end(run_id, end_message(run))

    def _forget(self, run_id: int) -> None:
        for station_id in self.registry.station_ids():
            conn = self.registry.get(station_id)
            if conn is not None and conn.run_id == run_id:
                conn.run_id = None
                task = asyncio.create_task(conn.send({"type": "run.cancel", "run_id": run_id}))
                self._sends.add(task)
                task.add_done_callback(self._sends.discard)

    def _find_stuck(self) -> tuple[list[int], list[int]]:
        now = utcnow()
        with self.sessions() as db:
            assigned = db.scalars(select(Run).where(Run.status == RunStatus.ASSIGNED)).all()
            running = db.scalars(select(Run).where(Run.status == RunStatus.RUNNING)).all()
        limit = timedelta(seconds=self.settings.assign_timeout_s)
        stale = [r.id for r in assigned if r.assigned_at and now - r.assigned_at > limit]
        overdue = [
            r.id
            for r in running
            if r.started_at
            and now - r.started_at > timedelta(seconds=r.duration_s + self.settings.run_grace_s)
        ]
        return stale, overdue
