"""Executing simulated-twin runs on the server, off the event loop and bounded.

One ``TwinRunner`` per server process. It claims queued twin runs (compare-and-set, oldest
first) while fewer than ``twin_max_concurrent`` execute, and runs each in a worker thread with
its own small event loop, on a :class:`~hardware.station.sim_device.SimDevice` holding the
twin's plant: the same device code as a simulated station, so the log equals
``hardware.sim.loop.simulate`` of the spec and plant. Live batches go to the hub as the same
binary frames an agent sends (the pages' live plot works unchanged); the complete log is stored
like a station's, and the viewers get the end message.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from dataclasses import dataclass, field
from typing import Any, cast

from sqlalchemy import CursorResult, select, update
from sqlalchemy.orm import Session, sessionmaker
from starlette.concurrency import run_in_threadpool

from app.core.db import utcnow
from app.core.settings import Settings
from app.realtime.hub import Hub
from app.runs import storage, twin
from app.runs.lifecycle import outcome_status
from app.runs.models import Run, RunData, RunStatus
from app.runs.schemas import TwinRead
from app.scheduling.dispatcher import end_message
from hardware.control.spec import RunSpec, spec_from_dict
from hardware.station import messages
from hardware.station.device import RunResult, SampleBatch
from hardware.station.frames import encode_frame
from hardware.station.sim_device import SimDevice

log = logging.getLogger(__name__)
SHUTDOWN_REASON = "the server stopped during the simulation"


@dataclass
class _Job:
    run_id: int
    cancel: asyncio.Event = field(default_factory=asyncio.Event)
    loop: asyncio.AbstractEventLoop | None = None
    shutdown: bool = False
    seq: int = 0


class TwinRunner:
    """Claims and executes twin runs; :meth:`wake` after a twin run is queued."""

    def __init__(self, *, sessions: sessionmaker[Session], hub: Hub, settings: Settings) -> None:
        self.sessions, self.hub, self.settings = sessions, hub, settings
        self._jobs: dict[int, _Job] = {}
        self._tasks: set[asyncio.Task[None]] = set()
        self._wake = asyncio.Event()
        self._task: asyncio.Task[None] | None = None
        self._stopping = False
        self._loop: asyncio.AbstractEventLoop | None = None

    def start(self) -> None:
        """Start claiming (idempotent)."""
        if self._task is None:
            self._loop = asyncio.get_running_loop()
            self._task = asyncio.create_task(self._run(), name="twin-runner")

    async def stop(self) -> None:
        """Stop claiming; end the runs executing (stored ``interrupted``) and wait for them."""
        if self._task is None:
            return
        self._stopping = True
        self._wake.set()
        await self._task
        self._task = None
        for job in self._jobs.values():
            job.shutdown = True
            self._cancel_job(job)
        await asyncio.gather(*self._tasks, return_exceptions=True)

    def wake(self) -> None:
        """Look for queued twin runs soon."""
        self._wake.set()

    def cancel(self, run_id: int) -> None:
        """Stop an executing twin run; it ends ``cancelled`` with its samples so far."""
        job = self._jobs.get(run_id)
        if job is not None:
            self._cancel_job(job)

    @property
    def executing(self) -> int:
        """Twin runs executing now in this process."""
        return len(self._jobs)

    async def _run(self) -> None:
        while not self._stopping:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._wake.wait(), self.settings.dispatch_interval_s)
            self._wake.clear()
            if self._stopping:
                return
            try:
                await self.start_queued()
            except Exception:
                log.exception("twin runner pass failed; retrying on the next pass")

    async def start_queued(self) -> int:
        """Claim and start queued twin runs up to the limit; returns how many started."""
        free = self.settings.twin_max_concurrent - len(self._jobs)
        if free <= 0:
            return 0
        claimed = await run_in_threadpool(self._claim, free)
        for run_id, spec, model in claimed:
            job = _Job(run_id)
            self._jobs[run_id] = job
            self.hub.notify(run_id, messages.encode({"type": "status", "status": "running"}))
            task = asyncio.create_task(self._execute(job, spec, model))
            self._tasks.add(task)
            task.add_done_callback(self._tasks.discard)
        return len(claimed)

    def _claim(self, limit: int) -> list[tuple[int, RunSpec, TwinRead]]:
        with self.sessions() as db:
            queued = db.scalars(
                select(Run)
                .where(Run.status == RunStatus.QUEUED, Run.twin_of_station_id.is_not(None))
                .order_by(Run.id)
                .limit(limit * 4)
            ).all()
            claimed = []
            for run in queued:
                model = twin.stored_twin(run.request)
                if model is None or not _take(db, run.id):
                    continue
                claimed.append((run.id, spec_from_dict(run.spec), model))
                if len(claimed) == limit:
                    break
            return claimed

    async def _execute(self, job: _Job, spec: RunSpec, model: TwinRead) -> None:
        try:
            result = await run_in_threadpool(self._simulate, job, spec, model)
        except Exception as err:  # a simulator fault must become a result, never a stuck run
            log.exception("twin run %s failed", job.run_id)
            result = RunResult.failed(f"simulator error: {err}")
        try:
            run = await run_in_threadpool(self._store, job, result)
        finally:
            self._jobs.pop(job.run_id, None)  # the slot is free once the result is stored
        self.hub.end(job.run_id, end_message(run))
        self.wake()

    def _simulate(self, job: _Job, spec: RunSpec, model: TwinRead) -> RunResult:
        """Worker thread: the run on a SimDevice in this thread's own event loop."""
        device = SimDevice(
            name=f"twin-{model.station_name}",
            plant=twin.plant_for(model),
            realtime=self.settings.twin_realtime,
        )
        loop = asyncio.new_event_loop()
        job.loop = loop
        try:
            return loop.run_until_complete(
                device.run(spec, job.run_id, lambda batch: self._publish(job, batch), job.cancel)
            )
        finally:
            job.loop = None
            loop.close()

    def _publish(self, job: _Job, batch: SampleBatch) -> None:
        frame = encode_frame(
            run_id=job.run_id, seq=job.seq, first_index=batch.first_index, columns=batch.columns
        )
        job.seq += 1
        if self._loop is not None:
            self._loop.call_soon_threadsafe(self.hub.publish, job.run_id, frame)

    def _cancel_job(self, job: _Job) -> None:
        loop = job.loop
        if loop is None:
            job.cancel.set()
        else:
            with contextlib.suppress(RuntimeError):  # its loop just closed: the run is over
                loop.call_soon_threadsafe(job.cancel.set)

    def _store(self, job: _Job, result: RunResult) -> Run | None:
        with self.sessions() as db:
            run = db.get(Run, job.run_id, with_for_update=True)
            if run is None or run.status != RunStatus.RUNNING:
                db.rollback()
                return run
            status = outcome_status(result.outcome, result.reason)
            reason: str | None = result.reason
            if job.shutdown:
                status, reason = RunStatus.INTERRUPTED, SHUTDOWN_REASON
            names = list(messages.LOG_COLUMNS)
            names += [f"x{i}" for i in range(result.columns.shape[0] - len(names))]
            existing = db.get(RunData, run.id)
            if existing is not None:
                db.delete(existing)
                db.flush()
            db.add(storage.pack(run_id=run.id, names=names, columns=result.columns, complete=True))
            run.n_samples = int(result.columns.shape[1])
            run.status, run.status_reason, run.finished_at = status, reason, utcnow()
            db.commit()
            return run


def _take(db: Session, run_id: int) -> bool:
    """QUEUED → RUNNING for a twin run, atomically; False when another process took it."""
    now = utcnow()
    statement = (
        update(Run)
        .where(Run.id == run_id, Run.status == RunStatus.QUEUED)
        .values(status=RunStatus.RUNNING, assigned_at=now, started_at=now, simulated=True)
    )
    taken = bool(cast("CursorResult[Any]", db.execute(statement)).rowcount)
    db.commit()
    return taken
