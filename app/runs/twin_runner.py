"""Executing simulated-twin runs on the server, off the event loop and bounded.

The lab's leader process runs the one ``TwinRunner`` (``app.scheduling.leader``), so
``twin_max_concurrent`` holds for the whole lab. It claims queued twin runs (compare-and-set,
oldest first) while fewer than that execute, and runs each in a worker thread with
its own small event loop, on a :class:`~hardware.station.sim_device.SimDevice` holding the
twin's plant: the same device code as a simulated station, so the log equals
``hardware.sim.loop.simulate`` of the spec and plant. Live batches go to ``LiveRuns`` as the same
binary frames an agent sends (the pages' live plot works unchanged, on any process); the
complete log is stored like a station's, and the transition's event ends the viewers' stream.
A cancel from any process reaches it on the bus channel ``twin-cancel``.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from dataclasses import dataclass, field

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker
from starlette.concurrency import run_in_threadpool

from app.core.settings import Settings
from app.realtime.bus import EventBus, Unsubscribe
from app.realtime.live import LiveRuns
from app.runs import lifecycle, twin
from app.runs.events import RunChanged
from app.runs.models import Run, RunStatus
from app.runs.schemas import TwinRead
from app.runs.transitions import Transitions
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

    def __init__(
        self,
        *,
        sessions: sessionmaker[Session],
        live: LiveRuns,
        transitions: Transitions,
        bus: EventBus,
        settings: Settings,
    ) -> None:
        self.sessions, self.live, self.settings = sessions, live, settings
        self.transitions, self.bus = transitions, bus
        self._unsubscribe: Unsubscribe | None = None
        self._jobs: dict[int, _Job] = {}
        self._tasks: set[asyncio.Task[None]] = set()
        self._wake = asyncio.Event()
        self._task: asyncio.Task[None] | None = None
        self._stopping = False
        self._loop: asyncio.AbstractEventLoop | None = None

    async def start(self) -> None:
        """Start claiming, and hearing cancels (idempotent)."""
        if self._task is None:
            self._stopping = False
            self._loop = asyncio.get_running_loop()
            self._unsubscribe = await self.bus.subscribe("twin-cancel", self._on_cancel)
            self._task = asyncio.create_task(self._run(), name="twin-runner")

    def _on_cancel(self, body: bytes) -> None:
        with contextlib.suppress(ValueError):
            self.cancel(int(body))

    async def request_cancel(self, run_id: int) -> None:
        """Stop a twin run executing on whichever process leads (see :meth:`cancel`)."""
        await self.bus.publish("twin-cancel", str(run_id).encode())

    async def stop(self) -> None:
        """Stop claiming; end the runs executing (stored ``interrupted``) and wait for them."""
        if self._task is None:
            return
        self._stopping = True
        self._wake.set()
        await self._task
        self._task = None
        if self._unsubscribe is not None:
            await self._unsubscribe()
            self._unsubscribe = None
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
            self.transitions.emit(RunChanged(run_id, RunStatus.RUNNING, None, None, 0))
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
                if model is None or not lifecycle.take_twin(db, run_id=run.id):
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
        self.transitions.emit_run(run)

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
            self._loop.call_soon_threadsafe(self.live.publish, job.run_id, frame)

    def _cancel_job(self, job: _Job) -> None:
        loop = job.loop
        if loop is None:
            job.cancel.set()
        else:
            with contextlib.suppress(RuntimeError):  # its loop just closed: the run is over
                loop.call_soon_threadsafe(job.cancel.set)

    def _store(self, job: _Job, result: RunResult) -> Run | None:
        """The result stored (the run's transition); the run if it moved, else None."""
        names = list(messages.LOG_COLUMNS)
        names += [f"x{i}" for i in range(result.columns.shape[0] - len(names))]
        with self.sessions() as db:
            moved = lifecycle.finish_twin(
                db,
                run_id=job.run_id,
                outcome=result.outcome,
                reason=result.reason,
                names=names,
                columns=result.columns,
                interrupted=SHUTDOWN_REASON if job.shutdown else None,
            )
            return db.get(Run, job.run_id) if moved else None
