"""Cancelling a run, for its owner (``/runs/{id}/cancel``) and for instructors (station abort)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from sqlalchemy.orm import Session

from app.realtime.control import Request
from app.runs import lifecycle
from app.runs.events import RunChanged
from app.runs.models import Run

if TYPE_CHECKING:
    from app.services import Services


def request_cancel(db: Session, *, run: Run, services: Services) -> None:
    """Cancel an active ``run``; call from a worker thread.

    A queued run is cancelled at once and its viewers told. An assigned or running run gets
    the cancel recorded (``status_reason`` "cancel requested") and its executor — the agent of
    its station, or the twin runner — is told, on whichever process holds it: the agent stops
    the motor and sends the samples so far, and the run ends ``cancelled`` with them. ``run`` is
    refreshed afterwards.
    """
    if lifecycle.cancel(db, run=run):
        services.call_soon(services.transitions.emit, RunChanged.of(run))
    elif run.twin_of_station_id is not None:  # running on the server's simulator
        services.background(services.twins.request_cancel(run.id))
    elif run.station_id is not None:
        request = Request("cancel", run_id=run.id)
        services.background(services.control.send(run.station_id, request))
