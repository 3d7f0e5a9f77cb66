"""Who may see and manage what in a course.

The lab's instructors and admins (``User.is_staff``) run the whole lab and see every course.
A course's own staff (``CourseStaff``: instructors and assistants) see that course only; an
assistant may grade but not change the course's people. A student sees their own teams.
Every router that touches course data asks these functions, never the roles directly.
"""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.errors import Forbidden, NotFound
from app.courses.models import Course, CourseStaff, StaffRole, Team, TeamMember
from app.users.models import User


def staff_role(db: Session, *, user: User, course_id: int) -> StaffRole | None:
    """``user``'s role on the course's staff, or None; lab staff count as instructors."""
    if user.is_staff:
        return StaffRole.INSTRUCTOR
    role = db.scalar(
        select(CourseStaff.role).where(
            CourseStaff.course_id == course_id, CourseStaff.user_id == user.id
        )
    )
    return StaffRole(role) if role is not None else None


def staffed_course_ids(db: Session, *, user: User) -> set[int] | None:
    """The courses ``user`` is staff of; None means every course (lab staff)."""
    if user.is_staff:
        return None
    return set(db.scalars(select(CourseStaff.course_id).where(CourseStaff.user_id == user.id)))


def require_course(db: Session, *, user: User, course_id: int, manage: bool = False) -> Course:
    """The course if ``user`` is on its staff (an instructor when ``manage``).

    A course the caller has no part in is a 404 (its existence is not disclosed); an assistant
    asking to manage it is a 403.
    """
    course = db.get(Course, course_id)
    role = staff_role(db, user=user, course_id=course_id) if course is not None else None
    if course is None or role is None:
        raise NotFound(f"no course {course_id}")
    if manage and role is not StaffRole.INSTRUCTOR:
        raise Forbidden("only the course's instructors may change it")
    return course


def is_member(db: Session, *, user: User, team_id: int) -> bool:
    """Whether ``user`` belongs to the team."""
    row = db.scalar(
        select(TeamMember.user_id).where(
            TeamMember.team_id == team_id, TeamMember.user_id == user.id
        )
    )
    return row is not None


def can_see_team(db: Session, *, user: User, team_id: int) -> bool:
    """Members of the team and the staff of its course."""
    team = db.get(Team, team_id)
    if team is None:
        return False
    if is_member(db, user=user, team_id=team_id):
        return True
    return staff_role(db, user=user, course_id=team.course_id) is not None


def require_team(db: Session, *, user: User, team_id: int) -> Team:
    """The team if ``user`` may see it; 404 otherwise (another team's existence is private)."""
    team = db.get(Team, team_id)
    if team is None or not can_see_team(db, user=user, team_id=team_id):
        raise NotFound(f"no team {team_id}")
    return team
