"""The wall's view of the lab sessions on now: per session its teams, how many have run
something in it and handed in its lab's worksheet, and the queue its stations serve first.

Counts follow what staff look for during a session:

- ``teams_ran``: assigned teams with a run started in the session's window;
- ``teams_submitted``: assigned teams that have handed in their worksheet for the session's lab
  (at any time: a worksheet handed in and returned still counts);
- ``queued``: queued runs the session's stations serve first (``app.scheduling.policy``): its
  teams' runs and runs that asked for one of its stations.
"""

from __future__ import annotations

import math
from datetime import datetime

from sqlalchemy import func, or_, select
from sqlalchemy.orm import Session

from app.courses.models import Course, CourseGroup, Team
from app.runs.models import Run, RunStatus
from app.scheduling.models import LabSession, SessionAssignment
from app.stations.models import Station
from app.wall.schemas import SessionOnNow, SessionTeam
from app.worksheets.models import Worksheet


def on_now(db: Session, *, now: datetime) -> list[SessionOnNow]:
    """The sessions on at ``now``, earliest start first, with their teams and counts."""
    query = (
        select(LabSession, Course.code, CourseGroup.name)
        .join(Course, Course.id == LabSession.course_id)
        .join(CourseGroup, CourseGroup.id == LabSession.group_id)
        .where(LabSession.starts_at <= now, LabSession.ends_at > now)
        .order_by(LabSession.starts_at, LabSession.id)
    )
    return [_progress(db, s, course=c, group=g, now=now) for s, c, g in db.execute(query)]


def _progress(
    db: Session, session: LabSession, *, course: str, group: str, now: datetime
) -> SessionOnNow:
    rows = db.execute(
        select(Team.id, Team.name, Station.id, Station.name)
        .select_from(SessionAssignment)
        .join(Team, Team.id == SessionAssignment.team_id)
        .join(Station, Station.id == SessionAssignment.station_id)
        .where(SessionAssignment.session_id == session.id)
        .order_by(Station.name)
    ).all()
    team_ids = [row[0] for row in rows]
    station_ids = [row[2] for row in rows]
    ran = set(
        db.scalars(
            select(Run.team_id).where(
                Run.team_id.in_(team_ids),
                Run.started_at >= session.starts_at,
                Run.started_at < session.ends_at,
            )
        )
    )
    submitted = set(
        db.scalars(
            select(Worksheet.team_id).where(
                Worksheet.team_id.in_(team_ids),
                Worksheet.lab == session.lab,
                Worksheet.first_submitted_at.is_not(None),
            )
        )
    )
    queued = db.scalar(
        select(func.count()).where(
            Run.status == RunStatus.QUEUED,
            or_(Run.team_id.in_(team_ids), Run.requested_station_id.in_(station_ids)),
        )
    )
    teams = [
        SessionTeam(
            id=team_id,
            name=name,
            station_id=station_id,
            station=station,
            ran=team_id in ran,
            submitted=team_id in submitted,
        )
        for team_id, name, station_id, station in rows
    ]
    return SessionOnNow(
        id=session.id,
        course=course,
        group=group,
        lab=session.lab,
        title=session.title,
        starts_at=session.starts_at,
        ends_at=session.ends_at,
        minutes_left=math.ceil((session.ends_at - now).total_seconds() / 60),
        teams=teams,
        teams_ran=len(ran),
        teams_submitted=len(submitted),
        queued=int(queued or 0),
    )
