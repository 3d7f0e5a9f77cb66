"""``POST /api/v1/lti/courses/{id}/roster``: the class list synchronised from the LMS now."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import JSONResponse

from app.core.deps import CurrentUser, SessionDep
from app.core.inputs import Id
from app.core.openapi_errors import ErrorReply, errors
from app.courses import access
from app.courses.import_schemas import ImportRejected, ImportRowRead
from app.lti import roster
from app.lti.schemas import RosterSynced, StaffSynced

router = APIRouter(prefix="/api/v1/lti", tags=["lti"])


@router.post(
    "/courses/{course_id}/roster",
    response_model=RosterSynced,
    responses={
        **errors(403, 409),
        422: {"model": ImportRejected, "description": "refused members; nothing was changed"},
        502: {"model": ErrorReply, "description": "the LMS did not answer; nothing changed"},
    },
)
def sync_roster(course_id: Id, db: SessionDep, user: CurrentUser) -> RosterSynced | JSONResponse:
    """Synchronise the course's class list from its LMS (the course's instructors): new
    students, names and e-mails by the CSV import's rules; its instructors and assistants on
    its staff. 409 for a course not launched from an LMS with names and roles; 422 (nothing
    changed) when the import's rules refuse a member; 502 when the LMS does not answer."""
    course = access.require_course(db, user=user, course_id=course_id, manage=True)
    try:
        result = roster.sync(db, course=course)
    except BaseException:
        db.rollback()
        raise
    if result.errors:
        db.rollback()
        detail = [
            {
                "loc": ["body", "line", e.line, *([e.field] if e.field else [])],
                "msg": e.reason,
                "type": e.kind,
                "line": e.line,
                "field": e.field,
            }
            for e in result.errors
        ]
        return JSONResponse({"detail": detail}, status_code=422)
    db.commit()
    assert result.plan is not None
    rows = [
        ImportRowRead(
            line=p.row.line,
            username=p.row.username,
            action="create" if p.row.username in result.created else p.action,
            changes=p.changes,
            group=p.group,
            team=p.team,
        )
        for p in result.plan.rows
    ]
    actions = [r.action for r in rows]
    return RosterSynced(
        created=len(result.created),
        updated=actions.count("update"),
        unchanged=actions.count("unchanged"),
        rows=rows,
        staff=[StaffSynced(username=u, role=r.value) for u, r in result.staff],
        skipped=result.skipped,
    )
