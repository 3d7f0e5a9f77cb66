"""Courses, their lab groups and class lists: who belongs where."""

from __future__ import annotations

from dataclasses import dataclass

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.core.errors import Conflict, InvalidInput, NotFound
from app.courses.models import Course, CourseGroup, CourseStudent, Team, TeamMember
from app.users.models import User


def named(kind: str, name: str) -> str:
    """A group or team as a sentence names it: "team A", but "Team 1" (never "team Team 1")."""
    return name if name.lower().startswith(f"{kind} ") else f"{kind} {name}"


def team_ids_for(db: Session, *, user: User) -> list[int]:
    """Ids of the teams ``user`` belongs to."""
    query = select(TeamMember.team_id).where(TeamMember.user_id == user.id)
    return list(db.scalars(query))


def create_course(db: Session, *, code: str, title: str) -> Course:
    """Add a course; ``Conflict`` (field ``code``) when the code is taken."""
    if db.scalar(select(Course.id).where(Course.code == code)) is not None:
        raise Conflict(f"there is already a course {code!r}", field="code")
    course = Course(code=code, title=title)
    db.add(course)
    db.flush()
    return course


def list_courses(db: Session, *, ids: set[int] | None) -> list[Course]:
    """The courses with these ids (None: every course), by code."""
    query = select(Course).order_by(Course.code)
    if ids is not None:
        query = query.where(Course.id.in_(ids))
    return list(db.scalars(query))


def list_groups(db: Session, *, course: Course) -> list[CourseGroup]:
    """The course's lab groups, by name."""
    query = select(CourseGroup).where(CourseGroup.course_id == course.id)
    return list(db.scalars(query.order_by(CourseGroup.name)))


def get_group(
    db: Session, *, course: Course, group_id: int, field: str | None = None
) -> CourseGroup:
    """One of the course's groups: ``NotFound`` if it has no such group, or ``InvalidInput``
    naming ``field`` when the id came in a request body."""
    group = db.get(CourseGroup, group_id)
    if group is None or group.course_id != course.id:
        message = f"course {course.code} has no group {group_id}"
        raise InvalidInput(message, field=field) if field else NotFound(message)
    return group


def _check_group_name(db: Session, *, course: Course, name: str, group_id: int | None) -> None:
    query = select(CourseGroup.id).where(
        CourseGroup.course_id == course.id, CourseGroup.name == name
    )
    found = db.scalar(query)
    if found is not None and found != group_id:
        raise Conflict(f"course {course.code} already has a group {name!r}", field="name")


def create_group(db: Session, *, course: Course, name: str) -> CourseGroup:
    """Add a lab group to a course; ``Conflict`` when the name is taken."""
    _check_group_name(db, course=course, name=name, group_id=None)
    group = CourseGroup(course_id=course.id, name=name)
    db.add(group)
    db.flush()
    return group


def rename_group(db: Session, *, group: CourseGroup, course: Course, name: str) -> CourseGroup:
    """Rename a group; ``Conflict`` when another group has the name."""
    _check_group_name(db, course=course, name=name, group_id=group.id)
    group.name = name
    db.flush()
    return group


def delete_group(db: Session, *, group: CourseGroup) -> None:
    """Remove an empty group; ``Conflict`` while teams are in it (move or delete them first).

    Students listed in it stay on the class list, in no group.
    """
    teams = db.scalar(select(func.count()).select_from(Team).where(Team.group_id == group.id))
    if teams:
        raise Conflict(
            f"{named('group', group.name)} has {teams} team(s): move or delete them first"
        )
    db.delete(group)
    db.flush()


def enroll(db: Session, *, course_id: int, user: User, group_id: int | None) -> CourseStudent:
    """Put ``user`` on the course's class list in ``group_id`` (or move them to it)."""
    row = db.get(CourseStudent, (course_id, user.id))
    if row is None:
        row = CourseStudent(course_id=course_id, user_id=user.id, group_id=group_id)
        db.add(row)
    elif group_id is not None:
        row.group_id = group_id
    db.flush()
    return row


def create_team(
    db: Session, *, course: Course, name: str, members: list[User], group: CourseGroup | None
) -> Team:
    """Add a team with its members (who are put on the class list, in the team's group)."""
    team = Team(course_id=course.id, name=name, group_id=group.id if group else None)
    db.add(team)
    db.flush()
    for member in members:
        enroll(db, course_id=course.id, user=member, group_id=team.group_id)
    db.add_all(TeamMember(team_id=team.id, user_id=m.id) for m in members)
    db.flush()
    return team


@dataclass(frozen=True)
class Student:
    """A student on a class list, with their group and team (if any)."""

    user: User
    group: CourseGroup | None
    team: Team | None


def get_student(db: Session, *, course: Course, user: User) -> Student:
    """``user`` as a student of the course's class list, with their group and team; they must
    be on it."""
    row = db.get(CourseStudent, (course.id, user.id))
    group = db.get(CourseGroup, row.group_id) if row and row.group_id else None
    query = (
        select(Team)
        .join(TeamMember, TeamMember.team_id == Team.id)
        .where(Team.course_id == course.id, TeamMember.user_id == user.id)
    )
    return Student(user, group, db.scalars(query).first())


def list_students(db: Session, *, course: Course) -> list[Student]:
    """The course's class list by username, each with their group and team."""
    groups = {g.id: g for g in list_groups(db, course=course)}
    teams = {t.id: t for t in db.scalars(select(Team).where(Team.course_id == course.id))}
    pairs = select(TeamMember.user_id, TeamMember.team_id).where(TeamMember.team_id.in_(teams))
    team_of = {user_id: team_id for user_id, team_id in db.execute(pairs)}
    query = (
        select(User, CourseStudent.group_id)
        .join(CourseStudent, CourseStudent.user_id == User.id)
        .where(CourseStudent.course_id == course.id)
        .order_by(User.username)
    )
    found = []
    for user, group_id in db.execute(query):
        team = teams.get(team_of[user.id]) if user.id in team_of else None
        found.append(Student(user, groups.get(group_id) if group_id else None, team))
    return found
