"""Team routes (authenticated): a course's teams and their members.

The course's staff see every team; a student sees only their own (another team is a 404).
Changes need an instructor of the course. A student is in at most one team per course (409),
and a team has at most ``NXTLAB_MAX_TEAM_SIZE`` members (2 by default).
"""

from __future__ import annotations

from fastapi import APIRouter, Response, status
from sqlalchemy.orm import Session

from app.core.deps import CurrentUser, SessionDep, SettingsDep
from app.core.inputs import Id
from app.core.openapi_errors import errors
from app.courses import access, service, teams
from app.courses.models import CourseGroup, Team
from app.courses.schemas import MemberAdd, MemberRead, TeamCreate, TeamRead, TeamUpdate

router = APIRouter(prefix="/api/v1/courses/{course_id}/teams", tags=["teams"])


def team_read(db: Session, *, team: Team, max_members: int) -> TeamRead:
    """The API view of a team; ``max_members`` is the course-wide limit on its size."""
    group = db.get(CourseGroup, team.group_id) if team.group_id is not None else None
    return TeamRead(
        id=team.id,
        course_id=team.course_id,
        name=team.name,
        group_id=team.group_id,
        group=group.name if group else None,
        members=[
            MemberRead(id=m.id, username=m.username, display_name=m.display_name)
            for m in teams.members(db, team=team)
        ],
        max_members=max_members,
    )


@router.get("", response_model=list[TeamRead])
def read_teams(
    course_id: Id, db: SessionDep, settings: SettingsDep, user: CurrentUser
) -> list[TeamRead]:
    """The course's teams by name (a student: only their own)."""
    course = access.require_course_member(db, user=user, course_id=course_id)
    ids = access.visible_team_ids(db, user=user)
    size = settings.max_team_size
    return [
        team_read(db, team=t, max_members=size)
        for t in teams.list_teams(db, course=course, ids=ids)
    ]


@router.get("/{team_id}", response_model=TeamRead)
def read_team(
    course_id: Id, team_id: Id, db: SessionDep, settings: SettingsDep, user: CurrentUser
) -> TeamRead:
    """One team the caller may see."""
    course = access.require_course_member(db, user=user, course_id=course_id)
    access.require_team(db, user=user, team_id=team_id)
    team = teams.get(db, course=course, team_id=team_id)
    return team_read(db, team=team, max_members=settings.max_team_size)


@router.post(
    "", response_model=TeamRead, status_code=status.HTTP_201_CREATED, responses=errors(409)
)
def create_team(
    course_id: Id, body: TeamCreate, db: SessionDep, settings: SettingsDep, user: CurrentUser
) -> TeamRead:
    """Add a team with its members' usernames (the course's instructors)."""
    course = access.require_course(db, user=user, course_id=course_id, manage=True)
    group = (
        service.get_group(db, course=course, group_id=body.group_id, field="group_id")
        if body.group_id is not None
        else None
    )
    team = teams.create(
        db,
        course=course,
        name=body.name,
        group=group,
        usernames=body.members,
        max_size=settings.max_team_size,
    )
    db.commit()
    return team_read(db, team=team, max_members=settings.max_team_size)


@router.patch("/{team_id}", response_model=TeamRead, responses=errors(409))
def update_team(
    course_id: Id,
    team_id: Id,
    body: TeamUpdate,
    db: SessionDep,
    settings: SettingsDep,
    user: CurrentUser,
) -> TeamRead:
    """Rename a team or move it to another group (``"group_id": null``: no group)."""
    course = access.require_course(db, user=user, course_id=course_id, manage=True)
    team = teams.get(db, course=course, team_id=team_id)
    set_group = "group_id" in body.model_fields_set
    group = (
        service.get_group(db, course=course, group_id=body.group_id, field="group_id")
        if body.group_id is not None
        else None
    )
    teams.update(db, course=course, team=team, name=body.name, group=group, set_group=set_group)
    db.commit()
    return team_read(db, team=team, max_members=settings.max_team_size)


@router.delete(
    "/{team_id}",
    status_code=status.HTTP_204_NO_CONTENT,
    response_class=Response,
    responses={204: {"description": "Deleted."}, **errors(409)},
)
def delete_team(course_id: Id, team_id: Id, db: SessionDep, user: CurrentUser) -> Response:
    """Delete a team without runs (409 otherwise); its students stay on the class list."""
    course = access.require_course(db, user=user, course_id=course_id, manage=True)
    teams.delete_team(db, team=teams.get(db, course=course, team_id=team_id))
    db.commit()
    return Response(status_code=status.HTTP_204_NO_CONTENT)


@router.post("/{team_id}/members", response_model=TeamRead, responses=errors(409))
def add_member(
    course_id: Id,
    team_id: Id,
    body: MemberAdd,
    db: SessionDep,
    settings: SettingsDep,
    user: CurrentUser,
) -> TeamRead:
    """Add a student to the team; 409 if they are in another team of the course or it is full."""
    course = access.require_course(db, user=user, course_id=course_id, manage=True)
    team = teams.get(db, course=course, team_id=team_id)
    teams.add_member(
        db, course=course, team=team, username=body.username, max_size=settings.max_team_size
    )
    db.commit()
    return team_read(db, team=team, max_members=settings.max_team_size)


@router.delete("/{team_id}/members/{user_id}", response_model=TeamRead)
def remove_member(
    course_id: Id,
    team_id: Id,
    user_id: Id,
    db: SessionDep,
    settings: SettingsDep,
    user: CurrentUser,
) -> TeamRead:
    """Take a student out of the team (they stay on the class list)."""
    course = access.require_course(db, user=user, course_id=course_id, manage=True)
    team = teams.get(db, course=course, team_id=team_id)
    teams.remove_member(db, team=team, user_id=user_id)
    db.commit()
    return team_read(db, team=team, max_members=settings.max_team_size)
