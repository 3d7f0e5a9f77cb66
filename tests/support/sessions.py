"""Lab sessions for tests: a group with a session and its teams at their stations."""

from __future__ import annotations

from datetime import timedelta

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.db import utcnow
from app.courses import service as courses
from app.courses.models import Course, Team
from app.scheduling.models import LabSession, SessionAssignment
from tests.support.factories import Lab


def plan(db: Session, lab: Lab, *, starts_h: float, hours: float = 2.0) -> int:
    """Group G (teams A at S01, B at S02) with a lab-1 session starting ``starts_h`` hours
    from now; its id."""
    course = db.scalars(select(Course).where(Course.code == "T")).one()
    group = courses.create_group(db, course=course, name="G")
    start = utcnow() + timedelta(hours=starts_h)
    session = LabSession(
        course_id=course.id,
        group_id=group.id,
        lab=1,
        starts_at=start,
        ends_at=start + timedelta(hours=hours),
        title="Lab 1, group G",
    )
    db.add(session)
    db.flush()
    for name, station in (("A", "S01"), ("B", "S02")):
        team = db.scalars(select(Team).where(Team.name == name)).one()
        team.group_id = group.id
        db.add(
            SessionAssignment(
                session_id=session.id, team_id=team.id, station_id=lab.station_ids[station]
            )
        )
    db.commit()
    return session.id
