"""Review routes for a course's staff: grades, return, reopen, gradebook, runs zip, analytics."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated

from fastapi import APIRouter, Depends, Query
from fastapi.responses import PlainTextResponse, StreamingResponse

from app.core.deps import CurrentUser, FactoryDep, SessionDep
from app.core.inputs import Id
from app.core.openapi_errors import errors
from app.courses import access
from app.lti import grades as lti_grades
from app.worksheets import analytics, exports, grading, views
from app.worksheets.schemas import Analytics, GradesSave, Reopen, WorksheetRead
from app.worksheets.selection import Selection

router = APIRouter(prefix="/api/v1", tags=["worksheets"])
Lab = Annotated[int | None, Query(ge=1, le=3)]


def _selection(
    course_id: Id,
    lab: Lab = None,
    group_id: Id | None = None,
    due_from: datetime | None = None,
    due_to: datetime | None = None,
    session_id: Id | None = None,
) -> Selection:
    """The worksheets a review export covers, from the path and the query."""
    return Selection(course_id, lab, group_id, due_from, due_to, session_id)


SelectionDep = Annotated[Selection, Depends(_selection)]


@router.put(
    "/worksheets/{worksheet_id}/grades", response_model=WorksheetRead, responses=errors(409)
)
def update_grades(
    worksheet_id: Id, body: GradesSave, db: SessionDep, user: CurrentUser
) -> WorksheetRead:
    """Points, comment and "matched" per question (the course's instructors and assistants)."""
    ws = grading.grade(db, user=user, worksheet_id=worksheet_id, body=body)
    db.commit()
    return views.to_read(db, ws=ws, user=user)


@router.post(
    "/worksheets/{worksheet_id}/return", response_model=WorksheetRead, responses=errors(409)
)
def return_worksheet(worksheet_id: Id, db: SessionDep, user: CurrentUser) -> WorksheetRead:
    """Return the graded worksheet to its team, who then see the grades and comments (and, in
    a course launched from an LMS, its members' LMS gradebook: see /api/v1/lti)."""
    ws = grading.return_to_team(db, user=user, worksheet_id=worksheet_id)
    lti_grades.queue(db, worksheet=ws)  # to the LMS, for its members who came from it
    db.commit()
    return views.to_read(db, ws=ws, user=user)


@router.post(
    "/worksheets/{worksheet_id}/reopen", response_model=WorksheetRead, responses=errors(409)
)
def reopen_worksheet(
    worksheet_id: Id, db: SessionDep, user: CurrentUser, body: Reopen | None = None
) -> WorksheetRead:
    """Unlock the worksheet for its team, with a new ``due_at`` once the old one has passed."""
    due_at = body.due_at if body else None
    ws = grading.reopen(db, user=user, worksheet_id=worksheet_id, due_at=due_at)
    db.commit()
    return views.to_read(db, ws=ws, user=user)


@router.get(
    "/courses/{course_id}/gradebook.csv",
    response_class=PlainTextResponse,
    responses={200: {"content": {"text/csv": {}}, "description": "one row per team and lab"}},
)
def read_gradebook(
    course_id: Id, sel: SelectionDep, db: SessionDep, user: CurrentUser
) -> PlainTextResponse:
    """The gradebook: team, group, members, state, deadline, points per question, total."""
    access.require_course(db, user=user, course_id=course_id)
    name = f"gradebook-course{course_id}{f'-lab{sel.lab}' if sel.lab else ''}.csv"
    return PlainTextResponse(
        exports.gradebook(db, sel=sel),
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="{name}"'},
    )


@router.get(
    "/courses/{course_id}/worksheet-runs.zip",
    response_class=StreamingResponse,
    responses={200: {"content": {"application/zip": {}}, "description": "manifest + CSVs"}},
)
def read_runs_zip(
    course_id: Id, sel: SelectionDep, db: SessionDep, factory: FactoryDep, user: CurrentUser
) -> StreamingResponse:
    """Every run cited by the selected worksheets: a CSV per run and ``manifest.csv``."""
    access.require_course(db, user=user, course_id=course_id)
    entries = exports.cited_runs(db, sel=sel)
    name = f"runs-course{course_id}{f'-lab{sel.lab}' if sel.lab else ''}.zip"
    return StreamingResponse(
        exports.stream_zip(factory, entries),
        media_type="application/zip",
        headers={"Content-Disposition": f'attachment; filename="{name}"'},
    )


@router.get("/courses/{course_id}/worksheet-analytics", response_model=Analytics)
def read_analytics(
    course_id: Id,
    lab: Annotated[int, Query(ge=1, le=3)],
    db: SessionDep,
    user: CurrentUser,
    group_id: Id | None = None,
    due_from: datetime | None = None,
    due_to: datetime | None = None,
    session_id: Id | None = None,
) -> Analytics:
    """Per group: the share of teams that finished in time, the share of submitted worksheets
    with the expected observations, and time on task (the paper's Section IV)."""
    access.require_course(db, user=user, course_id=course_id)
    sel = _selection(course_id, lab, group_id, due_from, due_to, session_id)
    return analytics.report(db, sel=sel, lab=lab)
