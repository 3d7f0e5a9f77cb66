"""The lab wall's snapshot: stations, their runs and queues, and the session's progress."""

from __future__ import annotations

from datetime import UTC, datetime, time

from sqlalchemy import ColumnElement, func, select
from sqlalchemy.orm import Session

from app.core.db import utcnow
from app.courses.models import Team
from app.runs.models import Run, RunStatus
from app.stations import service as stations
from app.stations.models import Station
from app.wall import sessions as lab_sessions
from app.wall.schemas import SessionProgress, WallQueue, WallRun, WallSnapshot, WallStation

ACTIVE_NOW = (RunStatus.ASSIGNED, RunStatus.RUNNING)
FAILED = (RunStatus.FAILED, RunStatus.INTERRUPTED)


def snapshot(db: Session, *, timeout_s: float) -> WallSnapshot:
    """Every station (by name) with its derived status, current run and queue; the progress.

    ``timeout_s`` is the agent timeout that makes a silent station offline.
    """
    now = utcnow()
    rows = stations.list_stations(db)
    runs = _current_runs(db, [s.current_run_id for s in rows if s.current_run_id is not None])
    queued = _queued_by_station(db)
    return WallSnapshot(
        server_time=now,
        stations=[_tile(s, now=now, timeout_s=timeout_s, runs=runs, queued=queued) for s in rows],
        queue=WallQueue(total=sum(queued.values()), any_station=queued.get(None, 0)),
        progress=session_progress(db, now=now),
    )


def _tile(
    station: Station,
    *,
    now: datetime,
    timeout_s: float,
    runs: dict[int, WallRun],
    queued: dict[int | None, int],
) -> WallStation:
    status = stations.derive_status(station, now=now, timeout_s=timeout_s)
    run_id = station.current_run_id
    return WallStation(
        id=station.id,
        name=station.name,
        kind=station.kind,
        simulated=station.simulated,
        status=status,
        status_reason=stations.status_reason(station, status),
        battery_mv=station.battery_mv,
        run=runs.get(run_id) if run_id is not None else None,
        queued=queued.get(station.id, 0),
    )


def _current_runs(db: Session, run_ids: list[int]) -> dict[int, WallRun]:
    if not run_ids:
        return {}
    query = (
        select(Run, Team.name)
        .outerjoin(Team, Team.id == Run.team_id)
        .where(Run.id.in_(run_ids), Run.status.in_(ACTIVE_NOW))
    )
    return {run.id: _wall_run(run, team) for run, team in db.execute(query)}


def _wall_run(run: Run, team: str | None) -> WallRun:
    controller = run.request.get("controller", {}) if isinstance(run.request, dict) else {}
    return WallRun(
        id=run.id,
        status=run.status,
        label=run.label,
        team=team,
        controller=str(controller.get("kind", "")),
        ts_ms=run.ts_ms,
        duration_s=run.duration_s,
        started_at=run.started_at,
    )


def _queued_by_station(db: Session) -> dict[int | None, int]:
    """Queued runs by requested station (None: any station)."""
    query = (
        select(Run.requested_station_id, func.count())
        .where(Run.status == RunStatus.QUEUED)
        .group_by(Run.requested_station_id)
    )
    return {station_id: int(n) for station_id, n in db.execute(query)}


def _count_by_status(db: Session, condition: ColumnElement[bool]) -> dict[str, int]:
    query = select(Run.status, func.count()).where(condition).group_by(Run.status)
    return {status: int(n) for status, n in db.execute(query)}


def start_of_today(now: datetime) -> datetime:
    """Midnight of ``now``'s day in the server's local time zone, in UTC."""
    local = now.astimezone()
    return datetime.combine(local.date(), time(0), tzinfo=local.tzinfo).astimezone(UTC)


def session_progress(db: Session, *, now: datetime) -> SessionProgress:
    """The lab session's progress, as the wall's header shows it.

    Today's totals (from local midnight): runs finished today by outcome, runs active and
    queued now, the teams that started a run today; and each lab session on now with its
    teams' progress (``app.wall.sessions``).
    """
    since = start_of_today(now)
    finished = _count_by_status(db, Run.finished_at >= since)
    current = _count_by_status(db, Run.status.in_((RunStatus.QUEUED, *ACTIVE_NOW)))
    teams = db.scalar(
        select(func.count(func.distinct(Run.team_id))).where(
            Run.started_at >= since, Run.team_id.is_not(None)
        )
    )
    return SessionProgress(
        title="Today",
        since=since,
        runs_completed=int(finished.get(RunStatus.COMPLETED, 0)),
        runs_failed=sum(int(finished.get(s, 0)) for s in FAILED),
        runs_active=sum(int(current.get(s, 0)) for s in ACTIVE_NOW),
        runs_queued=int(current.get(RunStatus.QUEUED, 0)),
        teams_started=int(teams or 0),
        sessions=lab_sessions.on_now(db, now=now),
    )
