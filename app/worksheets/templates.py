"""Worksheet templates: the paper's forms seeded per course on first use, edited by instructors."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from app.core.db import utcnow
from app.core.errors import NotFound
from app.courses import access
from app.users.models import User
from app.worksheets.models import WorksheetTemplate
from app.worksheets.papers import PAPER_LABS
from app.worksheets.questions import TemplateContent
from app.worksheets.schemas import TemplateRead

LABS = tuple(sorted(PAPER_LABS))


def _apply(row: WorksheetTemplate, content: TemplateContent) -> None:
    row.title, row.intro = content.title, content.intro
    row.due_minutes, row.immediate_feedback = content.due_minutes, content.immediate_feedback
    row.sections = [s.model_dump(mode="json") for s in content.sections]


def ensure(db: Session, *, course_id: int, lab: int) -> WorksheetTemplate:
    """The course's template for ``lab``, created from the paper's form if missing (a
    concurrent first use creates it once: the loser of the race rolls back and reads the
    winner's row, so call it before changing anything else in the session)."""
    query = select(WorksheetTemplate).where(
        WorksheetTemplate.course_id == course_id, WorksheetTemplate.lab == lab
    )
    found = db.scalars(query).first()
    if found is not None:
        return found
    row = WorksheetTemplate(course_id=course_id, lab=lab, version=1, updated_at=utcnow())
    _apply(row, PAPER_LABS[lab])
    db.add(row)
    try:
        db.flush()
    except IntegrityError:
        db.rollback()
        return db.scalars(query).one()
    return row


def seed(db: Session, *, course_id: int, reset: bool, user: User) -> list[WorksheetTemplate]:
    """The course's three templates, missing ones created; ``reset`` restores the paper's text
    in every one (worksheets already opened keep their copy)."""
    rows = [ensure(db, course_id=course_id, lab=lab) for lab in LABS]
    if reset:
        for row in rows:
            _apply(row, PAPER_LABS[row.lab])
            _touch(row, user)
    db.flush()
    return rows


def _touch(row: WorksheetTemplate, user: User) -> None:
    row.version += 1
    row.updated_at, row.updated_by_id = utcnow(), user.id


def get(db: Session, *, user: User, template_id: int, manage: bool = False) -> WorksheetTemplate:
    """A template of a course the caller is staff of (an instructor when ``manage``)."""
    missing = NotFound(f"no worksheet template {template_id}")
    row = db.get(WorksheetTemplate, template_id)
    if row is None:
        raise missing
    try:
        access.require_course(db, user=user, course_id=row.course_id, manage=manage)
    except NotFound as err:  # another course's template is missing too: no existence leak
        raise missing from err
    return row


def update(
    db: Session, *, user: User, template_id: int, content: TemplateContent
) -> WorksheetTemplate:
    """Replace a template's content (instructors of its course only)."""
    row = get(db, user=user, template_id=template_id, manage=True)
    _apply(row, content)
    _touch(row, user)
    db.flush()
    return row


def to_read(row: WorksheetTemplate) -> TemplateRead:
    """The API view of a template."""
    return TemplateRead.model_validate(
        {
            "id": row.id,
            "course_id": row.course_id,
            "lab": row.lab,
            "version": row.version,
            "updated_at": row.updated_at,
            "title": row.title,
            "intro": row.intro,
            "due_minutes": row.due_minutes,
            "immediate_feedback": row.immediate_feedback,
            "sections": row.sections,
        }
    )
