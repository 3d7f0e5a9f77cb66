"""Run transitions as the server's tasks make them: the compare-and-set (``lifecycle``) in a
worker thread, then the one event it emits (``events.RunChanged``).

``emit`` is where the rest of the lab learns of a change: the run's viewers on every process
(``LiveRuns``), the stations' viewers and lab walls, and the dispatcher's wake-up.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable

from sqlalchemy.orm import Session, sessionmaker
from starlette.concurrency import run_in_threadpool

from app.core.settings import Settings
from app.realtime.live import LiveRuns
from app.realtime.partial import assemble
from app.runs import lifecycle
from app.runs.events import RunChanged
from app.runs.models import Run
from app.stations import calibration

log = logging.getLogger(__name__)
PARTIALS_AT_ONCE = 2
"""Interrupted runs whose partial result is assembled and stored at the same time. When a lab's
agents all drop together (a network cut, the benchmark's end) every running run is interrupted
at once; each holds its samples as float64 plus their compressed copy (≈ 2.5 MB a minute at
1 kHz) until stored, and doing them all together raised the process's resident set by tens of MB
that glibc then kept. The stores share the database's write lock anyway (SQLite)."""


class Transitions:
    """The server's side of every run transition (see the module)."""

    def __init__(
        self,
        *,
        sessions: sessionmaker[Session],
        live: LiveRuns,
        settings: Settings,
        wake: Callable[[], None],
    ) -> None:
        self.sessions, self.live, self.settings, self._wake = sessions, live, settings, wake
        self._partials: tuple[asyncio.AbstractEventLoop, asyncio.Semaphore] | None = None

    def _partial_slot(self) -> asyncio.Semaphore:
        """``PARTIALS_AT_ONCE`` slots, on the running event loop."""
        loop = asyncio.get_running_loop()
        if self._partials is None or self._partials[0] is not loop:
            self._partials = loop, asyncio.Semaphore(PARTIALS_AT_ONCE)
        return self._partials[1]

    def emit(self, event: RunChanged) -> None:
        """Tell the lab what a transition did (call on the event loop)."""
        if event.final:
            self.live.end(event.run_id, event.message())
        else:
            self.live.notify(event.run_id, event.message())
        self.live.stations_changed()
        self._wake()

    def emit_run(self, run: Run | None) -> None:
        """:meth:`emit` the event of ``run`` as it now is (nothing for None)."""
        if run is not None:
            self.emit(RunChanged.of(run))

    async def started(self, *, run_id: int, station_id: int) -> bool:
        """ASSIGNED → RUNNING, as the station's agent reports."""
        moved, run = await run_in_threadpool(self._started, run_id, station_id)
        if moved:
            self.emit_run(run)
        return moved

    def _started(self, run_id: int, station_id: int) -> tuple[bool, Run | None]:
        with self.sessions() as db:
            moved = lifecycle.mark_started(db, run_id=run_id, station_id=station_id)
            return moved, db.get(Run, run_id)

    async def requeue(self, *, run_id: int, reason: str, station_id: int | None) -> bool:
        """ASSIGNED (never started) → QUEUED, freeing its station (``station_id`` None: for
        whichever station holds it — the watchdog)."""
        moved, run = await run_in_threadpool(self._requeue, run_id, reason, station_id)
        if moved:
            self.emit_run(run)
        return moved

    def _requeue(self, run_id: int, reason: str, station_id: int | None) -> tuple[bool, Run | None]:
        with self.sessions() as db:
            moved = lifecycle.requeue(db, run_id=run_id, station_id=station_id, reason=reason)
            return moved, db.get(Run, run_id)

    async def interrupt(self, *, run_id: int, reason: str, station_id: int | None) -> Run | None:
        """RUNNING/ASSIGNED → INTERRUPTED with the live samples received so far (on any
        process); the run as it then is. A calibrated station that lost a run is faulted until
        a health check passes (when health checks are on)."""
        async with self._partial_slot():
            frames = await self.live.frames(run_id)
            moved, run = await run_in_threadpool(
                self._interrupt, run_id, reason, station_id, frames
            )
        if moved:
            self.emit_run(run)
        return run

    def _interrupt(
        self, run_id: int, reason: str, station_id: int | None, frames: list[bytes]
    ) -> tuple[bool, Run | None]:
        names, columns = assemble(frames)
        checks = self.settings.health_interval_s > 0
        then = calibration.on_lost if checks else calibration.on_finished
        with self.sessions() as db:
            moved = lifecycle.interrupt(
                db,
                run_id=run_id,
                station_id=station_id,
                reason=reason,
                partial=(names, columns),
                then=then,
            )
            return moved, db.get(Run, run_id)

    async def lost(self, *, run_id: int, station_id: int, before: str, during: str) -> None:
        """The station lost ``run_id`` (its agent went away or restarted): requeued with reason
        ``before`` if it never started, else interrupted (``during``) with what was received."""
        if not await self.requeue(run_id=run_id, reason=before, station_id=station_id):
            await self.interrupt(run_id=run_id, reason=during, station_id=station_id)
