"""Runs as users see them: submit, read, list, cancel, export."""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.core.db import utcnow
from app.core.errors import Conflict, Forbidden, InvalidInput, NotFound, invalid_from_spec
from app.core.settings import Settings
from app.courses.access import visible_team_ids
from app.courses.models import Team
from app.courses.service import team_ids_for
from app.labs import team_models
from app.labs.controller_schemas import PlantIn, StateSpaceControllerIn
from app.labs.controllers import compile_controller
from app.labs.plant import PlantModel
from app.runs import capacity, twin
from app.runs.models import ACTIVE, Run, RunData, RunPurpose, RunStatus
from app.runs.schemas import LtiControllerIn, OpenLoop, RunCreate, RunRead
from app.scheduling import queue_state
from app.scheduling.forecast import Estimate
from app.stations.models import Station
from app.users.models import User
from hardware.control.errors import SpecError
from hardware.control.spec import LtiController, spec_from_dict

MAX_SAMPLES = 200_000


def _compile_controller(
    db: Session, *, body: RunCreate, team_id: int | None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """(compiled matrices, the controller as the run records its request).

    A state-space design without a plant records the plant it was designed on (the team's
    model or the paper's), so that the stored request reproduces the run.
    """
    controller = body.controller
    request = controller.model_dump(mode="json")
    if isinstance(controller, OpenLoop):
        return LtiController.open_loop().to_dict(), request
    if isinstance(controller, LtiControllerIn):
        return controller.model_dump(exclude={"kind"}, exclude_none=True), request
    default = PlantModel.paper()
    if isinstance(controller, StateSpaceControllerIn) and controller.plant is None:
        default = team_models.plant_for_team(db, team_id=team_id).model
        request["plant"] = PlantIn(**asdict(default)).model_dump(mode="json")
    compiled = compile_controller(controller, ts_ms=body.ts_ms, default_plant=default)
    return compiled.to_dict(), request


def compile_spec(
    db: Session, *, body: RunCreate, settings: Settings, team_id: int | None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """(the spec a station executes, the controller request to store) for ``body``.

    Designs default to ``team_id``'s model. Raises ``InvalidInput`` naming the bad field.
    """
    if body.duration_s > settings.max_duration_s:
        raise InvalidInput(f"must be at most {settings.max_duration_s:g} s", field="duration_s")
    if body.duration_s * 1000 / body.ts_ms > MAX_SAMPLES:
        raise InvalidInput(f"duration_s / ts gives over {MAX_SAMPLES} samples", field="duration_s")
    controller, request = _compile_controller(db, body=body, team_id=team_id)
    raw = {
        "ts_ms": body.ts_ms,
        "duration_s": body.duration_s,
        "reference": body.reference.model_dump(),
        "controller": controller,
        "limits": body.limits.model_dump(),
    }
    try:
        return spec_from_dict(raw).to_dict(), request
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


def _check_station(db: Session, *, station_id: int) -> None:
    station = db.get(Station, station_id)
    if station is None:
        raise InvalidInput(f"no station with id {station_id}", field="station_id")
    if station.in_maintenance:
        why = f": {station.maintenance_reason}" if station.maintenance_reason else ""
        raise Conflict(f"station {station.name} is in maintenance{why}", field="station_id")
    if station.fault_reason:
        raise Conflict(
            f"station {station.name} is faulted: {station.fault_reason}", field="station_id"
        )


def _check_quota(db: Session, *, team_id: int, quota: int) -> None:
    """Refuse a run past the team's quota of active runs (the new one, flushed, included).

    The caller locked the team row before the insert (PostgreSQL), and on SQLite the flushed
    insert holds the write lock, so concurrent submissions of one team are counted in turn.
    """
    active = (
        select(func.count()).select_from(Run).where(Run.team_id == team_id, Run.status.in_(ACTIVE))
    )
    if int(db.scalar(active) or 0) > quota:
        raise Conflict(
            f"your team already has {quota} runs queued or running, its quota "
            "(NXTLAB_TEAM_QUEUE_QUOTA): wait for one to end or cancel one",
            field="team_id",
        )


def create(
    db: Session,
    *,
    user: User,
    body: RunCreate,
    settings: Settings,
    declared: capacity.Declared | None = None,
) -> Run:
    """Validate and queue a run; raises ``InvalidInput`` naming the bad field (also for more
    samples than a station could log: ``declared`` by the connected agents, else the setting
    ``max_run_samples``), ``Conflict`` for a station out of service or a team over its quota
    (nothing is stored then)."""
    if body.simulate:
        return _create_twin_run(db, user=user, body=body, settings=settings)
    if body.station_id is not None:
        _check_station(db, station_id=body.station_id)
    capacity.check_samples(
        ts_ms=body.ts_ms,
        duration_s=body.duration_s,
        settings=settings,
        declared=declared or {},
        station_id=body.station_id,
    )
    team_id = _team_for_new_run(db, user=user, team_id=body.team_id)
    spec, controller = compile_spec(db, body=body, settings=settings, team_id=team_id)
    run = Run(
        created_by_id=user.id,
        team_id=team_id,
        requested_station_id=body.station_id,
        label=body.label,
        ts_ms=body.ts_ms,
        duration_s=body.duration_s,
        request={**body.model_dump(mode="json"), "controller": controller},
        spec=spec,
        status=RunStatus.QUEUED,
    )
    _insert_within_quota(db, run=run, quota=settings.team_queue_quota)
    return run


def _insert_within_quota(db: Session, *, run: Run, quota: int) -> None:
    if run.team_id is None:
        db.add(run)
        db.flush()
        return
    db.execute(select(Team.id).where(Team.id == run.team_id).with_for_update())
    db.add(run)
    db.flush()
    try:
        _check_quota(db, team_id=run.team_id, quota=quota)
    except Conflict:
        db.rollback()
        raise


def _create_twin_run(db: Session, *, user: User, body: RunCreate, settings: Settings) -> Run:
    """Queue ``body`` on a station's simulated twin (app/runs/twin.py); the station stays free."""
    station = twin.choose_station(db, station_id=body.station_id)
    team_id = _team_for_new_run(db, user=user, team_id=body.team_id)
    spec, controller = compile_spec(db, body=body, settings=settings, team_id=team_id)
    model = twin.twin_of(db, station=station)
    run = Run(
        created_by_id=user.id,
        team_id=team_id,
        label=body.label,
        ts_ms=body.ts_ms,
        duration_s=body.duration_s,
        request={
            **body.model_dump(mode="json"),
            "controller": controller,
            "twin": model.model_dump(mode="json"),
        },
        spec=spec,
        status=RunStatus.QUEUED,
        simulated=True,
        twin_of_station_id=station.id,
    )
    _insert_within_quota(db, run=run, quota=settings.team_queue_quota)
    return run


def get_visible(db: Session, *, user: User, run_id: int) -> Run:
    """A run the user may see; ``NotFound`` for other teams' runs (their existence is private)."""
    run = db.get(Run, run_id)
    if run is None or not can_see(db, user=user, run=run):
        raise NotFound(f"no run with id {run_id}")
    return run


def can_see(db: Session, *, user: User, run: Run) -> bool:
    """Lab staff see every run, course staff their courses' teams' runs, students their teams'
    runs; everybody the runs they created. Calibration and health runs: lab staff only."""
    if user.is_staff:
        return True
    if run.purpose != RunPurpose.EXPERIMENT:
        return False
    if run.created_by_id == user.id:
        return True
    teams = visible_team_ids(db, user=user)
    return run.team_id is not None and (teams is None or run.team_id in teams)


def list_visible(
    db: Session,
    *,
    user: User,
    status: str | None,
    station_id: int | None,
    limit: int,
    offset: int,
    purpose: str | None = None,
) -> list[Run]:
    """Runs the user may see, newest first, optionally filtered. Students see experiments only
    (never the server's calibration and health runs)."""
    query = select(Run).order_by(Run.id.desc()).limit(limit).offset(offset)
    teams = visible_team_ids(db, user=user)
    if teams is not None:
        query = query.where((Run.team_id.in_(teams)) | (Run.created_by_id == user.id))
        query = query.where(Run.purpose == RunPurpose.EXPERIMENT)
    if purpose is not None:
        query = query.where(Run.purpose == purpose)
    if status is not None:
        query = query.where(Run.status == status)
    if station_id is not None:
        query = query.where(Run.station_id == station_id)
    return list(db.scalars(query))


def queued_ids(runs: list[Run]) -> set[int]:
    """The ids of the queued ones among ``runs``."""
    return {run.id for run in runs if run.status == RunStatus.QUEUED}


def estimates_for(
    db: Session,
    *,
    runs: list[Run],
    timeout_s: float,
    forecast: dict[int, Estimate] | None = None,
) -> dict[int, Estimate]:
    """Run id → queue estimate for the queued ones among ``runs``: from ``forecast`` (the
    leader's latest), else from one forecast computed now for all."""
    queued = [run for run in runs if run.status == RunStatus.QUEUED]
    if not queued:
        return {}
    found = (
        dict(forecast)
        if forecast is not None
        else queue_state.estimates(db, now=utcnow(), timeout_s=timeout_s)
    )
    for run in queued:
        if run.id not in found:  # a twin run, or beyond the forecast's scan: rank in its lane
            lane = (  # twin runs wait for a simulator slot, the others for a station
                Run.twin_of_station_id.is_not(None)
                if run.twin_of_station_id is not None
                else Run.twin_of_station_id.is_(None)
            )
            ahead = select(func.count()).select_from(Run)
            ahead = ahead.where(Run.status == RunStatus.QUEUED, Run.id < run.id, lane)
            found[run.id] = Estimate(int(db.scalar(ahead) or 0) + 1, None)
    return found


def to_read(db: Session, *, run: Run, estimate: Estimate | None = None) -> RunRead:
    """The API view of a run; ``estimate`` gives a queued run's position and start estimate."""
    position = estimate.position if estimate is not None else None
    eta = estimate.eta if estimate is not None else None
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
        purpose=run.purpose,
        twin_of_station_id=run.twin_of_station_id,
        twin=twin.stored_twin(request),
        ts_ms=run.ts_ms,
        duration_s=run.duration_s,
        reference=spec["reference"],
        controller=request.get("controller", {}),
        compiled_controller=spec["controller"],
        limits=spec["limits"],
        n_samples=run.n_samples,
        queue_position=position,
        estimated_start_at=eta,
        eta=eta,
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
