"""Cancelling a run, for its owner (``/runs/{id}/cancel``) and for instructors (station abort)."""

from __future__ import annotations

from typing import Any

from sqlalchemy.orm import Session

from app.runs import lifecycle
from app.runs.models import Run
from hardware.station import messages


def request_cancel(db: Session, *, run: Run, state: Any) -> None:
    """Cancel an active ``run``; call from a worker thread, with the app's ``state``.

    A queued run is cancelled at once and its viewers told. An assigned or running run gets
    ``status_reason`` "cancel requested" and its station's agent a ``run.cancel``: the agent
    stops the motor and sends the samples so far, and the run ends ``cancelled`` with them.
    ``run`` is refreshed afterwards.
    """
    if lifecycle.cancel(db, run=run):
        state.loop.call_soon_threadsafe(state.hub.end, run.id, _end_cancelled())
    elif run.twin_of_station_id is not None:  # running on the server's simulator
        run.status_reason = "cancel requested"
        db.commit()
        state.loop.call_soon_threadsafe(state.twins.cancel, run.id)
    elif run.station_id is not None:
        run.status_reason = "cancel requested"
        db.commit()
        conn = state.agents.get(run.station_id)
        if conn is not None and conn.run_id == run.id:
            message = {"type": "run.cancel", "run_id": run.id}
            state.loop.call_soon_threadsafe(state.background, conn.send(message))
    db.refresh(run)


def _end_cancelled() -> str:
    return messages.encode({"type": "end", "status": "cancelled", "reason": "cancelled"})
