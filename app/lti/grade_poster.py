"""The leader's background task that posts the LMS grades due (:func:`app.lti.grades.post_due`)
every few seconds; a tick that fails is logged and the next one tries again."""

from __future__ import annotations

import asyncio
import contextlib
import logging

from sqlalchemy.orm import Session, sessionmaker
from starlette.concurrency import run_in_threadpool

from app.lti import grades

log = logging.getLogger(__name__)
TICK_S = 5.0


class GradePoster:
    """Started and stopped with the process's leadership (``app.services``)."""

    def __init__(self, sessions: sessionmaker[Session], *, tick_s: float = TICK_S) -> None:
        self.sessions = sessions
        self.tick_s = tick_s
        self._task: asyncio.Task[None] | None = None
        self._posting: asyncio.Future[int] | None = None

    def start(self) -> None:
        """Begin ticking (on the event loop); a ``tick_s`` of 0 never does."""
        if self._task is None and self.tick_s > 0:
            self._task = asyncio.create_task(self._run(), name="lti-grade-poster")

    async def stop(self) -> None:
        """Stop ticking; a post in flight finishes in its thread first, so that its database
        connection is back in the pool before the caller disposes of the engine."""
        task, self._task = self._task, None
        if task is not None:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
        posting, self._posting = self._posting, None
        if posting is not None:
            with contextlib.suppress(Exception):  # logged by _run
                await posting

    async def _run(self) -> None:
        while True:
            self._posting = asyncio.ensure_future(run_in_threadpool(grades.post_due, self.sessions))
            try:
                await asyncio.shield(self._posting)
            except asyncio.CancelledError:
                raise
            except Exception:
                log.exception("posting LTI grades failed; trying again in %s s", self.tick_s)
            await asyncio.sleep(self.tick_s)
