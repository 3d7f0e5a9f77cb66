"""Live queue updates: ``{"type": "queue", "position", "eta"}`` to the viewers of queued runs."""

from __future__ import annotations

from sqlalchemy.orm import Session, sessionmaker
from starlette.concurrency import run_in_threadpool

from app.core.db import utcnow
from app.realtime.hub import Hub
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
    """After every dispatcher pass, tells each watched queued run where it now stands.

    Only runs with viewers in this process are computed for, and a viewer hears a new message
    only when its position changed or its start estimate moved by ``ETA_STEP_S`` or more.
    """

    def __init__(self, *, sessions: sessionmaker[Session], hub: Hub, timeout_s: float) -> None:
        self.sessions, self.hub, self.timeout_s = sessions, hub, timeout_s
        self._sent: dict[int, Estimate] = {}

    async def publish(self) -> None:
        """Recompute the queue forecast if anyone watches a run, and push what changed."""
        watched = self.hub.watched_run_ids()
        self._sent = {k: v for k, v in self._sent.items() if k in watched}
        if not watched:
            return
        found = await run_in_threadpool(self._estimates)
        for run_id in watched & found.keys():
            estimate = found[run_id]
            if _moved(self._sent.get(run_id), estimate):
                self._sent[run_id] = estimate
                self.hub.notify(run_id, queue_message(estimate))

    def _estimates(self) -> dict[int, Estimate]:
        with self.sessions() as db:
            return queue_state.estimates(db, now=utcnow(), timeout_s=self.timeout_s)
