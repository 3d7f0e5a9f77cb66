"""Runs as users see them: submit, read, list, cancel, export."""

from __future__ import annotations

from datetime import timedelta
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.core.db import utcnow
from app.core.errors import Conflict, Forbidden, InvalidInput, NotFound, invalid_from_spec
from app.core.settings import Settings
from app.courses.service import team_ids_for
from app.runs.models import Run, RunData, RunStatus
from app.runs.schemas import RunCreate, RunRead
from app.stations.models import Station
from app.users.models import User
from hardware.control.errors import SpecError
from hardware.control.spec import LtiController, spec_from_dict

MAX_SAMPLES = 200_000


def _compile_controller(body: RunCreate) -> dict[str, Any]:
    if body.controller.kind == "open_loop":
        return LtiController.open_loop().to_dict()
    return body.controller.model_dump(exclude={"kind"}, exclude_none=True)


def _compiled_spec(body: RunCreate, settings: Settings) -> dict[str, Any]:
    if body.duration_s > settings.max_duration_s:
        raise InvalidInput(f"must be at most {settings.max_duration_s:g} s", field="duration_s")
    if body.duration_s * 1000 / body.ts_ms > MAX_SAMPLES:
        raise InvalidInput(f"duration_s / ts gives over {MAX_SAMPLES} samples", field="duration_s")
    raw = {
        "ts_ms": body.ts_ms,
        "duration_s": body.duration_s,
        "reference": body.reference.model_dump(),
        "controller": _compile_controller(body),
        "limits": body.limits.model_dump(),
    }
    try:
        return spec_from_dict(raw).to_dict()
    except SpecError as err:
        raise invalid_from_spec(err) from err


def _team_for_new_run(db: Session, *, user: User, team_id: int | None) -> int | None:
    if user.is_staff:
        return team_id
    teams = team_ids_for(db, user=user)
    if team_id is not None and team_id not in teams:
        raise Forbidden("you are not a member of that team")
    if team_id is None and not teams:
        raise Forbidden("you are not in a team yet: ask your instructor")
    return team_id if team_id is not None else teams[0]


def create(db: Session, *, user: User, body: RunCreate, settings: Settings) -> Run:
    """Validate and queue a run; raises ``InvalidInput`` naming the bad field."""
    if body.station_id is not None:
        station = db.get(Station, body.station_id)
        if station is None:
            raise InvalidInput(f"no station with id {body.station_id}", field="station_id")
        if station.in_maintenance:
            raise Conflict(f"station {station.name} is in maintenance", field="station_id")
    spec = _compiled_spec(body, settings)
    run = Run(
        created_by_id=user.id,
        team_id=_team_for_new_run(db, user=user, team_id=body.team_id),
        requested_station_id=body.station_id,
        label=body.label,
        ts_ms=body.ts_ms,
        duration_s=body.duration_s,
        request=body.model_dump(mode="json"),
        spec=spec,
        status=RunStatus.QUEUED,
    )
    db.add(run)
    db.flush()
    return run


def get_visible(db: Session, *, user: User, run_id: int) -> Run:
    """A run the user may see; ``NotFound`` for other teams' runs (their existence is private)."""
    run = db.get(Run, run_id)
    if run is None or not can_see(db, user=user, run=run):
        raise NotFound(f"no run with id {run_id}")
    return run


def can_see(db: Session, *, user: User, run: Run) -> bool:
    """Staff see every run; students their teams' runs and the runs they created."""
    if user.is_staff or run.created_by_id == user.id:
        return True
    return run.team_id is not None and run.team_id in team_ids_for(db, user=user)


def list_visible(
    db: Session, *, user: User, status: str | None, station_id: int | None, limit: int, offset: int
) -> list[Run]:
    """Runs the user may see, newest first, optionally filtered."""
    query = select(Run).order_by(Run.id.desc()).limit(limit).offset(offset)
    if not user.is_staff:
        teams = team_ids_for(db, user=user)
        query = query.where((Run.team_id.in_(teams)) | (Run.created_by_id == user.id))
    if status is not None:
        query = query.where(Run.status == status)
    if station_id is not None:
        query = query.where(Run.station_id == station_id)
    return list(db.scalars(query))


def queue_position(db: Session, *, run: Run) -> int | None:
    """1 for the next queued run to be dispatched; None when not queued."""
    if run.status != RunStatus.QUEUED:
        return None
    ahead = (
        select(func.count()).select_from(Run).where(Run.status == RunStatus.QUEUED, Run.id < run.id)
    )
    return int(db.scalar(ahead) or 0) + 1


def to_read(db: Session, *, run: Run, online_stations: int = 1) -> RunRead:
    """The API view of a run, with its queue position and a rough start estimate."""
    position = queue_position(db, run=run)
    eta = None
    if position is not None:
        per_station = (position - 1) // max(online_stations, 1)
        eta = utcnow() + timedelta(seconds=per_station * (run.duration_s + 1.0))
    spec, request = run.spec, run.request
    return RunRead(
        id=run.id,
        status=run.status,
        status_reason=run.status_reason,
        label=run.label,
        station_id=run.station_id,
        requested_station_id=run.requested_station_id,
        team_id=run.team_id,
        simulated=run.simulated,
        ts_ms=run.ts_ms,
        duration_s=run.duration_s,
        reference=spec["reference"],
        controller=request.get("controller", {}),
        limits=spec["limits"],
        n_samples=run.n_samples,
        queue_position=position,
        estimated_start_at=eta,
        created_at=run.created_at,
        assigned_at=run.assigned_at,
        started_at=run.started_at,
        finished_at=run.finished_at,
    )


def stored_data(db: Session, *, run: Run) -> RunData:
    """The run's stored samples; ``Conflict`` while there are none yet."""
    row = db.get(RunData, run.id)
    if row is None:
        raise Conflict(f"run {run.id} has no stored data yet (status {run.status})")
    return row
