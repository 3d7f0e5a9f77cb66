"""Station routes (authenticated); registration and the instructor actions are staff-only."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request, status
from fastapi.responses import JSONResponse
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from app.core.deps import CurrentUser, SessionDep, SettingsDep, StaffUser
from app.core.errors import Conflict
from app.core.inputs import Id, Limit, Offset
from app.core.openapi_errors import errors
from app.realtime.control import OFFLINE
from app.realtime.control import Request as ControlRequest
from app.runs import cancel
from app.runs.models import Run, RunPurpose
from app.services import services_of
from app.stations import calibration, feed, history, service
from app.stations.models import Station
from app.stations.schemas import (
    BaselineRead,
    CalibrationFit,
    CalibrationQueued,
    CheckRead,
    StationAborted,
    StationCreate,
    StationCreated,
    StationDetail,
    StationIdentified,
    StationMaintenance,
    StationRead,
)

router = APIRouter(prefix="/api/v1/stations", tags=["stations"])
NO_REPLY: dict[int | str, dict[str, Any]] = {
    504: {"model": StationIdentified, "description": "the agent did not reply in time"}
}


@router.get("", response_model=list[StationRead])
def read_stations(db: SessionDep, settings: SettingsDep, _user: CurrentUser) -> list[StationRead]:
    """Every station with its derived status, baseline and last health check (the same list
    ``/ws/stations`` pushes on every change)."""
    return feed.read_all(db, timeout_s=settings.agent_timeout_s)


@router.get("/{station_id}", response_model=StationDetail)
def read_station(
    station_id: Id, db: SessionDep, settings: SettingsDep, _user: CurrentUser
) -> StationDetail:
    """One station, with its calibration history (newest first)."""
    station = service.get(db, station_id=station_id)
    history = calibration.history(db, station_id=station_id)
    read = _read(db, station, settings.agent_timeout_s)
    return StationDetail(
        **read.model_dump(), calibrations=[service.baseline_read(c) for c in history]
    )


@router.get("/{station_id}/calibrations", response_model=list[BaselineRead], responses=errors(404))
def read_station_calibrations(
    station_id: Id, db: SessionDep, _user: CurrentUser, limit: Limit = 20, offset: Offset = 0
) -> list[BaselineRead]:
    """The station's calibrations, newest first, ``limit`` after skipping ``offset``."""
    service.get(db, station_id=station_id)
    rows = history.calibrations(db, station_id=station_id, limit=limit, offset=offset)
    return [service.baseline_read(row) for row in rows]


@router.get(
    "/{station_id}/calibrations/{calibration_id}/fit",
    response_model=CalibrationFit,
    responses=errors(403, 404),
)
def read_calibration_fit(
    station_id: Id, calibration_id: Id, db: SessionDep, _staff: StaffUser
) -> CalibrationFit:
    """The calibration's pulse run (input and measured angle) with the fitted response
    (instructors)."""
    row = history.calibration_row(db, station_id=station_id, calibration_id=calibration_id)
    return history.fit_curve(db, row=row)


@router.get("/{station_id}/checks", response_model=list[CheckRead], responses=errors(403, 404))
def read_station_checks(
    station_id: Id, db: SessionDep, _staff: StaffUser, limit: Limit = 20, offset: Offset = 0
) -> list[CheckRead]:
    """The station's health-check and calibration verdicts, newest first (instructors)."""
    service.get(db, station_id=station_id)
    rows = history.checks(db, station_id=station_id, limit=limit, offset=offset)
    return [CheckRead.model_validate(row, from_attributes=True) for row in rows]


@router.post(
    "/{station_id}/calibrate",
    response_model=CalibrationQueued,
    status_code=status.HTTP_202_ACCEPTED,
    responses=errors(409),
)
def calibrate_station(
    station_id: Id, request: Request, db: SessionDep, staff: StaffUser
) -> CalibrationQueued:
    """Queue the standard pulse test on the station (instructors), also in maintenance; its fit
    becomes the baseline. A test without motion faults the station ("calibration: …")."""
    station = service.get(db, station_id=station_id)
    run = calibration.queue(db, station=station, purpose=RunPurpose.CALIBRATION, user=staff)
    return _queued(request, db, run.id, station)


@router.post(
    "/{station_id}/health-check",
    response_model=CalibrationQueued,
    status_code=status.HTTP_202_ACCEPTED,
    responses=errors(409),
)
def check_station_health(
    station_id: Id, request: Request, db: SessionDep, settings: SettingsDep, staff: StaffUser
) -> CalibrationQueued:
    """Queue a health check now (instructors); 409 for a station without a baseline."""
    station = service.get(db, station_id=station_id)
    if calibration.baseline(db, station_id=station_id) is None:
        raise Conflict(f"station {station.name} has no baseline yet: calibrate it first")
    run = calibration.queue(
        db,
        station=station,
        purpose=RunPurpose.HEALTH,
        user=staff,
        tolerance=settings.health_tolerance,
    )
    return _queued(request, db, run.id, station)


