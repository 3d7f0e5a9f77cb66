"""Station routes (authenticated)."""

from __future__ import annotations

from fastapi import APIRouter, status

from app.core.deps import CurrentUser, SessionDep, SettingsDep, StaffUser
from app.stations import service
from app.stations.schemas import StationCreate, StationCreated, StationRead

router = APIRouter(prefix="/api/v1/stations", tags=["stations"])


@router.get("", response_model=list[StationRead])
def read_stations(db: SessionDep, settings: SettingsDep, _user: CurrentUser) -> list[StationRead]:
    """Every station with its derived status."""
    timeout = settings.agent_timeout_s
    return [service.to_read(s, timeout_s=timeout) for s in service.list_stations(db)]


@router.get("/{station_id}", response_model=StationRead)
def read_station(
    station_id: int, db: SessionDep, settings: SettingsDep, _user: CurrentUser
) -> StationRead:
    """One station."""
    station = service.get(db, station_id=station_id)
    return service.to_read(station, timeout_s=settings.agent_timeout_s)


@router.post("", response_model=StationCreated, status_code=status.HTTP_201_CREATED)
def create_station(
    body: StationCreate, db: SessionDep, settings: SettingsDep, _staff: StaffUser
) -> StationCreated:
    """Register a station (instructors); the agent token is in the reply, and only there."""
    station, token = service.create(db, name=body.name, kind=body.kind)
    db.commit()
    read = service.to_read(station, timeout_s=settings.agent_timeout_s)
    return StationCreated(**read.model_dump(), token=token)
