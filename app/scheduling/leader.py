"""Which server process runs the lab's dispatcher, watchdog, twin runner and health checks.

Exactly one process leads at a time. With PostgreSQL the leader holds a session advisory lock
on a connection of its own; the standbys try to take it every ``leader_poll_s``, so when the
leader dies (its connection closes with it, even on SIGKILL) another one leads within about that
long. A leader that loses its connection steps down. With SQLite there is one process, and it
always leads.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Awaitable, Callable

from sqlalchemy import Connection, Engine, text
from sqlalchemy.exc import SQLAlchemyError
from starlette.concurrency import run_in_threadpool

log = logging.getLogger(__name__)
LOCK_KEY = 0x6E78746C61620001  # "nxtlab" and 1: the dispatcher
Step = Callable[[], Awaitable[None]]


class Leadership:
    """This process's part in the election (see the module): ``on_lead`` runs when it becomes
    the leader, ``on_step_down`` when it stops being it (also at ``stop``)."""

    def __init__(self, engine: Engine, *, poll_s: float, on_lead: Step, on_step_down: Step) -> None:
        self.engine, self.poll_s = engine, poll_s
        self._on_lead, self._on_step_down = on_lead, on_step_down
        self.leading = False
        self._conn: Connection | None = None
        self._task: asyncio.Task[None] | None = None
        self._stopping = asyncio.Event()

    @property
    def elected(self) -> bool:
        """Whether leading is decided by a lock (PostgreSQL) rather than by being alone."""
        return self.engine.dialect.name == "postgresql"

    async def start(self) -> None:
        """Lead at once when alone; else start trying."""
        if not self.elected:
            self.leading = True
            await self._on_lead()
            return
        self._task = asyncio.create_task(self._elect(), name="leader-election")

    async def stop(self) -> None:
        """Step down (releasing the lock) and stop trying."""
        self._stopping.set()
        if self._task is not None:
            await self._task
            self._task = None
        if self.leading:
            self.leading = False
            await self._on_step_down()
        await run_in_threadpool(self._release)

    async def _elect(self) -> None:
        while not self._stopping.is_set():
            try:
                if not self.leading and await run_in_threadpool(self._try_lock):
                    log.info("this process now leads the lab's dispatcher")
                    self.leading = True
                    await self._on_lead()
                elif self.leading and not await run_in_threadpool(self._still_held):
                    log.warning("lost the dispatcher lock's connection: stepping down")
                    self.leading = False
                    await self._on_step_down()
            except Exception:
                log.exception("leader election pass failed; trying again")
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._stopping.wait(), self.poll_s)

    def _try_lock(self) -> bool:
        try:
            if self._conn is None:
                self._conn = self.engine.connect().execution_options(isolation_level="AUTOCOMMIT")
            got = self._conn.execute(text("SELECT pg_try_advisory_lock(:k)"), {"k": LOCK_KEY})
            return bool(got.scalar())
        except SQLAlchemyError as err:
            log.warning("leader election: the database did not answer (%s)", err)
            self._drop()
            return False

    def _still_held(self) -> bool:
        try:
            assert self._conn is not None
            self._conn.execute(text("SELECT 1"))
            return True
        except SQLAlchemyError:
            self._drop()
            return False

    def _release(self) -> None:
        if self._conn is not None:
            with contextlib.suppress(SQLAlchemyError):
                self._conn.execute(text("SELECT pg_advisory_unlock_all()"))
            self._drop()

    def _drop(self) -> None:
        if self._conn is not None:
            with contextlib.suppress(SQLAlchemyError):
                self._conn.invalidate()
                self._conn.close()
            self._conn = None
