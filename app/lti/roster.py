"""Names and roles (NRPS 2.0): a course's class list synchronised from its LMS context, by the
same rules and with the same report as the CSV import (:mod:`app.courses.class_import`).

The LMS's active learners become the rows of a class list (matched to nxtlab users by issuer
and subject, new ones made with an unusable password: they sign in through the LMS); its
instructors and assistants join the course's staff. A sync the import's rules refuse (e.g. an
LMS learner whose nxtlab account is a teacher's) changes nothing, like a refused import: the
route rolls the transaction back.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from app.core.errors import Conflict, DomainError
from app.courses import class_import, class_import_apply
from app.courses.class_list import ClassListRow, RowError
from app.courses.models import Course
from app.lti import claims, services
from app.lti.claims import CourseRole
from app.lti.models import LtiContext, LtiPlatform, LtiUser
from app.lti.provision import enrol, lms_user
from app.lti.refusal import LaunchRefused
from app.users.models import User

log = logging.getLogger(__name__)
MAX_PAGES = 100
"""Pages of members followed (``Link: rel="next"``) before the sync stops: a loop guard."""


@dataclass
class RosterSync:
    """What a sync did: the class list's plan (as an import's), the staff it set, the members
    it left out (inactive, or with no course role), or the rows it refused."""

    plan: class_import.ImportPlan | None
    created: set[str] = field(default_factory=set)
    staff: list[tuple[str, CourseRole]] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    errors: list[RowError] = field(default_factory=list)


def context_of(db: Session, *, course: Course) -> tuple[LtiContext, LtiPlatform]:
    """The LMS context the course is linked to and its platform; ``Conflict`` when the course
    was never launched from an LMS that offers names and roles."""
    query = select(LtiContext).where(
        LtiContext.course_id == course.id, LtiContext.memberships_url.is_not(None)
    )
    link = db.scalars(query.order_by(LtiContext.id)).first()
    platform = db.get(LtiPlatform, link.platform_id) if link is not None else None
    if link is None or platform is None:
        raise Conflict(
            f"{course.code} has no LMS class list: launch it from an LMS course that offers "
            "names and roles (NRPS) first"
        )
    return link, platform


def fetch_members(db: Session, *, platform: LtiPlatform, url: str) -> list[dict[str, Any]]:
    """Every member of the context, following the service's pages."""
    token = services.access_token(db, platform=platform, scopes=[claims.NRPS_SCOPE])
    members: list[dict[str, Any]] = []
    next_url: str | None = url
    for _ in range(MAX_PAGES):
        if next_url is None:
            break
        body, headers = services.get_json(
            next_url, platform=platform, token=token, accept=claims.NRPS_MEDIA_TYPE
        )
        page = body.get("members")
        if not isinstance(page, list):
            raise services.PlatformUnreachable(f"{platform.name}'s class list has no members")
        members += [m for m in page if isinstance(m, dict)]
        next_url = _next_link(headers.get_list("link"))
    return members


def _next_link(values: list[str]) -> str | None:
    for value in ",".join(values).split(","):
        target, _, params = value.partition(";")
        if 'rel="next"' in params.replace(" ", ""):
            return target.strip().strip("<>")
    return None


def sync(db: Session, *, course: Course) -> RosterSync:
    """Synchronise the course's class list and staff from its LMS (flushed, not committed;
    with ``errors`` the caller rolls back)."""
    link, platform = context_of(db, course=course)
    assert link.memberships_url is not None
    members = fetch_members(db, platform=platform, url=link.memberships_url)
    result = RosterSync(plan=None)
    rows: list[ClassListRow] = []
    for line, member in enumerate(members, start=1):
        subject = member.get("user_id")
        role = claims.course_role([str(r) for r in member.get("roles") or []])
        label = str(member.get("name") or subject)
        if member.get("status", "Active") != "Active" or not isinstance(subject, str) or not role:
            result.skipped.append(label)
            continue
        known = _linked(db, issuer=platform.issuer, subject=subject)
        user = known or lms_user(
            db, issuer=platform.issuer, subject=subject, values=member, role=role
        )
        if known is None:
            result.created.add(user.username)
        if role is CourseRole.STUDENT:
            rows.append(_row(line, user, member))
            continue
        try:
            enrol(db, user=user, course=course, role=role)
        except LaunchRefused as err:
            result.errors.append(RowError(line, "roles", err.problem, "conflict"))
            continue
        result.staff.append((user.username, role))
    plan = class_import.plan(
        db, course=course, rows=rows, options=class_import.ImportOptions(create_groups=True)
    )
    result.errors = sorted(result.errors + plan.errors, key=lambda e: e.line)
    if not result.errors:
        class_import_apply.apply(db, course=course, plan=plan)
        result.plan = plan
    return result


def sync_after_launch(factory: sessionmaker[Session], course_id: int) -> None:
    """The sync an instructor's launch starts, after its reply: committed if the import's
    rules allow it, else nothing (both logged; the instructor syncs again on demand)."""
    with factory() as db:
        course = db.get(Course, course_id)
        if course is None:
            return
        try:
            result = sync(db, course=course)
        except DomainError as err:
            db.rollback()
            log.warning("LTI roster of %s not synchronised: %s", course.code, err.message)
            return
        if result.errors:
            db.rollback()
            log.warning("LTI roster of %s refused: %s", course.code, result.errors[0].reason)
            return
        db.commit()
        log.info("LTI roster of %s synchronised (%s new)", course.code, len(result.created))


def _linked(db: Session, *, issuer: str, subject: str) -> User | None:
    query = select(User).join(LtiUser, LtiUser.user_id == User.id)
    return db.scalars(query.where(LtiUser.issuer == issuer, LtiUser.subject == subject)).first()


def _row(line: int, user: User, member: dict[str, Any]) -> ClassListRow:
    name = str(member.get("name") or "").strip()[:128] or None
    email = str(member.get("email") or "").strip()[:254] or None
    return ClassListRow(line, user.username, name, email, group=None, team=None)
