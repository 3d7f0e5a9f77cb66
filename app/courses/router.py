"""Course routes (authenticated): courses, lab groups, staff, the class list, and moving a
student between teams.

Who may do what is decided in :mod:`app.courses.access`: lab staff create courses and see them
all; a course's instructors manage it, its assistants read it; students see the courses they
are in. A course the caller has no part in is a 404.
"""

from __future__ import annotations

from fastapi import APIRouter, Response, status
from sqlalchemy.orm import Session

from app.core.deps import CurrentUser, SessionDep, SettingsDep, StaffUser
from app.core.inputs import Id
from app.core.openapi_errors import errors
from app.courses import access, service, staff, teams
from app.courses.models import Course, CourseGroup
from app.courses.schemas import (
    CourseCreate,
    CourseRead,
    GroupRead,
    GroupWrite,
    StaffRead,
    StaffWrite,
    StudentRead,
    TeamMove,
)
from app.users.models import User

router = APIRouter(prefix="/api/v1/courses", tags=["courses"])


def course_read(db: Session, *, user: User, course: Course) -> CourseRead:
    """The API view of a course, with the caller's role in it."""
    role = access.staff_role(db, user=user, course_id=course.id)
    return CourseRead(
        id=course.id,
        code=course.code,
        title=course.title,
        created_at=course.created_at,
        my_role=role.value if role is not None else "student",
    )


def _group_read(group: CourseGroup) -> GroupRead:
    return GroupRead(id=group.id, course_id=group.course_id, name=group.name)


@router.post(
    "", response_model=CourseRead, status_code=status.HTTP_201_CREATED, responses=errors(409)
)
def create_course(body: CourseCreate, db: SessionDep, user: StaffUser) -> CourseRead:
    """Add a course (lab instructors and admins); 409 when the code is taken."""
    course = service.create_course(db, code=body.code, title=body.title)
    db.commit()
    return course_read(db, user=user, course=course)


@router.get("", response_model=list[CourseRead])
def read_courses(db: SessionDep, user: CurrentUser) -> list[CourseRead]:
    """The courses the caller teaches or takes (lab staff: every course), by code."""
    found = service.list_courses(db, ids=access.visible_course_ids(db, user=user))
    return [course_read(db, user=user, course=c) for c in found]


@router.get("/{course_id}", response_model=CourseRead)
def read_course(course_id: Id, db: SessionDep, user: CurrentUser) -> CourseRead:
    """One course the caller teaches or takes."""
    course = access.require_course_member(db, user=user, course_id=course_id)
    return course_read(db, user=user, course=course)


@router.get("/{course_id}/groups", response_model=list[GroupRead])
def read_groups(course_id: Id, db: SessionDep, user: CurrentUser) -> list[GroupRead]:
    """The course's lab groups."""
    course = access.require_course_member(db, user=user, course_id=course_id)
    return [_group_read(g) for g in service.list_groups(db, course=course)]


@router.post(
    "/{course_id}/groups",
    response_model=GroupRead,
    status_code=status.HTTP_201_CREATED,
    responses=errors(409),
)
def create_group(course_id: Id, body: GroupWrite, db: SessionDep, user: CurrentUser) -> GroupRead:
    """Add a lab group (the course's instructors); 409 when the name is taken."""
    course = access.require_course(db, user=user, course_id=course_id, manage=True)
    group = service.create_group(db, course=course, name=body.name)
    db.commit()
    return _group_read(group)


@router.patch("/{course_id}/groups/{group_id}", response_model=GroupRead, responses=errors(409))
def update_group(
    course_id: Id, group_id: Id, body: GroupWrite, db: SessionDep, user: CurrentUser
) -> GroupRead:
    """Rename a lab group (the course's instructors)."""
    course = access.require_course(db, user=user, course_id=course_id, manage=True)
    group = service.get_group(db, course=course, group_id=group_id)
    service.rename_group(db, group=group, course=course, name=body.name)
    db.commit()
    return _group_read(group)


@router.delete(
    "/{course_id}/groups/{group_id}",
    status_code=status.HTTP_204_NO_CONTENT,
    response_class=Response,
    responses={204: {"description": "Deleted."}, **errors(409)},
)
def delete_group(course_id: Id, group_id: Id, db: SessionDep, user: CurrentUser) -> Response:
    """Delete a group that has no teams (409 otherwise); its students stay on the class list."""
    course = access.require_course(db, user=user, course_id=course_id, manage=True)
    service.delete_group(db, group=service.get_group(db, course=course, group_id=group_id))
    db.commit()
    return Response(status_code=status.HTTP_204_NO_CONTENT)


def _student_read(s: service.Student) -> StudentRead:
    return StudentRead(
        id=s.user.id,
        username=s.user.username,
        display_name=s.user.display_name,
        email=s.user.email,
        group_id=s.group.id if s.group else None,
        group=s.group.name if s.group else None,
        team_id=s.team.id if s.team else None,
        team=s.team.name if s.team else None,
    )


@router.get("/{course_id}/students", response_model=list[StudentRead])
def read_students(course_id: Id, db: SessionDep, user: CurrentUser) -> list[StudentRead]:
    """The class list with each student's group and team (the course's staff)."""
    course = access.require_course(db, user=user, course_id=course_id)
    return [_student_read(s) for s in service.list_students(db, course=course)]


@router.put(
    "/{course_id}/students/{user_id}/team", response_model=StudentRead, responses=errors(409)
)
def move_student(
    course_id: Id,
    user_id: Id,
    body: TeamMove,
    db: SessionDep,
    settings: SettingsDep,
    user: CurrentUser,
) -> StudentRead:
    """Move a student into another team in one step (``"team_id": null``: out of any team; the
    course's instructors); 409 when that team is full, and nothing changes."""
    course = access.require_course(db, user=user, course_id=course_id, manage=True)
    team = (
        teams.get(db, course=course, team_id=body.team_id, field="team_id")
        if body.team_id is not None
        else None
    )
    student = teams.move_student(
        db, course=course, user_id=user_id, team=team, max_size=settings.max_team_size
    )
    db.commit()
    return _student_read(service.get_student(db, course=course, user=student))


def _staff_reads(db: Session, course: Course) -> list[StaffRead]:
    return [
        StaffRead(user_id=u.id, username=u.username, display_name=u.display_name, role=role)
        for u, role in staff.list_staff(db, course=course)
    ]


@router.get("/{course_id}/staff", response_model=list[StaffRead])
def read_staff(course_id: Id, db: SessionDep, user: CurrentUser) -> list[StaffRead]:
    """The course's instructors and assistants."""
    return _staff_reads(db, access.require_course_member(db, user=user, course_id=course_id))


@router.put("/{course_id}/staff", response_model=list[StaffRead], responses=errors(409))
def set_staff(
    course_id: Id, body: StaffWrite, db: SessionDep, user: CurrentUser
) -> list[StaffRead]:
    """Make a user an instructor or assistant of the course, or change their role (lab staff
    and the course's instructors); returns the staff."""
    course = access.require_course(db, user=user, course_id=course_id, manage=True)
    staff.set_staff(db, course=course, username=body.username, role=body.role)
    db.commit()
    return _staff_reads(db, course)


@router.delete("/{course_id}/staff/{user_id}", response_model=list[StaffRead])
def remove_staff(course_id: Id, user_id: Id, db: SessionDep, user: CurrentUser) -> list[StaffRead]:
    """Take a user off the course's staff (lab staff and the course's instructors)."""
    course = access.require_course(db, user=user, course_id=course_id, manage=True)
    staff.remove_staff(db, course=course, user_id=user_id)
    db.commit()
    return _staff_reads(db, course)
