"""Which nxtlab course an LMS course is: its first launch makes one; an instructor of both may
link the LMS course to an existing nxtlab course instead."""

from __future__ import annotations

from fastapi import APIRouter
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.deps import CurrentUser, SessionDep
from app.core.errors import NotFound
from app.core.inputs import Id
from app.core.openapi_errors import errors
from app.courses import access
from app.lti.models import LtiContext, LtiPlatform
from app.lti.schemas import ContextMove, ContextRead

router = APIRouter(prefix="/api/v1/lti", tags=["lti"])


def _contexts(db: Session, *, course_id: int) -> list[ContextRead]:
    query = (
        select(LtiContext, LtiPlatform.name)
        .join(LtiPlatform, LtiPlatform.id == LtiContext.platform_id)
        .where(LtiContext.course_id == course_id)
        .order_by(LtiContext.id)
    )
    return [
        ContextRead(
            id=context.id,
            platform=name,
            context_id=context.context_id,
            title=context.title,
            course_id=context.course_id,
            memberships=context.memberships_url is not None,
            grades=context.lineitems_url is not None,
        )
        for context, name in db.execute(query)
    ]


@router.get("/courses/{course_id}/contexts", response_model=list[ContextRead])
def read_contexts(course_id: Id, db: SessionDep, user: CurrentUser) -> list[ContextRead]:
    """The LMS courses that launch into this course (the course's staff)."""
    access.require_course(db, user=user, course_id=course_id)
    return _contexts(db, course_id=course_id)


@router.put(
    "/courses/{course_id}/contexts/{context_id}",
    response_model=list[ContextRead],
    responses=errors(403),
)
def move_context(
    course_id: Id, context_id: Id, body: ContextMove, db: SessionDep, user: CurrentUser
) -> list[ContextRead]:
    """Link the LMS course ``context_id`` (now launching into ``course_id``) to the course
    ``body.course_id`` instead (an instructor of both): its next launches, class-list syncs
    and grades go there. What the first launches made in ``course_id`` stays. The contexts of
    the target course are the reply."""
    access.require_course(db, user=user, course_id=course_id, manage=True)
    access.require_course(db, user=user, course_id=body.course_id, manage=True)
    context = db.get(LtiContext, context_id)
    if context is None or context.course_id != course_id:
        raise NotFound(f"course {course_id} has no LMS course {context_id}")
    context.course_id = body.course_id
    db.commit()
    return _contexts(db, course_id=body.course_id)
