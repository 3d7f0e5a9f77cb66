"""The dispatcher's hook for the server's own runs (calibrations, health checks).

They go before every student's run on their station, and they may run where a student's may
not: a calibration also on a station in maintenance (an instructor calibrates a repaired
station before returning it), a health check also on a faulted one (a passing check returns it
to service). Claims are the same compare-and-set as for other runs (``runs.lifecycle.claim``).
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.runs import lifecycle
from app.runs.models import Run, RunPurpose, RunStatus
from app.stations.models import Station

SystemClaim = tuple[int, int, dict[str, Any]]
"""(run id, station id, spec) of a claimed system run."""


def claim(db: Session, idle: set[int]) -> list[SystemClaim]:
    """Claim the oldest queued system run of each idle, connected station in ``idle``."""
    queued = db.scalars(
        select(Run)
        .where(
            Run.status == RunStatus.QUEUED,
            Run.purpose != RunPurpose.EXPERIMENT,
            Run.requested_station_id.in_(idle),
        )
        .order_by(Run.id)
    ).all()
    claims: list[SystemClaim] = []
    taken: set[int] = set()
    for run in queued:
        station = db.get(Station, run.requested_station_id)
        if station is None or station.id in taken or not _eligible(run, station):
            continue
        if lifecycle.claim(
            db,
            run_id=run.id,
            station_id=station.id,
            simulated=station.simulated,
            out_of_service_ok=True,
        ):
            taken.add(station.id)
            claims.append((run.id, station.id, run.spec))
    return claims


def _eligible(run: Run, station: Station) -> bool:
    if station.current_run_id is not None:
        return False
    return run.purpose == RunPurpose.CALIBRATION or not station.in_maintenance
