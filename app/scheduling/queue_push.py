"""Live queue updates: ``{"type": "queue", "position", "eta"}`` to the viewers of queued runs."""

from __future__ import annotations

from collections.abc import Callable

from sqlalchemy.orm import Session, sessionmaker
from starlette.concurrency import run_in_threadpool

from app.core.db import utcnow
from app.realtime.hub import Hub
from app.realtime.live import LiveRuns
from app.scheduling import queue_state
from app.scheduling.forecast import Estimate
from hardware.station import messages

ETA_STEP_S = 1.0


def queue_message(estimate: Estimate) -> str:
    """The text message a viewer of a queued run receives (``eta``: ISO UTC, or null)."""
    eta = estimate.eta.isoformat() if estimate.eta is not None else None
    return messages.encode({"type": "queue", "position": estimate.position, "eta": eta})


def estimate_for(
    sessions: sessionmaker[Session], *, run_id: int, timeout_s: float
) -> Estimate | None:
    """One queued run's estimate (worker thread); None when it is not queued."""
    with sessions() as db:
        return queue_state.estimates(db, now=utcnow(), timeout_s=timeout_s).get(run_id)


def _moved(old: Estimate | None, new: Estimate) -> bool:
    if old is None or old.position != new.position:
        return True
    if old.eta is None or new.eta is None:
        return old.eta is not new.eta
    return abs((old.eta - new.eta).total_seconds()) >= ETA_STEP_S


class QueueNotifier:
    """After every dispatcher pass, tells each queued run's viewers where it now stands.

    The leader computes the forecast once per pass for every queued run and sends what changed
    (a position, or a start estimate moved by ``ETA_STEP_S`` or more) to every process
    (``LiveRuns.queue``); each process hands it to its own viewers of those runs
    (:func:`relay`). In one process, nothing is computed while nobody watches a queued run.
    """

    def __init__(
        self, *, sessions: sessionmaker[Session], live: LiveRuns, timeout_s: float
    ) -> None:
        self.sessions, self.live, self.timeout_s = sessions, live, timeout_s
        self._sent: dict[int, Estimate] = {}

    async def publish(self) -> None:
        """Recompute the queue forecast and send what changed."""
        if not self.live.shared and not self.live.hub.watched_run_ids():
            self._sent = {}
            return
        found = await run_in_threadpool(self._estimates)
        self._sent = {k: v for k, v in self._sent.items() if k in found}
        changed: dict[int, str] = {}
        for run_id, estimate in found.items():
            if _moved(self._sent.get(run_id), estimate):
                self._sent[run_id] = estimate
                changed[run_id] = queue_message(estimate)
        if changed:
            self.live.queue(changed)

    def _estimates(self) -> dict[int, Estimate]:
        with self.sessions() as db:
            return queue_state.estimates(db, now=utcnow(), timeout_s=self.timeout_s)


def relay(hub: Hub) -> Callable[[dict[int, str]], None]:
    """The listener that gives a process's viewers of queued runs their forecast messages."""

    def tell(messages_by_run: dict[int, str]) -> None:
        watched = hub.watched_run_ids()
        for run_id, message in messages_by_run.items():
            if run_id in watched:
                hub.notify(run_id, message)

    return tell
