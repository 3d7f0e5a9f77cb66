"""The agent endpoint's database work (run in a worker thread, never on the event loop)."""

from __future__ import annotations

from datetime import timedelta
from typing import Any, cast

from sqlalchemy import CursorResult, select, update
from sqlalchemy.orm import Session, sessionmaker

from app.core.db import transaction, utcnow
from app.realtime.agent_messages import DeviceHello
from app.runs.models import Run, RunStatus
from app.stations import service as stations
from app.stations.models import Station


def authenticate(factory: sessionmaker[Session], token: str) -> tuple[int, str] | None:
    """(station id, name) for an agent token, or None."""
    with factory() as db:
        station = stations.by_token(db, token=token)
        return (station.id, station.name) if station else None


def mark_online(
    factory: sessionmaker[Session],
    *,
    station_id: int,
    connection_id: str,
    server_id: str,
    device: DeviceHello,
    max_log_samples: int | None,
) -> None:
    """Record the agent's hello (validated): online on ``server_id`` with this connection,
    device facts and declared log length, last seen now."""
    with transaction(factory) as db:
        station = db.get(Station, station_id)
        assert station is not None
        station.online, station.connection_id, station.last_seen_at = True, connection_id, utcnow()
        station.server_id, station.max_log_samples = server_id, max_log_samples
        station.kind = device.kind or station.kind
        station.simulated = station.simulated if device.simulated is None else device.simulated
        station.device_name = device.name or None
        station.firmware = device.firmware or None
        station.battery_mv = device.battery_mv


def holds_run(factory: sessionmaker[Session], *, station_id: int, run_id: int) -> bool:
    """Whether the station holds ``run_id`` now (assigned to it or running on it)."""
    with factory() as db:
        held = db.scalar(
            select(Run.id).where(
                Run.id == run_id,
                Run.station_id == station_id,
                Run.status.in_((RunStatus.ASSIGNED, RunStatus.RUNNING)),
            )
        )
        return held is not None


def heartbeat(
    factory: sessionmaker[Session],
    *,
    station_id: int,
    connection_id: str,
    battery_mv: int | None,
) -> None:
    """Refresh last-seen (and the battery [mV], validated) while this connection is the
    station's current one."""
    values: dict[str, Any] = {"last_seen_at": utcnow(), "online": True}
    if battery_mv is not None:
        values["battery_mv"] = battery_mv
    with transaction(factory) as db:
        db.execute(
            update(Station)
            .where(Station.id == station_id, Station.connection_id == connection_id)
            .values(**values)
        )


def mark_offline(factory: sessionmaker[Session], *, station_id: int, connection_id: str) -> bool:
    """The connection ended: offline, unless a newer connection already took over (then
    False: the station and its run are the newer connection's)."""
    with transaction(factory) as db:
        result = db.execute(
            update(Station)
            .where(Station.id == station_id, Station.connection_id == connection_id)
            .values(online=False, connection_id=None, server_id=None, max_log_samples=None)
        )
        return bool(cast("CursorResult[Any]", result).rowcount)


def idle(factory: sessionmaker[Session], *, timeout_s: float) -> dict[int, str]:
    """Station id → connection id of every station whose agent is connected to some process,
    was heard from within ``timeout_s`` [s], and holds no run."""
    cutoff = utcnow() - timedelta(seconds=timeout_s)
    with factory() as db:
        rows = db.execute(
            select(Station.id, Station.connection_id).where(
                Station.online.is_(True),
                Station.connection_id.is_not(None),
                Station.last_seen_at >= cutoff,
                Station.current_run_id.is_(None),
            )
        ).all()
        return {row.id: row.connection_id for row in rows}
