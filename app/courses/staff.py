"""A course's teaching staff: its instructors and assistants."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.errors import Conflict, InvalidInput, NotFound
from app.courses.access import student_course_ids
from app.courses.models import Course, CourseStaff, StaffRole
from app.users.models import User


def list_staff(db: Session, *, course: Course) -> list[tuple[User, StaffRole]]:
    """The course's staff by username, with their roles."""
    query = (
        select(User, CourseStaff.role)
        .join(CourseStaff, CourseStaff.user_id == User.id)
        .where(CourseStaff.course_id == course.id)
        .order_by(User.username)
    )
    return [(user, StaffRole(role)) for user, role in db.execute(query)]


def set_staff(db: Session, *, course: Course, username: str, role: StaffRole) -> User:
    """Make ``username`` an instructor or assistant of the course (or change their role).

    ``InvalidInput`` (field ``username``) for an unknown user; ``Conflict`` for one of the
    course's own students (a student cannot grade their classmates).
    """
    user = db.scalars(select(User).where(User.username == username)).first()
    if user is None:
        raise InvalidInput(f"no user {username!r}", field="username")
    if course.id in student_course_ids(db, user=user):
        raise Conflict(f"{username} is a student of {course.code}", field="username")
    row = db.get(CourseStaff, (course.id, user.id))
    if row is None:
        db.add(CourseStaff(course_id=course.id, user_id=user.id, role=role))
    else:
        row.role = role
    db.flush()
    return user


def remove_staff(db: Session, *, course: Course, user_id: int) -> None:
    """Take a user off the course's staff; ``NotFound`` if they are not on it."""
    row = db.get(CourseStaff, (course.id, user_id))
    if row is None:
        raise NotFound(f"user {user_id} is not on the staff of {course.code}")
    db.delete(row)
    db.flush()
