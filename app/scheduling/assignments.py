"""Which team of a session's group works at which station.

One station per team and one team per station in a session (409 otherwise), and a station is
never given to two sessions that overlap in time. ``auto_assign`` pairs the group's teams with
members, by name, with the free stations, by name (a team nobody is in gets no station).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from app.core.errors import Conflict, InvalidInput
from app.courses.models import Team, TeamMember
from app.scheduling.calendar import describe, overlapping
from app.scheduling.models import LabSession, SessionAssignment
from app.scheduling.schemas import AssignmentIn, AssignmentRead
from app.stations.models import Station


def rows_of(db: Session, *, session: LabSession) -> list[SessionAssignment]:
    """The session's assignments."""
    query = select(SessionAssignment).where(SessionAssignment.session_id == session.id)
    return list(db.scalars(query))


def stations_of(db: Session, *, session: LabSession) -> dict[int, int]:
    """Station id → team id, for the session."""
    return {row.station_id: row.team_id for row in rows_of(db, session=session)}


def check_stations_free(db: Session, *, session: LabSession, stations: Mapping[int, int]) -> None:
    """``Conflict`` when one of ``stations`` is given to a team in an overlapping session."""
    others = overlapping(
        db, starts_at=session.starts_at, ends_at=session.ends_at, exclude_id=session.id
    )
    for other in others:
        for row in rows_of(db, session=other):
            if row.station_id in stations:
                name = db.get(Station, row.station_id)
                label = name.name if name is not None else str(row.station_id)
                db.rollback()
                raise Conflict(f"station {label} is taken by {describe(other)}")


def _check_rows(db: Session, *, session: LabSession, rows: Sequence[AssignmentIn]) -> None:
    teams: dict[int, int] = {}
    stations: dict[int, int] = {}
    for i, row in enumerate(rows):
        team = db.get(Team, row.team_id)
        if team is None or team.course_id != session.course_id or team.group_id != session.group_id:
            raise InvalidInput("not a team of the session's group", field=f"{i}.team_id")
        station = db.get(Station, row.station_id)
        if station is None:
            raise InvalidInput(f"no station with id {row.station_id}", field=f"{i}.station_id")
        if row.team_id in teams:
            raise Conflict(
                f"team {team.name} is assigned twice in this session", field=f"{i}.team_id"
            )
        if row.station_id in stations:
            raise Conflict(
                f"station {station.name} is given to two teams in this session",
                field=f"{i}.station_id",
            )
        teams[row.team_id], stations[row.station_id] = row.station_id, row.team_id


def replace(
    db: Session, *, session: LabSession, rows: Sequence[AssignmentIn]
) -> list[SessionAssignment]:
    """Make ``rows`` the session's assignments (every previous one removed)."""
    _check_rows(db, session=session, rows=rows)
    db.execute(delete(SessionAssignment).where(SessionAssignment.session_id == session.id))
    made = [
        SessionAssignment(session_id=session.id, team_id=r.team_id, station_id=r.station_id)
        for r in rows
    ]
    db.add_all(made)
    db.flush()
    check_stations_free(db, session=session, stations={r.station_id: r.team_id for r in rows})
    return made


def auto_assign(db: Session, *, session: LabSession) -> list[SessionAssignment]:
    """Pair the group's teams that have members (by name) with the stations in service and not
    taken by an overlapping session (by name); ``Conflict`` when there are more such teams than
    stations. An empty team gets no station: nobody would work at it."""
    staffed = select(TeamMember.team_id).where(TeamMember.team_id == Team.id).exists()
    teams = list(
        db.scalars(
            select(Team).where(Team.group_id == session.group_id, staffed).order_by(Team.name)
        )
    )
    taken = {
        row.station_id
        for other in overlapping(
            db, starts_at=session.starts_at, ends_at=session.ends_at, exclude_id=session.id
        )
        for row in rows_of(db, session=other)
    }
    usable = db.scalars(
        select(Station)
        .where(Station.in_maintenance.is_(False), Station.fault_reason.is_(None))
        .order_by(Station.name)
    )
    free = [s for s in usable if s.id not in taken]
    if len(teams) > len(free):
        raise Conflict(
            f"the group has {len(teams)} teams with members but only {len(free)} stations are free "
            "during this session"
        )
    rows = [AssignmentIn(team_id=t.id, station_id=s.id) for t, s in zip(teams, free, strict=False)]
    return replace(db, session=session, rows=rows)


def to_read(
    db: Session, *, rows: Sequence[SessionAssignment], team_ids: set[int] | None = None
) -> list[AssignmentRead]:
    """The API view, by station name; only the teams in ``team_ids`` when given (students)."""
    shown = [r for r in rows if team_ids is None or r.team_id in team_ids]
    reads = []
    for row in shown:
        team, station = db.get(Team, row.team_id), db.get(Station, row.station_id)
        reads.append(
            AssignmentRead(
                team_id=row.team_id,
                team_name=team.name if team else "",
                station_id=row.station_id,
                station_name=station.name if station else "",
            )
        )
    return sorted(reads, key=lambda r: r.station_name)
