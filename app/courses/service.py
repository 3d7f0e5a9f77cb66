"""Courses and teams: who belongs where."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.courses.models import Course, CourseGroup, Team, TeamMember
from app.users.models import User


def team_ids_for(db: Session, *, user: User) -> list[int]:
    """Ids of the teams ``user`` belongs to."""
    query = select(TeamMember.team_id).where(TeamMember.user_id == user.id)
    return list(db.scalars(query))


def create_course(db: Session, *, code: str, title: str) -> Course:
    """Add a course."""
    course = Course(code=code, title=title)
    db.add(course)
    db.flush()
    return course


def create_group(db: Session, *, course: Course, name: str) -> CourseGroup:
    """Add a lab group to a course."""
    group = CourseGroup(course_id=course.id, name=name)
    db.add(group)
    db.flush()
    return group


def create_team(
    db: Session, *, course: Course, name: str, members: list[User], group: CourseGroup | None
) -> Team:
    """Add a team with its members."""
    team = Team(course_id=course.id, name=name, group_id=group.id if group else None)
    db.add(team)
    db.flush()
    db.add_all(TeamMember(team_id=team.id, user_id=m.id) for m in members)
    db.flush()
    return team
