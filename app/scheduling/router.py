"""Lab session routes (authenticated): the calendar and the team at each station.

Course instructors create and change sessions; the course's staff read them; a student reads
the sessions of their own group, with their own team's station only.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, status
from pydantic import AwareDatetime

from app.core.deps import CurrentUser, SessionDep
from app.core.inputs import Id
from app.core.openapi_errors import errors
from app.courses import access
from app.courses.models import CourseGroup
from app.scheduling import assignments, calendar, plan_import, service
from app.scheduling.models import LabSession
from app.scheduling.plan_import import PlanImport
from app.scheduling.schemas import (
    AssignmentIn,
    AssignmentRead,
    SessionCreate,
    SessionRead,
    SessionUpdate,
)
from app.users.models import User

router = APIRouter(prefix="/api/v1/sessions", tags=["sessions"])
# The course in the body may be missing or not the caller's; a session may clash with another.
CREATES = errors(404, 409)


def _read(db: SessionDep, user: User, session: LabSession) -> SessionRead:
    staff = access.staff_role(db, user=user, course_id=session.course_id) is not None
    mine = None if staff else service.student_team_ids(db, user=user, group_id=session.group_id)
    group = db.get(CourseGroup, session.group_id)
    rows = assignments.rows_of(db, session=session)
    return SessionRead(
        id=session.id,
        course_id=session.course_id,
        group_id=session.group_id,
        group_name=group.name if group else "",
        lab=session.lab,
        starts_at=session.starts_at,
        ends_at=session.ends_at,
        title=session.title,
        active=calendar.is_active(session),
        assignments=assignments.to_read(db, rows=rows, team_ids=mine),
    )


@router.post("", response_model=SessionRead, status_code=status.HTTP_201_CREATED, responses=CREATES)
def create_session(body: SessionCreate, db: SessionDep, user: CurrentUser) -> SessionRead:
    """Add a session of a course group (the course's instructors)."""
    access.require_course(db, user=user, course_id=body.course_id, manage=True)
    session = service.create(db, body=body)
    db.commit()
    return _read(db, user, session)


@router.post(
    "/import",
    response_model=list[SessionRead],
    status_code=status.HTTP_201_CREATED,
    responses=CREATES,
)
def import_sessions(body: PlanImport, db: SessionDep, user: CurrentUser) -> list[SessionRead]:
    """Create the sessions of a term-planner result with their stations, all or none."""
    access.require_course(db, user=user, course_id=body.course_id, manage=True)
    made = plan_import.import_plan(db, body=body)
    db.commit()
    return [_read(db, user, s) for s in made]


@router.get("", response_model=list[SessionRead])
def read_sessions(
    db: SessionDep,
    user: CurrentUser,
    course_id: Id | None = None,
    group_id: Id | None = None,
    starts_from: Annotated[
        AwareDatetime | None, Query(alias="from", description="sessions ending after this")
    ] = None,
    ends_by: Annotated[
        AwareDatetime | None, Query(alias="to", description="sessions starting before this")
    ] = None,
) -> list[SessionRead]:
    """The sessions the caller may see, earliest first, optionally within a time range."""
    found = service.list_visible(
        db,
        user=user,
        course_id=course_id,
        group_id=group_id,
        starts_from=starts_from,
        ends_by=ends_by,
    )
    return [_read(db, user, s) for s in found]


@router.get("/{session_id}", response_model=SessionRead)
def read_session(session_id: Id, db: SessionDep, user: CurrentUser) -> SessionRead:
    """One session with its assignments (a student sees their own team's)."""
    return _read(db, user, service.get_visible(db, user=user, session_id=session_id))


@router.patch("/{session_id}", response_model=SessionRead, responses=errors(409))
def update_session(
    session_id: Id, body: SessionUpdate, db: SessionDep, user: CurrentUser
) -> SessionRead:
    """Change a session's lab, times or title (the course's instructors)."""
    session = service.get_visible(db, user=user, session_id=session_id, manage=True)
    service.update(db, session=session, body=body)
    db.commit()
    return _read(db, user, session)


@router.delete("/{session_id}", response_model=SessionRead)
def delete_session(session_id: Id, db: SessionDep, user: CurrentUser) -> SessionRead:
    """Delete a session and its assignments; the reply is the session as it was."""
    session = service.get_visible(db, user=user, session_id=session_id, manage=True)
    gone = _read(db, user, session)
    service.remove(db, session=session)
    db.commit()
    return gone


@router.get("/{session_id}/assignments", response_model=list[AssignmentRead])
def read_assignments(session_id: Id, db: SessionDep, user: CurrentUser) -> list[AssignmentRead]:
    """Who works at which station (a student sees their own team's)."""
    return _read(db, user, service.get_visible(db, user=user, session_id=session_id)).assignments


@router.put("/{session_id}/assignments", response_model=list[AssignmentRead], responses=errors(409))
def replace_assignments(
    session_id: Id, body: list[AssignmentIn], db: SessionDep, user: CurrentUser
) -> list[AssignmentRead]:
    """Set the session's assignments (all of them; the previous ones are replaced)."""
    session = service.get_visible(db, user=user, session_id=session_id, manage=True)
    rows = assignments.replace(db, session=session, rows=body)
    db.commit()
    return assignments.to_read(db, rows=rows)


@router.post(
    "/{session_id}/assignments/auto", response_model=list[AssignmentRead], responses=errors(409)
)
def assign_automatically(session_id: Id, db: SessionDep, user: CurrentUser) -> list[AssignmentRead]:
    """Pair the group's teams (by name) with the free stations in service (by name)."""
    session = service.get_visible(db, user=user, session_id=session_id, manage=True)
    rows = assignments.auto_assign(db, session=session)
    db.commit()
    return assignments.to_read(db, rows=rows)
