"""How many samples a run may log: as many as a station that could execute it can.

The limit comes from one place: what the connected agents declare in their ``hello``
capabilities (``max_log_samples``, recorded with the station by whichever server process holds
the agent), else the setting ``max_run_samples`` (by default the NXT runner's 20 000). A run
for a given station is held to that station's limit; a run for any station to the largest.
"""

from __future__ import annotations

from collections.abc import Mapping

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.errors import InvalidInput
from app.core.settings import Settings
from app.stations.models import Station

Declared = Mapping[int, int]
"""Station id → the samples its connected agent declares it can log."""


def declared_max_samples(db: Session) -> dict[int, int]:
    """Station id → the log length its connected agent declares (``max_log_samples`` of the
    hello's capabilities, recorded by whichever process holds the agent), for the stations
    whose agents declare one."""
    rows = db.execute(
        select(Station.id, Station.max_log_samples).where(
            Station.online.is_(True), Station.max_log_samples.is_not(None)
        )
    ).all()
    return {row.id: row.max_log_samples for row in rows}


def max_run_samples(*, settings: Settings, declared: Declared, station_id: int | None) -> int:
    """The most samples a run may log on ``station_id`` (None: on any station)."""
    if station_id is not None:
        return declared.get(station_id, settings.max_run_samples)
    return max(declared.values(), default=settings.max_run_samples)


def check_samples(
    *, ts_ms: int, duration_s: float, settings: Settings, declared: Declared, station_id: int | None
) -> None:
    """Refuse (``InvalidInput`` on ``duration_s``) a run no station could log completely."""
    limit = max_run_samples(settings=settings, declared=declared, station_id=station_id)
    n_samples = round(duration_s * 1000 / ts_ms)  # as RunSpec.n_samples counts them
    if n_samples > limit:
        where = "the station logs" if station_id is not None else "stations log"
        raise InvalidInput(
            f"{duration_s:g} s at Ts = {ts_ms} ms is {n_samples} samples; {where} at most "
            f"{limit}: shorten the run to {limit * ts_ms / 1000:g} s or lengthen ts_ms",
            field="duration_s",
        )
