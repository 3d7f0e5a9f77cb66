"""What a verified launch makes in nxtlab: the user (matched by issuer and subject), the course
of the LMS context (made on its first launch) and the user's role in it.

Everything here is flushed, never committed: the launch commits it with the browser session
in one transaction, or nothing of it stays.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.courses import service as courses
from app.courses.access import student_course_ids
from app.courses.models import Course, CourseStaff, StaffRole
from app.lti import claims
from app.lti.claims import CourseRole
from app.lti.launch import Launch
from app.lti.models import LtiContext, LtiUser
from app.lti.refusal import LaunchRefused
from app.users.models import Role, User

UNUSABLE_PASSWORD = "!lti"  # noqa: S105 - not a hash: no password ever matches it
"""The password hash of an account made by a launch: it signs in through its LMS only (lab
staff may give it a password by resetting it)."""
_NOT_IN_USERNAME = re.compile(r"[^A-Za-z0-9._@-]+")
_NOT_IN_CODE = re.compile(r"\s+")


@dataclass(frozen=True)
class Provisioned:
    """The signed-in user, the launch's course and the user's role in it."""

    user: User
    course: Course
    role: CourseRole


def provision(db: Session, launch: Launch) -> Provisioned:
    """The user, course and course role of ``launch`` (made or updated; flushed)."""
    role = claims.course_role(launch.claims[claims.ROLES])
    if role is None:
        raise LaunchRefused(
            "The LMS did not say whether this user teaches or takes the course.",
            "nxtlab needs one of the course roles Instructor, TeachingAssistant or Learner in "
            "the launch; check the user's role in the LMS course.",
            detail=f"roles {launch.claims[claims.ROLES]!r}",
            status=403,
        )
    user = _user(db, launch, role)
    course = _course(db, launch)
    enrol(db, user=user, course=course, role=role)
    return Provisioned(user=user, course=course, role=role)


def _user(db: Session, launch: Launch, role: CourseRole) -> User:
    user = lms_user(
        db, issuer=launch.issuer, subject=launch.subject, values=launch.claims, role=role
    )
    if not user.is_active:
        raise LaunchRefused(
            "This user's nxtlab account is disabled.",
            "Ask the lab staff to enable the account.",
            detail=f"user {user.id} is inactive",
            status=403,
        )
    return user


def lms_user(
    db: Session, *, issuer: str, subject: str, values: dict[str, Any], role: CourseRole
) -> User:
    """The nxtlab user of the LMS's (``issuer``, ``subject``), made on first sight with a free
    username and an unusable password; its name and e-mail follow the LMS's (``values``: the
    ``name``, ``given_name`` and ``email`` of a launch or a roster member). Flushed."""
    link = db.scalars(
        select(LtiUser).where(LtiUser.issuer == issuer, LtiUser.subject == subject)
    ).first()
    name = str(values.get("name") or "").strip()[:128]
    email = str(values.get("email") or "").strip()[:254] or None
    if link is not None:
        user = db.get(User, link.user_id)
        assert user is not None  # the link is deleted with its user
        user.display_name = name or user.display_name
        user.email = email or user.email
        return user
    user = User(
        username=_free_username(db, values),
        display_name=name or str(values.get("given_name") or "") or "LMS user",
        email=email,
        password_hash=UNUSABLE_PASSWORD,
        role=Role.STUDENT if role is CourseRole.STUDENT else Role.ASSISTANT,
    )
    db.add(user)
    db.flush()
    db.add(LtiUser(issuer=issuer, subject=subject, user_id=user.id))
    db.flush()
    return user


def _free_username(db: Session, values: dict[str, Any]) -> str:
    """A username from the LMS's (its e-mail's local part, or its given name), never an
    existing one: an LMS user is never matched to a local account by name."""
    email = str(values.get("email") or "")
    wanted = email.split("@")[0] or str(values.get("given_name") or "") or "lms-user"
    base = _NOT_IN_USERNAME.sub("-", wanted).strip("-._@")[:56] or "lms-user"
    if not base[0].isalnum():
        base = "u" + base
    taken = set(db.scalars(select(User.username).where(User.username.startswith(base))))
    candidate, n = base, 1
    while candidate in taken:
        n += 1
        candidate = f"{base}-{n}"
    return candidate


def _course(db: Session, launch: Launch) -> Course:
    context: dict[str, Any] = launch.claims[claims.CONTEXT]
    link = db.scalars(
        select(LtiContext).where(
            LtiContext.platform_id == launch.platform.id, LtiContext.context_id == context["id"]
        )
    ).first()
    service = launch.claims.get(claims.NRPS)
    memberships_url = service.get("context_memberships_url") if isinstance(service, dict) else None
    memberships_url = memberships_url if isinstance(memberships_url, str) else None
    grades = launch.claims.get(claims.AGS)
    lineitems_url = grades.get("lineitems") if isinstance(grades, dict) else None
    lineitems_url = lineitems_url if isinstance(lineitems_url, str) else None
    if link is not None:
        course = db.get(Course, link.course_id)
        assert course is not None  # the link is deleted with its course
        link.memberships_url = memberships_url or link.memberships_url
        link.lineitems_url = lineitems_url or link.lineitems_url
        return course
    title = str(context.get("title") or context.get("label") or "LMS course").strip()[:200]
    label = str(context.get("label") or context.get("title") or "LMS")
    code = _free_code(db, _NOT_IN_CODE.sub("-", label.strip())[:28] or "LMS")
    course = courses.create_course(db, code=code, title=title or code)
    db.add(
        LtiContext(
            platform_id=launch.platform.id,
            context_id=context["id"],
            course_id=course.id,
            title=title,
            memberships_url=memberships_url,
            lineitems_url=lineitems_url,
        )
    )
    db.flush()
    return course


def _free_code(db: Session, base: str) -> str:
    taken = set(db.scalars(select(Course.code).where(Course.code.startswith(base))))
    candidate, n = base, 1
    while candidate in taken:
        n += 1
        candidate = f"{base}-{n}"
    return candidate


def enrol(db: Session, *, user: User, course: Course, role: CourseRole) -> None:
    """Put ``user`` in ``course`` as ``role``: on its class list, or on its staff (flushed);
    ``LaunchRefused`` for one of its students the LMS now calls a teacher."""
    staff = db.get(CourseStaff, (course.id, user.id))
    if role is CourseRole.STUDENT:
        if staff is None:
            courses.enroll(db, course_id=course.id, user=user, group_id=None)
        return  # course staff who launch as learners (student view) stay staff
    if course.id in student_course_ids(db, user=user):
        raise LaunchRefused(
            f"This user is a student of the nxtlab course {course.code}, and the LMS now says "
            "they teach it.",
            f"An instructor of {course.code} takes them off its class list and teams in nxtlab "
            "first (a student cannot grade their classmates); then launch again.",
            detail=f"user {user.id} is a student of course {course.id}, launched as {role}",
            status=409,
        )
    staff_role = StaffRole.INSTRUCTOR if role is CourseRole.INSTRUCTOR else StaffRole.ASSISTANT
    if staff is None:
        db.add(CourseStaff(course_id=course.id, user_id=user.id, role=staff_role))
    else:
        staff.role = staff_role
    db.flush()
