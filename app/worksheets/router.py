"""Worksheet routes (authenticated): templates, opening, reading, saving, submitting, evidence."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query, Response, status
from fastapi.responses import JSONResponse

from app.core.deps import CurrentUser, SessionDep
from app.core.errors import NotFound
from app.core.inputs import Id
from app.core.openapi_errors import ErrorReply, errors
from app.courses import access
from app.runs import storage
from app.runs.models import Run, RunData
from app.worksheets import service, templates, views
from app.worksheets.questions import TemplateContent
from app.worksheets.schemas import (
    AnswersSave,
    Evidence,
    RunSeries,
    SaveConflict,
    SubmitIn,
    TemplateRead,
    WorksheetOpen,
    WorksheetRead,
    WorksheetSummary,
)

router = APIRouter(prefix="/api/v1", tags=["worksheets"])
MAX_PLOT_POINTS = 4000
CONFLICT: dict[int | str, dict[str, Any]] = {
    409: {
        "model": SaveConflict | ErrorReply,
        "description": "Changed by another page (both versions), or the worksheet is locked.",
    }
}
REOPENED: dict[int | str, dict[str, Any]] = {
    200: {
        "model": WorksheetRead,
        "description": "The team's worksheet for this lab, opened before.",
    },
    **errors(404),
}


@router.get("/courses/{course_id}/worksheet-templates", response_model=list[TemplateRead])
def read_templates(course_id: Id, db: SessionDep, user: CurrentUser) -> list[TemplateRead]:
    """The course's three lab forms (course staff); the paper's are created on first use."""
    access.require_course(db, user=user, course_id=course_id)
    rows = templates.seed(db, course_id=course_id, reset=False, user=user)
    db.commit()
    return [templates.to_read(r) for r in rows]


@router.post("/courses/{course_id}/worksheet-templates/seed", response_model=list[TemplateRead])
def seed_templates(
    course_id: Id, db: SessionDep, user: CurrentUser, reset: bool = False
) -> list[TemplateRead]:
    """Create the paper's forms for the course (instructors); ``reset`` restores their text."""
    access.require_course(db, user=user, course_id=course_id, manage=True)
    rows = templates.seed(db, course_id=course_id, reset=reset, user=user)
    db.commit()
    return [templates.to_read(r) for r in rows]


@router.get("/worksheet-templates/{template_id}", response_model=TemplateRead)
def read_template(template_id: Id, db: SessionDep, user: CurrentUser) -> TemplateRead:
    """One form with its expected answers (course staff)."""
    return templates.to_read(templates.get(db, user=user, template_id=template_id))


@router.put("/worksheet-templates/{template_id}", response_model=TemplateRead)
def update_template(
    template_id: Id, body: TemplateContent, db: SessionDep, user: CurrentUser
) -> TemplateRead:
    """Replace a form's content (the course's instructors; assistants get 403). Worksheets
    already opened keep the version they were opened with."""
    row = templates.update(db, user=user, template_id=template_id, content=body)
    db.commit()
    return templates.to_read(row)


@router.post(
    "/worksheets",
    response_model=WorksheetRead,
    status_code=status.HTTP_201_CREATED,
    responses=REOPENED,
)
def open_worksheet(
    body: WorksheetOpen, response: Response, db: SessionDep, user: CurrentUser
) -> WorksheetRead:
    """Open the team's worksheet for a lab (201), or return the one already open (200)."""
    ws, created = service.open_worksheet(db, user=user, body=body)
    db.commit()
    if not created:
        response.status_code = status.HTTP_200_OK
    return views.to_read(db, ws=ws, user=user)


@router.get("/worksheets", response_model=list[WorksheetSummary])
def read_worksheets(
    db: SessionDep,
    user: CurrentUser,
    course_id: Id | None = None,
    lab: Annotated[int | None, Query(ge=1, le=3)] = None,
    group_id: Id | None = None,
) -> list[WorksheetSummary]:
    """The worksheets of the caller's teams and of the courses they are staff of."""
    found = service.list_visible(db, user=user, course_id=course_id, lab=lab, group_id=group_id)
    return [views.to_summary(db, ws=ws, user=user) for ws in found]


@router.get("/worksheets/{worksheet_id}", response_model=WorksheetRead)
def read_worksheet(worksheet_id: Id, db: SessionDep, user: CurrentUser) -> WorksheetRead:
    """A worksheet with its answers (the team's members and its course's staff)."""
    ws = service.require_worksheet(db, user=user, worksheet_id=worksheet_id)
    return views.to_read(db, ws=ws, user=user)


@router.put("/worksheets/{worksheet_id}/answers", response_model=WorksheetRead, responses=CONFLICT)
def update_answers(
    worksheet_id: Id, body: AnswersSave, db: SessionDep, user: CurrentUser
) -> WorksheetRead | JSONResponse:
    """Autosave: store the given answers, merged with the partner's changes since
    ``base_revision``; the same question changed by both is a 409 with both versions."""
    try:
        ws = service.save(db, user=user, worksheet_id=worksheet_id, body=body)
    except service.EditConflict as err:
        db.rollback()
        reply = SaveConflict(detail=err.message, revision=err.revision, conflicts=err.conflicts)
        return JSONResponse(reply.model_dump(mode="json"), status_code=status.HTTP_409_CONFLICT)
    db.commit()
    return views.to_read(db, ws=ws, user=user)


@router.post(
    "/worksheets/{worksheet_id}/submit", response_model=WorksheetRead, responses=errors(409)
)
def submit_worksheet(
    worksheet_id: Id, db: SessionDep, user: CurrentUser, body: SubmitIn | None = None
) -> WorksheetRead:
    """Hand the worksheet in before its deadline; it is locked from then on."""
    revision = body.revision if body else None
    ws = service.submit(db, user=user, worksheet_id=worksheet_id, revision=revision)
    db.commit()
    return views.to_read(db, ws=ws, user=user)


@router.get("/worksheets/{worksheet_id}/evidence", response_model=Evidence)
def read_evidence_choices(worksheet_id: Id, db: SessionDep, user: CurrentUser) -> Evidence:
    """The team's runs (with stored data) and saved models, for the attach pickers."""
    ws = service.require_worksheet(db, user=user, worksheet_id=worksheet_id)
    return views.choices(db, team_id=ws.team_id)


@router.get("/worksheets/{worksheet_id}/runs/{run_id}/data", response_model=RunSeries)
def read_evidence_run(worksheet_id: Id, run_id: Id, db: SessionDep, user: CurrentUser) -> RunSeries:
    """A team run's samples for an evidence plot (at most 4000 points per column)."""
    ws = service.require_worksheet(db, user=user, worksheet_id=worksheet_id)
    run, row = db.get(Run, run_id), db.get(RunData, run_id)
    if run is None or run.team_id != ws.team_id or row is None:
        raise NotFound(f"no stored run {run_id} of this team")
    columns = storage.unpack(row)
    stride = max(1, -(-row.n_samples // MAX_PLOT_POINTS))
    names = list(row.columns)
    data = {name: columns[i, ::stride].tolist() for i, name in enumerate(names)}
    return RunSeries(
        run_id=run_id, columns=names, n_samples=row.n_samples, stride=stride, data=data
    )
