"""Run state transitions shared by the dispatcher, the agent endpoint and cancellation.

Every transition is a compare-and-set (``UPDATE … WHERE status = …``), so two server tasks or
processes can never move one run twice, and a station is claimed only while it has no run.
Every transition an agent connection can trigger also compares the run's station with the
connection's (``… AND station_id = …``): a station token reaches only its own station's runs.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any, cast

from sqlalchemy import ColumnElement, CursorResult, Update, select, update
from sqlalchemy.orm import Session

from app.core.db import utcnow
from app.runs import storage
from app.runs.models import Run, RunData, RunStatus
from app.stations.models import Station
from hardware.station.frames import FloatArray

log = logging.getLogger(__name__)
OUTCOMES = {
    "completed": RunStatus.COMPLETED,
    "failed": RunStatus.FAILED,
    "interrupted": RunStatus.INTERRUPTED,
}
LIVE = (RunStatus.RUNNING, RunStatus.ASSIGNED)
RESULT_FROM = (RunStatus.ASSIGNED, RunStatus.RUNNING, RunStatus.INTERRUPTED)


def _changed(db: Session, statement: Update) -> int:
    """Execute an UPDATE and return how many rows it changed."""
    return cast("CursorResult[Any]", db.execute(statement)).rowcount


def claim(
    db: Session, *, run_id: int, station_id: int, simulated: bool, out_of_service_ok: bool = False
) -> bool:
    """Assign a queued run to an idle station atomically; False if either was taken.

    A station taken out of service (maintenance or a fault) is never claimed, even when that
    happened after the dispatcher chose it, unless ``out_of_service_ok`` (the server's own
    calibration and health runs). ``simulated`` records whether the station is a simulator,
    for every export of the run.
    """
    station_free = [Station.id == station_id, Station.current_run_id.is_(None)]
    if not out_of_service_ok:
        station_free += [Station.in_maintenance.is_(False), Station.fault_reason.is_(None)]
    took_station = _changed(db, update(Station).where(*station_free).values(current_run_id=run_id))
    took_run = took_station and _changed(
        db,
        update(Run)
        .where(Run.id == run_id, Run.status == RunStatus.QUEUED)
        .values(
            status=RunStatus.ASSIGNED,
            station_id=station_id,
            assigned_at=utcnow(),
            simulated=simulated,
        ),
    )
    if not took_run:
        db.rollback()
        return False
    db.commit()
    return True


def release_station(db: Session, *, station_id: int, run_id: int) -> None:
    """Free the station if it is still held by ``run_id``."""
    _changed(
        db,
        update(Station)
        .where(Station.id == station_id, Station.current_run_id == run_id)
        .values(current_run_id=None),
    )


def mark_started(db: Session, *, run_id: int, station_id: int) -> bool:
    """ASSIGNED → RUNNING for the station that holds the run."""
    moved = _changed(
        db,
        update(Run)
        .where(Run.id == run_id, Run.station_id == station_id, Run.status == RunStatus.ASSIGNED)
        .values(status=RunStatus.RUNNING, started_at=utcnow()),
    )
    db.commit()
    return bool(moved)


def _store(db: Session, *, run: Run, names: list[str], columns: FloatArray, complete: bool) -> None:
    existing = db.get(RunData, run.id)
    if existing is not None:
        db.delete(existing)
        db.flush()
    db.add(storage.pack(run_id=run.id, names=names, columns=columns, complete=complete))
    run.n_samples = int(columns.shape[1])


def outcome_status(outcome: str, *, cancel_requested: bool) -> RunStatus:
    """The run status for an agent's outcome: a stop is ``cancelled`` when someone asked for
    it (``cancel_requested``), else a stop on a limit, which keeps its data as completed."""
    if outcome == "stopped":
        return RunStatus.CANCELLED if cancel_requested else RunStatus.COMPLETED
    return OUTCOMES.get(outcome, RunStatus.FAILED)


def finish(
    db: Session,
    *,
    run_id: int,
    station_id: int,
    outcome: str,
    reason: str | None,
    names: list[str],
    columns: FloatArray,
    then: Callable[[Session, Run], None] | None = None,
) -> bool:
    """Store a station's complete log and end the run; idempotent by run id.

    Accepted while the run is assigned, running, or interrupted (a result delivered after a
    reconnect); a result delivered again is acknowledged (True) and the first one kept. Returns
    False, storing nothing, for a run that this station does not hold.
    ``then(db, run)`` runs in the same transaction when the run's status changed.
    """
    complete_row = db.get(RunData, run_id)
    if complete_row is not None and complete_row.complete:
        held = db.scalar(select(Run.station_id).where(Run.id == run_id)) == station_id
        db.rollback()
        return held
    requested = db.scalar(select(Run.cancel_requested_at).where(Run.id == run_id)) is not None
    status = outcome_status(outcome, cancel_requested=requested)
    moved = _changed(
        db,
        update(Run)
        .where(Run.id == run_id, Run.station_id == station_id, Run.status.in_(RESULT_FROM))
        .values(status=status, status_reason=reason),
    )
    run = db.get(Run, run_id, populate_existing=True) if moved else None
    if run is None:
        db.rollback()
        return False
    run.finished_at = run.finished_at or utcnow()
    _store(db, run=run, names=names, columns=columns, complete=True)
    release_station(db, station_id=station_id, run_id=run_id)
    if then is not None:
        then(db, run)
    db.commit()
    return True


def _held_by(station_id: int | None) -> ColumnElement[bool]:
    return Run.station_id.is_(None) if station_id is None else Run.station_id == station_id


def _holder(db: Session, run_id: int, station_id: int | None) -> int | None:
    """The station to compare with: the caller's, or (the server's own watchdog, which acts
    for any station) the one the run names now."""
    if station_id is not None:
        return station_id
    return db.scalar(select(Run.station_id).where(Run.id == run_id))


def interrupt(
    db: Session,
    *,
    run_id: int,
    station_id: int | None,
    reason: str,
    partial: tuple[list[str], FloatArray] | None,
    then: Callable[[Session, Run], None] | None = None,
) -> bool:
    """RUNNING/ASSIGNED → INTERRUPTED, keeping whatever samples were received; ``then(db,
    run)`` runs in the same transaction.

    Only while the run is ``station_id``'s (an agent connection reaches its own station's runs
    only); ``None`` is the server's own watchdog, acting for whichever station holds the run.
    """
    holder = _holder(db, run_id, station_id)
    moved = _changed(
        db,
        update(Run)
        .where(Run.id == run_id, _held_by(holder), Run.status.in_(LIVE))
        .values(status=RunStatus.INTERRUPTED, status_reason=reason, finished_at=utcnow()),
    )
    run = db.get(Run, run_id, populate_existing=True) if moved else None
    if run is None:
        db.rollback()
        return False
    if partial is not None and partial[1].shape[1] > 0:
        _store(db, run=run, names=partial[0], columns=partial[1], complete=False)
    if holder is not None:
        release_station(db, station_id=holder, run_id=run_id)
    if then is not None:
        then(db, run)
    db.commit()
    log.warning("run %s interrupted: %s", run_id, reason)
    return True


def resume(db: Session, *, run_id: int, station_id: int) -> bool:
    """INTERRUPTED → RUNNING when the station's agent comes back still executing the run (the
    connection, or the server, went away mid-run); the station is held by the run again.

    False, changing nothing, unless the run was this station's and the station is free.
    """
    took_station = _changed(
        db,
        update(Station)
        .where(Station.id == station_id, Station.current_run_id.is_(None))
        .values(current_run_id=run_id),
    )
    took_run = took_station and _changed(
        db,
        update(Run)
        .where(Run.id == run_id, Run.station_id == station_id, Run.status == RunStatus.INTERRUPTED)
        .values(status=RunStatus.RUNNING, status_reason=None, finished_at=None),
    )
    if not took_run:
        db.rollback()
        return False
    db.commit()
    log.info("run %s resumed: station %s is still running it", run_id, station_id)
    return True


def requeue(db: Session, *, run_id: int, station_id: int | None, reason: str) -> bool:
    """ASSIGNED (never started) → QUEUED, freeing its station.

    Only while the run is ``station_id``'s; ``None`` is the server's own watchdog, acting for
    whichever station holds the run.
    """
    holder = _holder(db, run_id, station_id)
    moved = _changed(
        db,
        update(Run)
        .where(Run.id == run_id, _held_by(holder), Run.status == RunStatus.ASSIGNED)
        .values(status=RunStatus.QUEUED, station_id=None, assigned_at=None, status_reason=reason),
    )
    if not moved:
        db.rollback()
        return False
    if holder is not None:
        release_station(db, station_id=holder, run_id=run_id)
    db.commit()
    return True


def withdraw(db: Session, *, run_id: int, reason: str) -> bool:
    """QUEUED → CANCELLED (not committed): its owner cancelled it before it started, or a
    calibration superseded it; False when it is no longer queued."""
    return bool(
        _changed(
            db,
            update(Run)
            .where(Run.id == run_id, Run.status == RunStatus.QUEUED)
            .values(status=RunStatus.CANCELLED, finished_at=utcnow(), status_reason=reason),
        )
    )


def cancel(db: Session, *, run: Run) -> bool:
    """Cancel a run; True when it is done at once (it was queued), False when its station (or
    the twin runner) must stop it: then the cancel is recorded, ``status_reason`` "cancel
    requested", and the run ends ``cancelled`` with the samples so far. ``run`` is refreshed."""
    done = run.status == RunStatus.QUEUED and withdraw(db, run_id=run.id, reason="cancelled")
    if not done:
        _changed(
            db,
            update(Run)
            .where(Run.id == run.id, Run.status.in_(LIVE))
            .values(cancel_requested_at=utcnow(), status_reason="cancel requested"),
        )
    db.commit()
    db.refresh(run)
    return done