def _queued(request: Request, db: Session, run_id: int, station: Station) -> CalibrationQueued:
    db.commit()
    services = services_of(request.app)
    services.call_soon(services.wake)
    run = db.get(Run, run_id)
    assert run is not None
    return CalibrationQueued(
        run_id=run.id, station_id=station.id, purpose=run.purpose, status=run.status
    )


def _read(db: Session, station: Station, timeout_s: float) -> StationRead:
    baseline = calibration.baseline(db, station_id=station.id)
    return service.to_read_with_health(station, baseline=baseline, timeout_s=timeout_s)


@router.post(
    "", response_model=StationCreated, status_code=status.HTTP_201_CREATED, responses=errors(409)
)
def create_station(
    body: StationCreate, db: SessionDep, settings: SettingsDep, _staff: StaffUser
) -> StationCreated:
    """Register a station (instructors); the agent token is in the reply, and only there."""
    station, token = service.create(db, name=body.name, kind=body.kind)
    db.commit()
    read = service.to_read(station, timeout_s=settings.agent_timeout_s)
    return StationCreated(**read.model_dump(), token=token)


@router.post("/{station_id}/maintenance", response_model=StationRead)
def take_station_out_of_service(
    station_id: Id,
    body: StationMaintenance,
    request: Request,
    db: SessionDep,
    settings: SettingsDep,
    _staff: StaffUser,
) -> StationRead:
    """Take a station out of service (instructors): a run going on finishes, no new one starts."""
    station = service.get(db, station_id=station_id)
    service.take_out_of_service(db, station=station, reason=body.reason)
    db.commit()
    _stations_changed(request)
    return _read(db, station, settings.agent_timeout_s)


@router.post("/{station_id}/return", response_model=StationRead)
def return_station_to_service(
    station_id: Id, request: Request, db: SessionDep, settings: SettingsDep, _staff: StaffUser
) -> StationRead:
    """Put a station back in service (instructors), ending maintenance and clearing a fault."""
    station = service.get(db, station_id=station_id)
    service.return_to_service(db, station=station)
    db.commit()
    _stations_changed(request)
    return _read(db, station, settings.agent_timeout_s)


@router.post(
    "/{station_id}/identify",
    response_model=StationIdentified,
    responses={**NO_REPLY, **errors(409)},
)
async def identify_station(
    station_id: Id, request: Request, db: SessionDep, settings: SettingsDep, _staff: StaffUser
) -> StationIdentified | JSONResponse:
    """Make the station noticeable (instructors): a brick beeps. Waits ≤ identify_timeout_s for
    the agent's reply; 409 when no agent is connected, 504 when it does not answer in time."""
    name = await run_in_threadpool(_station_name, db, station_id)
    control = services_of(request.app).control
    reply = await control.ask(station_id, ControlRequest("identify"), settings.identify_timeout_s)
    if reply is OFFLINE:
        raise Conflict(f"station {name} is offline: no agent is connected to identify it")
    if reply is None or not reply:
        late = f"no reply from the agent within {settings.identify_timeout_s:g} s"
        return JSONResponse({"ok": False, "detail": late}, status_code=504)
    said = reply.get("detail")
    return StationIdentified(
        ok=reply.get("ok") is True, detail=None if said is None else str(said)[:500]
    )


@router.post("/{station_id}/abort", response_model=StationAborted, responses=errors(409))
def abort_station_run(
    station_id: Id, request: Request, db: SessionDep, _staff: StaffUser
) -> StationAborted:
    """Cancel the station's current run (instructors), as its owner's cancel would: the agent
    stops the motor and the samples so far are kept. 409 when the station holds no run."""
    station = service.get(db, station_id=station_id)
    run = service.current_run(db, station=station)
    cancel.request_cancel(db, run=run, services=services_of(request.app))
    return StationAborted(run_id=run.id, status=run.status)


def _station_name(db: Session, station_id: int) -> str:
    name = service.get(db, station_id=station_id).name
    db.rollback()  # hold no transaction open while the agent's reply is awaited
    return name


def _stations_changed(request: Request) -> None:
    """Tell the lab wall, and let the dispatcher look again (a returned station is free)."""
    services = services_of(request.app)
    services.call_soon(services.live.stations_changed)
    services.call_soon(services.wake)
