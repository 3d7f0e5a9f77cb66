"""The queue as the policy sees it, read from the database (shared by dispatch and forecast)."""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.runs.models import Run, RunPurpose, RunStatus
from app.scheduling.forecast import Estimate, Latency, forecast
from app.scheduling.models import LabSession, SessionAssignment
from app.scheduling.policy import QueuedRun, Reservation, team_key
from app.stations.models import Station
from app.stations.service import derive_status

QUEUE_SCAN = 500
LATENCY_SAMPLE = 30
HORIZON = timedelta(days=1)


@dataclass(frozen=True)
class QueueState:
    """Queued runs in submission order, session reservations and when each team was last served."""

    queued: list[QueuedRun]
    reservations: list[Reservation]
    served: dict[str, float]


def queued_runs(db: Session, *, limit: int = QUEUE_SCAN) -> list[QueuedRun]:
    """The oldest ``limit`` queued runs, in submission order."""
    rows = db.execute(
        select(
            Run.id,
            Run.team_id,
            Run.created_by_id,
            Run.requested_station_id,
            Run.duration_s,
            Run.created_at,
        )
        .where(Run.status == RunStatus.QUEUED, Run.purpose == RunPurpose.EXPERIMENT)
        .where(Run.twin_of_station_id.is_(None))  # twins wait for a simulator slot (runs/twin.py)
        .order_by(Run.id)
        .limit(limit)
    ).all()
    return [
        QueuedRun(
            r.id,
            team_key(r.team_id, r.created_by_id),
            r.requested_station_id,
            r.duration_s,
            r.created_at.timestamp(),
        )
        for r in rows
    ]


def reservations(db: Session, *, now: datetime, horizon: timedelta = HORIZON) -> list[Reservation]:
    """Station reservations of the sessions on at ``now`` or starting within ``horizon``."""
    rows = db.execute(
        select(
            SessionAssignment.station_id,
            SessionAssignment.team_id,
            LabSession.starts_at,
            LabSession.ends_at,
        )
        .join(LabSession, LabSession.id == SessionAssignment.session_id)
        .where(LabSession.ends_at > now, LabSession.starts_at < now + horizon)
    ).all()
    return [Reservation(r.station_id, team_key(r.team_id, 0), r.starts_at, r.ends_at) for r in rows]


def last_served(db: Session, *, queued: Sequence[QueuedRun]) -> dict[str, float]:
    """Team key → epoch seconds of its latest assignment, for the teams in ``queued``."""
    teams = {int(k.split(":")[1]) for k in {r.team for r in queued} if k.startswith("team:")}
    users = {int(k.split(":")[1]) for k in {r.team for r in queued} if k.startswith("user:")}
    served: dict[str, float] = {}
    if teams:
        rows = db.execute(
            select(Run.team_id, func.max(Run.assigned_at))
            .where(Run.team_id.in_(teams), Run.assigned_at.is_not(None))
            .group_by(Run.team_id)
        ).all()
        served.update({f"team:{t}": _epoch(at) for t, at in rows if at is not None})
    if users:
        rows = db.execute(
            select(Run.created_by_id, func.max(Run.assigned_at))
            .where(Run.team_id.is_(None), Run.created_by_id.in_(users))
            .where(Run.assigned_at.is_not(None))
            .group_by(Run.created_by_id)
        ).all()
        served.update({f"user:{u}": _epoch(at) for u, at in rows if at is not None})
    return served


def _epoch(at: datetime | str) -> float:
    # max() over a UtcDateTime column comes back untyped on SQLite (a naive ISO string).
    if isinstance(at, str):
        at = datetime.fromisoformat(at)
    return at.timestamp() if at.tzinfo is not None else at.replace(tzinfo=UTC).timestamp()


def load(db: Session, *, now: datetime) -> QueueState:
    """Everything :func:`policy.choose` needs at ``now``."""
    queued = queued_runs(db)
    return QueueState(queued, reservations(db, now=now), last_served(db, queued=queued))


def measured_latency(db: Session) -> Latency:
    """Median start and end latency [s] of the latest completed runs (defaults without any)."""
    rows = db.execute(
        select(Run.assigned_at, Run.started_at, Run.finished_at, Run.duration_s)
        .where(Run.status == RunStatus.COMPLETED, Run.assigned_at.is_not(None))
        .where(Run.started_at.is_not(None), Run.finished_at.is_not(None))
        .order_by(Run.id.desc())
        .limit(LATENCY_SAMPLE)
    ).all()
    if not rows:
        return Latency()
    start = [(r.started_at - r.assigned_at).total_seconds() for r in rows]
    end = [(r.finished_at - r.started_at).total_seconds() - r.duration_s for r in rows]
    return Latency(_clip(statistics.median(start)), _clip(statistics.median(end)))


def _clip(value_s: float) -> float:
    return min(max(value_s, 0.0), 10.0)


def station_free_times(
    db: Session, *, now: datetime, timeout_s: float, latency: Latency
) -> dict[int, datetime]:
    """In-service station id (idle or busy; not offline, maintenance or faulted) → when it is
    expected to be free: now when idle, else its run's expected end."""
    stations = db.scalars(select(Station).order_by(Station.id)).all()
    busy = {s.current_run_id for s in stations if s.current_run_id is not None}
    runs = {r.id: r for r in db.scalars(select(Run).where(Run.id.in_(busy)))} if busy else {}
    free: dict[int, datetime] = {}
    for station in stations:
        status = derive_status(station, now=now, timeout_s=timeout_s)
        if status in ("idle", "busy"):
            run = runs.get(station.current_run_id) if station.current_run_id else None
            free[station.id] = _expected_end(run, now=now, latency=latency)
    return free


def _expected_end(run: Run | None, *, now: datetime, latency: Latency) -> datetime:
    if run is None or run.status not in (RunStatus.ASSIGNED, RunStatus.RUNNING):
        return now
    tail = timedelta(seconds=run.duration_s + latency.end_s)
    if run.started_at is not None:
        return max(run.started_at + tail, now)
    begun = run.assigned_at or now
    return max(begun + timedelta(seconds=latency.start_s) + tail, now)


def estimates(db: Session, *, now: datetime, timeout_s: float) -> dict[int, Estimate]:
    """Queued run id → its position and estimated start (see ``forecast``)."""
    state = load(db, now=now)
    latency = measured_latency(db)
    return forecast(
        stations=station_free_times(db, now=now, timeout_s=timeout_s, latency=latency),
        queued=state.queued,
        reservations=state.reservations,
        served=state.served,
        now=now,
        latency=latency,
        all_stations=list(db.scalars(select(Station.id))),
    )
