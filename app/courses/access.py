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
from app.courses.models import Course, CourseStaff, CourseStudent, StaffRole, Team, TeamMember
from app.users.models import Role, User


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


def student_course_ids(db: Session, *, user: User) -> set[int]:
    """The courses ``user`` is a student of: on the class list or in one of its teams."""
    listed = select(CourseStudent.course_id).where(CourseStudent.user_id == user.id)
    teamed = (
        select(Team.course_id)
        .join(TeamMember, TeamMember.team_id == Team.id)
        .where(TeamMember.user_id == user.id)
    )
    return set(db.scalars(listed)) | set(db.scalars(teamed))


def visible_course_ids(db: Session, *, user: User) -> set[int] | None:
    """The courses ``user`` may see (staff of or student in); None means every course."""
    staffed = staffed_course_ids(db, user=user)
    if staffed is None:
        return None
    return staffed | student_course_ids(db, user=user)


def require_course_member(db: Session, *, user: User, course_id: int) -> Course:
    """The course if ``user`` is on its staff or one of its students; 404 otherwise."""
    course = db.get(Course, course_id)
    visible = visible_course_ids(db, user=user) if course is not None else set()
    if course is None or (visible is not None and course_id not in visible):
        raise NotFound(f"no course {course_id}")
    return course


def visible_team_ids(db: Session, *, user: User) -> set[int] | None:
    """The teams ``user`` may see: their own and every team of the courses they are staff of.

    None means every team (lab staff). Run, model and grade listings filter by this.
    """
    staffed = staffed_course_ids(db, user=user)
    if staffed is None:
        return None
    own = set(db.scalars(select(TeamMember.team_id).where(TeamMember.user_id == user.id)))
    if not staffed:
        return own
    taught = db.scalars(select(Team.id).where(Team.course_id.in_(staffed)))
    return own | set(taught)


def require_student(db: Session, *, user: User, student_id: int, manage: bool = False) -> User:
    """The student ``student_id`` if ``user`` is staff of a course the student is in.

    Lab staff may act on any student or assistant; only admins on instructors and admins.
    ``manage`` (resetting a password) needs an instructor: an assistant gets 403. A user the
    caller teaches nothing to is a 404 (their existence is not disclosed).
    """
    target = db.get(User, student_id)
    if target is None or target.id == user.id:
        raise NotFound(f"no student {student_id}")
    if user.is_staff:
        if target.is_staff and user.role != Role.ADMIN:
            raise Forbidden("only an admin may do this to an instructor's account")
        return target
    roles = _roles_over(db, user=user, student=target)
    if not roles:
        raise NotFound(f"no student {student_id}")
    if manage and StaffRole.INSTRUCTOR not in roles:
        raise Forbidden("only the course's instructors may reset a student's password")
    return target


def _roles_over(db: Session, *, user: User, student: User) -> set[StaffRole]:
    """``user``'s staff roles in the courses ``student`` is a student of."""
    courses = student_course_ids(db, user=student)
    if not courses or student.role != Role.STUDENT:
        return set()
    query = select(CourseStaff.role).where(
        CourseStaff.user_id == user.id, CourseStaff.course_id.in_(courses)
    )
    return {StaffRole(role) for role in db.scalars(query)}
