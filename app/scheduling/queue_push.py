"""Live queue updates: ``{"type": "queue", "position", "eta"}`` to the viewers of queued runs."""

from __future__ import annotations

from sqlalchemy import func, select
from sqlalchemy.orm import Session, sessionmaker
from starlette.concurrency import run_in_threadpool

from app.core.db import utcnow
from app.realtime.hub import Hub
from app.realtime.live import LiveRuns
from app.runs.models import Run, RunStatus
from app.scheduling import queue_state
from app.scheduling.forecast import Estimate
from app.scheduling.forecast_feed import Forecast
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
    """The leader's forecast, once per dispatcher pass, for every process (see
    ``forecast_feed``): each process answers the API's queue positions from it and tells its
    own viewers of queued runs what changed (:class:`QueueRelay`)."""

    def __init__(
        self, *, sessions: sessionmaker[Session], live: LiveRuns, timeout_s: float
    ) -> None:
        self.sessions, self.live, self.timeout_s = sessions, live, timeout_s

    async def publish(self) -> None:
        """Compute the forecast and send it."""
        self.live.forecast(await run_in_threadpool(self._forecast))

    def _forecast(self) -> Forecast:
        with self.sessions() as db:
            upto = db.scalar(select(func.max(Run.id))) or 0  # before the queue is read
            queued = db.scalar(select(Run.id).where(Run.status == RunStatus.QUEUED).limit(1))
            if queued is None:  # the usual idle pass: nothing to forecast
                return Forecast(upto, {})
            estimates = queue_state.estimates(db, now=utcnow(), timeout_s=self.timeout_s)
            return Forecast(upto, estimates)


class QueueRelay:
    """Gives this process's viewers of queued runs their ``queue`` messages from each
    forecast: when a position changed or a start estimate moved by ``ETA_STEP_S`` or more."""

    def __init__(self, hub: Hub) -> None:
        self.hub = hub
        self._sent: dict[int, Estimate] = {}

    def __call__(self, forecast: Forecast) -> None:
        watched = self.hub.watched_run_ids() & forecast.estimates.keys()
        self._sent = {k: v for k, v in self._sent.items() if k in watched}
        for run_id in watched:
            estimate = forecast.estimates[run_id]
            if _moved(self._sent.get(run_id), estimate):
                self._sent[run_id] = estimate
                self.hub.notify(run_id, queue_message(estimate))
