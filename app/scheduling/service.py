"""Lab sessions: create, read, list, change and delete a group's sessions.

A group's sessions never overlap. Overlap is checked after the row is written, with the group
row locked (PostgreSQL) or the write lock held (SQLite), so two concurrent requests cannot both
slip past the check.
"""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from app.core.errors import Conflict, InvalidInput, NotFound
from app.courses import access
from app.courses.models import CourseGroup, Team, TeamMember
from app.scheduling import assignments
from app.scheduling.calendar import describe, overlapping
from app.scheduling.models import LabSession, SessionAssignment
from app.scheduling.schemas import SessionCreate, SessionUpdate
from app.users.models import User


def _check_times(starts_at: datetime, ends_at: datetime) -> None:
    if ends_at <= starts_at:
        raise InvalidInput("must be after starts_at", field="ends_at")


def _check_group_free(db: Session, *, session: LabSession) -> None:
    db.flush()
    clash = [
        other
        for other in overlapping(
            db, starts_at=session.starts_at, ends_at=session.ends_at, exclude_id=session.id
        )
        if other.group_id == session.group_id
    ]
    if clash:
        db.rollback()
        raise Conflict(
            f"the group already has {describe(clash[0])} at that time", field="starts_at"
        )


def _group(db: Session, *, course_id: int, group_id: int) -> CourseGroup:
    query = select(CourseGroup).where(CourseGroup.id == group_id).with_for_update()
    group = db.scalars(query).first()
    if group is None or group.course_id != course_id:
        raise InvalidInput(f"course {course_id} has no group {group_id}", field="group_id")
    return group


def create(db: Session, *, body: SessionCreate) -> LabSession:
    """Add a session; ``InvalidInput`` for bad times or a group of another course, ``Conflict``
    when the group has another session at that time."""
    _check_times(body.starts_at, body.ends_at)
    _group(db, course_id=body.course_id, group_id=body.group_id)
    session = LabSession(**body.model_dump())
    db.add(session)
    _check_group_free(db, session=session)
    return session


def update(db: Session, *, session: LabSession, body: SessionUpdate) -> LabSession:
    """Change a session's lab, times or title; the same checks as :func:`create`, and its
    stations must still be free of other sessions at the new times."""
    changes = body.model_dump(exclude_unset=True)
    for name in ("lab", "starts_at", "ends_at"):
        if name in changes and changes[name] is None:
            raise InvalidInput("may not be null", field=name)
    _group(db, course_id=session.course_id, group_id=session.group_id)
    for name, value in changes.items():
        setattr(session, name, value)
    _check_times(session.starts_at, session.ends_at)
    _check_group_free(db, session=session)
    assignments.check_stations_free(
        db, session=session, stations=assignments.stations_of(db, session=session)
    )
    return session


def remove(db: Session, *, session: LabSession) -> None:
    """Delete a session and its assignments."""
    db.execute(delete(SessionAssignment).where(SessionAssignment.session_id == session.id))
    db.delete(session)


def get(db: Session, *, session_id: int) -> LabSession:
    """A session; ``NotFound`` otherwise."""
    session = db.get(LabSession, session_id)
    if session is None:
        raise NotFound(f"no session {session_id}")
    return session


def student_team_ids(db: Session, *, user: User, group_id: int) -> set[int]:
    """The user's teams in ``group_id`` (empty for someone who is not in the group)."""
    query = (
        select(Team.id)
        .join(TeamMember, TeamMember.team_id == Team.id)
        .where(TeamMember.user_id == user.id, Team.group_id == group_id)
    )
    return set(db.scalars(query))


def get_visible(db: Session, *, user: User, session_id: int, manage: bool = False) -> LabSession:
    """A session the user may see (course staff; students of its group) or, with ``manage``,
    change (the course's instructors); ``NotFound`` for a session that is none of theirs."""
    session = get(db, session_id=session_id)
    missing = NotFound(f"no session {session_id}")
    if manage or access.staff_role(db, user=user, course_id=session.course_id) is not None:
        try:
            access.require_course(db, user=user, course_id=session.course_id, manage=manage)
        except NotFound as err:  # another course's session is missing too: no existence leak
            raise missing from err
    elif not student_team_ids(db, user=user, group_id=session.group_id):
        raise missing
    return session


def list_visible(
    db: Session,
    *,
    user: User,
    course_id: int | None,
    group_id: int | None,
    starts_from: datetime | None,
    ends_by: datetime | None,
) -> list[LabSession]:
    """Sessions the user may see that overlap ``[starts_from, ends_by)``, earliest first."""
    query = select(LabSession).order_by(LabSession.starts_at, LabSession.id)
    if course_id is not None:
        query = query.where(LabSession.course_id == course_id)
    if group_id is not None:
        query = query.where(LabSession.group_id == group_id)
    if starts_from is not None:
        query = query.where(LabSession.ends_at > starts_from)
    if ends_by is not None:
        query = query.where(LabSession.starts_at < ends_by)
    return [s for s in db.scalars(query) if _may_see(db, user=user, session=s)]


def _may_see(db: Session, *, user: User, session: LabSession) -> bool:
    if access.staff_role(db, user=user, course_id=session.course_id) is not None:
        return True
    return bool(student_team_ids(db, user=user, group_id=session.group_id))
