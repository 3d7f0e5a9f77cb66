"""Teams of a course and their members: one team per student and course, at most N each."""

from __future__ import annotations

from sqlalchemy import delete, func, select
from sqlalchemy.orm import Session

from app.core.errors import Conflict, InvalidInput, NotFound
from app.courses import service
from app.courses.models import Course, CourseGroup, CourseStudent, Team, TeamMember
from app.labs.models import TeamModel
from app.runs.models import Run
from app.users.models import Role, User


def get(db: Session, *, course: Course, team_id: int, field: str | None = None) -> Team:
    """One of the course's teams: ``NotFound`` otherwise, or ``InvalidInput`` naming ``field``
    when the id came in a request body."""
    team = db.get(Team, team_id)
    if team is None or team.course_id != course.id:
        message = f"course {course.code} has no team {team_id}"
        raise InvalidInput(message, field=field) if field else NotFound(message)
    return team


def list_teams(db: Session, *, course: Course, ids: set[int] | None = None) -> list[Team]:
    """The course's teams by name (only ``ids`` when given)."""
    query = select(Team).where(Team.course_id == course.id).order_by(Team.name)
    if ids is not None:
        query = query.where(Team.id.in_(ids))
    return list(db.scalars(query))


def members(db: Session, *, team: Team) -> list[User]:
    """The team's members by username."""
    query = select(User).join(TeamMember, TeamMember.user_id == User.id)
    return list(db.scalars(query.where(TeamMember.team_id == team.id).order_by(User.username)))


def team_of(db: Session, *, course_id: int, user_id: int) -> Team | None:
    """The team ``user_id`` is in within the course, or None."""
    query = (
        select(Team)
        .join(TeamMember, TeamMember.team_id == Team.id)
        .where(Team.course_id == course_id, TeamMember.user_id == user_id)
    )
    return db.scalars(query).first()


def student_by_username(db: Session, *, username: str, field: str) -> User:
    """The student account called ``username``; ``InvalidInput`` naming ``field`` otherwise."""
    user = db.scalars(select(User).where(User.username == username)).first()
    if user is None:
        raise InvalidInput(f"no user {username!r}", field=field)
    if user.role != Role.STUDENT:
        raise InvalidInput(f"{username!r} is an {user.role}, not a student", field=field)
    return user


def _check_free(db: Session, *, course: Course, user: User, team: Team | None, field: str) -> None:
    current = team_of(db, course_id=course.id, user_id=user.id)
    if current is not None and (team is None or current.id != team.id):
        message = (
            f"{user.username} is already in {service.named('team', current.name)} of this course"
        )
        raise Conflict(message, field=field)


def _check_name(db: Session, *, course: Course, name: str, team_id: int | None) -> None:
    found = db.scalar(select(Team.id).where(Team.course_id == course.id, Team.name == name))
    if found is not None and found != team_id:
        raise Conflict(f"course {course.code} already has a team {name!r}", field="name")


def create(
    db: Session,
    *,
    course: Course,
    name: str,
    group: CourseGroup | None,
    usernames: list[str],
    max_size: int,
) -> Team:
    """Add a team; ``Conflict`` for a taken name or a student already in another team of the
    course, ``InvalidInput`` (field ``members``) for unknown users or more than ``max_size``."""
    _check_name(db, course=course, name=name, team_id=None)
    if len(usernames) > max_size:
        raise InvalidInput(f"a team has at most {max_size} members", field="members")
    if len(set(usernames)) != len(usernames):
        raise InvalidInput("a member is named twice", field="members")
    people = []
    for i, username in enumerate(usernames):
        user = student_by_username(db, username=username, field=f"members.{i}")
        _check_free(db, course=course, user=user, team=None, field=f"members.{i}")
        people.append(user)
    return service.create_team(db, course=course, name=name, members=people, group=group)


def update(
    db: Session,
    *,
    course: Course,
    team: Team,
    name: str | None,
    group: CourseGroup | None,
    set_group: bool,
) -> Team:
    """Rename a team and/or move it (and its members on the class list) to another group."""
    if name is not None:
        _check_name(db, course=course, name=name, team_id=team.id)
        team.name = name
    if set_group:
        team.group_id = group.id if group else None
        for member in members(db, team=team):
            row = service.enroll(db, course_id=course.id, user=member, group_id=team.group_id)
            row.group_id = team.group_id
    db.flush()
    return team


def delete_team(db: Session, *, team: Team) -> None:
    """Remove a team without runs or saved models; ``Conflict`` otherwise (its results must
    not be lost).

    Its members stay on the class list.
    """
    runs = db.scalar(select(func.count()).select_from(Run).where(Run.team_id == team.id))
    models = db.scalar(
        select(func.count()).select_from(TeamModel).where(TeamModel.team_id == team.id)
    )
    if runs or models:
        raise Conflict(
            f"{service.named('team', team.name)} has {runs} run(s) and {models} saved model(s), "
            "which must be kept: move its members to other teams instead"
        )
    db.delete(team)
    db.flush()


def add_member(db: Session, *, course: Course, team: Team, username: str, max_size: int) -> User:
    """Add a student to the team (and to the class list, in the team's group)."""
    user = student_by_username(db, username=username, field="username")
    _check_free(db, course=course, user=user, team=team, field="username")
    present = members(db, team=team)
    if any(m.id == user.id for m in present):
        return user
    if len(present) >= max_size:
        called = service.named("team", team.name)
        raise Conflict(f"{called} already has {len(present)} members (at most {max_size})")
    service.enroll(db, course_id=course.id, user=user, group_id=team.group_id)
    db.add(TeamMember(team_id=team.id, user_id=user.id))
    db.flush()
    return user


def remove_member(db: Session, *, team: Team, user_id: int) -> None:
    """Take a student out of the team (they stay on the class list); ``NotFound`` if absent."""
    query = delete(TeamMember).where(TeamMember.team_id == team.id, TeamMember.user_id == user_id)
    if db.execute(query).rowcount == 0:  # type: ignore[attr-defined]
        raise NotFound(f"user {user_id} is not in {service.named('team', team.name)}")
    db.flush()


def move_student(
    db: Session, *, course: Course, user_id: int, team: Team | None, max_size: int
) -> User:
    """Move a student of the course's class list into ``team`` (None: out of any team), in one
    step: out of their current team and into the new one, or neither.

    ``NotFound`` for a user not on the class list; ``Conflict`` (field ``team_id``) when
    ``team`` is full. The student takes the new team's group (if it has one).
    """
    user = db.get(User, user_id)
    if user is None or db.get(CourseStudent, (course.id, user_id)) is None:
        raise NotFound(f"user {user_id} is not on the class list of {course.code}")
    current = team_of(db, course_id=course.id, user_id=user.id)
    if team is not None and current is not None and current.id == team.id:
        return user
    if team is not None:
        count = len(members(db, team=team))
        if count >= max_size:
            called = service.named("team", team.name)
            message = f"{called} already has {count} members (at most {max_size})"
            raise Conflict(message, field="team_id")
    if current is not None:
        remove_member(db, team=current, user_id=user.id)
    if team is not None:
        service.enroll(db, course_id=course.id, user=user, group_id=team.group_id)
        db.add(TeamMember(team_id=team.id, user_id=user.id))
        db.flush()
    return user
