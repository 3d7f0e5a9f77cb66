"""Two courses with their staff, on top of :func:`tests.support.factories.make_lab`."""

from __future__ import annotations

from dataclasses import dataclass

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.courses import service as courses
from app.courses.models import Course, CourseStaff, StaffRole, Team
from app.users import service as users
from app.users.models import Role


@dataclass(frozen=True)
class People:
    """Course T (make_lab's: teams A = alice+bob, B = carol+dave; assistant tina) and course U
    (team C = erin+frank; instructor ivan, a user with the assistant role; assistant uma)."""

    course_t: int
    course_u: int
    team_a: int
    team_b: int
    team_c: int


def _staff(db: Session, course: Course, username: str, role: StaffRole) -> None:
    user = users.create(db, username=username, password="pw-" + username, role=Role.ASSISTANT)
    db.add(CourseStaff(course_id=course.id, user_id=user.id, role=role))


def make_people(db: Session) -> People:
    """Add course U, its people and the staff of both courses; returns the ids."""
    course_t = db.scalars(select(Course).where(Course.code == "T")).one()
    course_u = courses.create_course(db, code="U", title="Another course")
    group = courses.create_group(db, course=course_u, name="A")
    pair = [users.create(db, username=n, password="pw-" + n) for n in ("erin", "frank")]
    team_c = courses.create_team(db, course=course_u, name="C", members=pair, group=group)
    _staff(db, course_t, "tina", StaffRole.ASSISTANT)
    _staff(db, course_u, "uma", StaffRole.ASSISTANT)
    _staff(db, course_u, "ivan", StaffRole.INSTRUCTOR)
    teams = {t.name: t.id for t in db.scalars(select(Team).where(Team.course_id == course_t.id))}
    db.commit()
    return People(course_t.id, course_u.id, teams["A"], teams["B"], team_c.id)
