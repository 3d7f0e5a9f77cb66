"""The agent endpoint's database work (run in a worker thread, never on the event loop)."""

from __future__ import annotations

from typing import Any

from sqlalchemy import update
from sqlalchemy.orm import Session, sessionmaker

from app.core.db import transaction, utcnow
from app.stations import service as stations
from app.stations.models import Station


def authenticate(factory: sessionmaker[Session], token: str) -> tuple[int, str] | None:
    """(station id, name) for an agent token, or None."""
    with factory() as db:
        station = stations.by_token(db, token=token)
        return (station.id, station.name) if station else None


def mark_online(
    factory: sessionmaker[Session], *, station_id: int, connection_id: str, device: dict[str, Any]
) -> None:
    """Record the agent's hello: online, device facts, last seen now."""
    battery = device.get("battery_mv")
    with transaction(factory) as db:
        station = db.get(Station, station_id)
        assert station is not None
        station.online, station.connection_id, station.last_seen_at = True, connection_id, utcnow()
        station.kind = str(device.get("kind", station.kind))[:16]
        station.simulated = bool(device.get("simulated", station.simulated))
        station.device_name = str(device.get("name") or "")[:64] or None
        station.firmware = str(device.get("firmware") or "")[:64] or None
        station.battery_mv = int(battery) if isinstance(battery, int | float) else None


def heartbeat(
    factory: sessionmaker[Session], *, station_id: int, connection_id: str, battery_mv: object
) -> None:
    """Refresh last-seen (and the battery) while this connection is the station's current one."""
    values: dict[str, Any] = {"last_seen_at": utcnow(), "online": True}
    if isinstance(battery_mv, int | float):
        values["battery_mv"] = int(battery_mv)
    with transaction(factory) as db:
        db.execute(
            update(Station)
            .where(Station.id == station_id, Station.connection_id == connection_id)
            .values(**values)
        )


def mark_offline(factory: sessionmaker[Session], *, station_id: int, connection_id: str) -> None:
    """The connection ended: offline, unless a newer connection already took over."""
    with transaction(factory) as db:
        db.execute(
            update(Station)
            .where(Station.id == station_id, Station.connection_id == connection_id)
            .values(online=False, connection_id=None)
        )
