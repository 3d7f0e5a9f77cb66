"""Sessions from a term-planner result (``planner.plan_term``): the calendar in one request.

The planner numbers teams within their group and stations from 1; here team *n* is the group's
*n*-th team by name and station *n* the *n*-th station by name. Its times are naive wall-clock
times at the lab, read in the given time zone. Everything is checked as for single sessions,
and a station in maintenance is refused (409 naming ``sessions.i.stations``): one refusal
stores nothing.
"""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime
from typing import TypeVar
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.errors import Conflict, DomainError, InvalidInput
from app.core.inputs import Id
from app.courses.models import CourseGroup, Team
from app.scheduling import assignments, service
from app.scheduling.models import LabSession
from app.scheduling.planner_result import Session as PlannedSession
from app.scheduling.schemas import AssignmentIn, SessionCreate
from app.stations.models import Station

T = TypeVar("T")


class PlannedSessionIn(BaseModel):
    """One session of the planner's result (its ``lab, group, start, end, teams, stations``)."""

    model_config = ConfigDict(extra="ignore")

    lab: int = Field(ge=1, le=3)
    group: str = Field(description="the course group's name")
    start: datetime = Field(description="wall-clock time at the lab (no offset)")
    end: datetime
    teams: list[int] = Field(description="team numbers within the group, from 1")
    stations: list[int] = Field(description="station numbers, from 1; teams[i] at stations[i]")

    @classmethod
    def of(cls, planned: PlannedSession) -> PlannedSessionIn:
        """The API form of a planner session."""
        return cls(**{k: getattr(planned, k) for k in cls.model_fields})


class PlanImport(BaseModel):
    """A planner result to put in a course's calendar."""

    model_config = ConfigDict(extra="forbid")

    course_id: Id
    timezone: str = Field(default="UTC", description="IANA name, e.g. Europe/Madrid")
    sessions: list[PlannedSessionIn]


def _zone(name: str) -> ZoneInfo:
    try:
        return ZoneInfo(name)
    except (ZoneInfoNotFoundError, ValueError) as err:
        raise InvalidInput(f"unknown time zone {name!r}", field="timezone") from err


def _at(moment: datetime, zone: ZoneInfo) -> datetime:
    return moment.replace(tzinfo=zone) if moment.tzinfo is None else moment


def _pick(items: Sequence[T], number: int, what: str, field: str) -> T:
    if not 1 <= number <= len(items):
        raise InvalidInput(f"no {what} {number} (there are {len(items)})", field=field)
    return items[number - 1]


def _in_service(station: Station) -> Station:
    """``station``, or ``Conflict`` (field ``stations``) when it is in maintenance."""
    if station.in_maintenance:
        why = f" ({station.maintenance_reason})" if station.maintenance_reason else ""
        raise Conflict(
            f"station {station.name} is in maintenance{why}: put it back in service, or plan "
            "the term on the stations in service",
            field="stations",
        )
    return station


def import_plan(db: Session, *, body: PlanImport) -> list[LabSession]:
    """Create every session with its assignments; ``InvalidInput`` (field ``sessions.i.…``) or
    ``Conflict`` as for single sessions, nothing stored then."""
    zone = _zone(body.timezone)
    groups = {
        g.name: g.id
        for g in db.scalars(select(CourseGroup).where(CourseGroup.course_id == body.course_id))
    }
    stations = list(db.scalars(select(Station).order_by(Station.name)))
    made: list[LabSession] = []
    for i, planned in enumerate(body.sessions):
        try:
            made.append(_one(db, body.course_id, planned, zone, groups, stations))
        except InvalidInput as err:
            db.rollback()
            raise InvalidInput(err.message, field=f"sessions.{i}.{err.field}") from err
        except DomainError as err:
            db.rollback()
            field = f"sessions.{i}.{err.field}" if err.field else None
            raise type(err)(f"sessions.{i}: {err.message}", field=field) from err
    return made


def _one(
    db: Session,
    course_id: int,
    planned: PlannedSessionIn,
    zone: ZoneInfo,
    groups: dict[str, int],
    stations: list[Station],
) -> LabSession:
    if planned.group not in groups:
        raise InvalidInput(f"the course has no group {planned.group!r}", field="group")
    group_id = groups[planned.group]
    teams = list(db.scalars(select(Team.id).where(Team.group_id == group_id).order_by(Team.name)))
    rows = [
        AssignmentIn(
            team_id=_pick(teams, team, "team", "teams"),
            station_id=_in_service(_pick(stations, station, "station", "stations")).id,
        )
        for team, station in zip(planned.teams, planned.stations, strict=False)
    ]
    session = service.create(
        db,
        body=SessionCreate(
            course_id=course_id,
            group_id=group_id,
            lab=planned.lab,
            starts_at=_at(planned.start, zone),
            ends_at=_at(planned.end, zone),
            title=f"Lab {planned.lab}",
        ),
    )
    assignments.replace(db, session=session, rows=rows)
    return session