def take_twin(db: Session, *, run_id: int) -> bool:
    """QUEUED → RUNNING for a twin run (executed by the server, no station); False when another
    pass or process took it."""
    now = utcnow()
    moved = _changed(
        db,
        update(Run)
        .where(
            Run.id == run_id, Run.status == RunStatus.QUEUED, Run.twin_of_station_id.is_not(None)
        )
        .values(status=RunStatus.RUNNING, assigned_at=now, started_at=now, simulated=True),
    )
    db.commit()
    return bool(moved)


def finish_twin(
    db: Session,
    *,
    run_id: int,
    outcome: str,
    reason: str | None,
    names: list[str],
    columns: FloatArray,
    interrupted: str | None = None,
) -> bool:
    """RUNNING → the outcome's status for a twin run, storing its complete log; ``interrupted``
    (a reason) ends it interrupted instead (the server stopped mid-simulation)."""
    run = db.get(Run, run_id, with_for_update=True)
    if run is None or run.status != RunStatus.RUNNING or run.twin_of_station_id is None:
        db.rollback()
        return False
    status = outcome_status(outcome, cancel_requested=run.cancel_requested_at is not None)
    if interrupted is not None:
        status, reason = RunStatus.INTERRUPTED, interrupted
    _store(db, run=run, names=names, columns=columns, complete=True)
    run.status, run.status_reason, run.finished_at = status, reason, utcnow()
    db.commit()
    return True
