"""Stations: registration, tokens, connection state, derived status, taking out of service."""

from __future__ import annotations

from datetime import datetime, timedelta

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.db import utcnow
from app.core.errors import Conflict, NotFound
from app.core.security import hash_token, new_token
from app.runs.models import ACTIVE, Run
from app.stations.models import Station, StationCalibration
from app.stations.schemas import BaselineRead, HealthRead, StationRead, StationStatus

TOKEN_PREFIX = "nxs"  # noqa: S105 - a public prefix, not a secret


def derive_status(station: Station, *, now: datetime, timeout_s: float) -> StationStatus:
    """Status from the stored facts: maintenance > offline > faulted > busy > idle."""
    if station.in_maintenance:
        return "maintenance"
    seen = station.last_seen_at
    if not station.online or seen is None or now - seen > timedelta(seconds=timeout_s):
        return "offline"
    if station.fault_reason:
        return "faulted"
    return "busy" if station.current_run_id is not None else "idle"


def status_reason(station: Station, status: StationStatus) -> str | None:
    """Why the station is out of service: the maintenance reason, or the fault; else None."""
    if status == "maintenance":
        return station.maintenance_reason
    return station.fault_reason if status == "faulted" else None


def to_read(station: Station, *, timeout_s: float) -> StationRead:
    """The API view of a station."""
    status = derive_status(station, now=utcnow(), timeout_s=timeout_s)
    return StationRead(
        id=station.id,
        name=station.name,
        kind=station.kind,
        simulated=station.simulated,
        status=status,
        status_reason=status_reason(station, status),
        fault_reason=station.fault_reason,
        battery_mv=station.battery_mv,
        firmware=station.firmware,
        last_seen_at=station.last_seen_at,
        current_run_id=station.current_run_id,
    )


def baseline_read(row: StationCalibration) -> BaselineRead:
    """The API view of a calibration."""
    return BaselineRead.model_validate(row, from_attributes=True)


def health_read(station: Station) -> HealthRead:
    """The API view of the station's last health check."""
    return HealthRead(
        checked_at=station.last_health_at,
        ok=station.last_health_ok,
        detail=station.last_health_detail,
    )


def to_read_with_health(
    station: Station, *, baseline: StationCalibration | None, timeout_s: float
) -> StationRead:
    """:func:`to_read` with the station's baseline and last health check."""
    read = to_read(station, timeout_s=timeout_s)
    read.baseline = baseline_read(baseline) if baseline is not None else None
    read.health = health_read(station)
    return read


def list_stations(db: Session) -> list[Station]:
    """Every station, by name."""
    return list(db.scalars(select(Station).order_by(Station.name)))


def get(db: Session, *, station_id: int) -> Station:
    """One station; ``NotFound`` otherwise."""
    station = db.get(Station, station_id)
    if station is None:
        raise NotFound(f"no station with id {station_id}", field="station_id")
    return station


def create(db: Session, *, name: str, kind: str = "sim") -> tuple[Station, str]:
    """Register a station; returns it and its agent token (the secret, shown once)."""
    if db.scalars(select(Station).where(Station.name == name)).first() is not None:
        raise Conflict(f"a station called {name!r} exists", field="name")
    token, digest = new_token(TOKEN_PREFIX)
    station = Station(name=name, kind=kind, simulated=kind == "sim", token_hash=digest)
    db.add(station)
    db.flush()
    return station, token


def rotate_token(db: Session, *, station: Station) -> str:
    """Give the station a new agent token (the old one stops working); returns it."""
    token, digest = new_token(TOKEN_PREFIX)
    station.token_hash = digest
    return token


def by_token(db: Session, *, token: str) -> Station | None:
    """The station whose agent token this is, or None."""
    query = select(Station).where(Station.token_hash == hash_token(token))
    return db.scalars(query).first()


def take_out_of_service(db: Session, *, station: Station, reason: str) -> None:
    """Put the station in maintenance with ``reason`` (a new reason replaces the old one).

    Its current run, if any, goes on to its end; no run is dispatched to it until
    :func:`return_to_service`.
    """
    station.in_maintenance, station.maintenance_reason = True, reason


def return_to_service(db: Session, *, station: Station) -> None:
    """End maintenance and clear a fault: the station takes runs again once it is online."""
    station.in_maintenance, station.maintenance_reason, station.fault_reason = False, None, None


def current_run(db: Session, *, station: Station) -> Run:
    """The run the station holds (assigned or running); ``Conflict`` when it holds none."""
    run = db.get(Run, station.current_run_id) if station.current_run_id is not None else None
    if run is None or run.status not in ACTIVE:
        raise Conflict(f"station {station.name} has no current run")
    return run
