"""Review by the course's staff (instructors and assistants): grade, return, reopen."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy.orm import Session

from app.core.db import utcnow
from app.core.errors import Conflict, Forbidden, InvalidInput
from app.courses import access
from app.users.models import User
from app.worksheets import sessions, templates
from app.worksheets.models import Worksheet, WorksheetAnswer, WorksheetStatus
from app.worksheets.questions import parse_sections, questions_of
from app.worksheets.schemas import GradesSave
from app.worksheets.service import answer_rows, lock, require_worksheet


def require_grader(db: Session, *, user: User, worksheet_id: int) -> Worksheet:
    """A worksheet of a course the caller is staff of; 404 if they may not see it, 403 if
    they may see it but not grade it (its team's members)."""
    ws = require_worksheet(db, user=user, worksheet_id=worksheet_id)
    if access.staff_role(db, user=user, course_id=ws.course_id) is None:
        raise Forbidden("only the course's instructors and assistants grade worksheets")
    return ws


def grade(db: Session, *, user: User, worksheet_id: int, body: GradesSave) -> Worksheet:
    """Set points, comment and "matched" per question of a handed-in worksheet; fields left out
    stay as they were. ``InvalidInput`` names ``grades.<key>[.points]``; nothing is changed
    unless every grade is valid."""
    ws = lock(db, require_grader(db, user=user, worksheet_id=worksheet_id))
    if ws.status == WorksheetStatus.OPEN:
        raise Conflict("the worksheet has not been submitted yet")
    questions = questions_of(parse_sections(ws.sections))
    for key, given in body.grades.items():
        question = questions.get(key)
        if question is None:
            raise InvalidInput("there is no such question on this worksheet", field=f"grades.{key}")
        if given.points is not None and given.points > question.points:
            raise InvalidInput(f"at most {question.points:g} points", field=f"grades.{key}.points")
    rows, now = answer_rows(db, worksheet_id=ws.id), utcnow()
    for key, given in body.grades.items():
        row = rows.get(key) or WorksheetAnswer(
            worksheet_id=ws.id, question_key=key, value=None, revision=0, client_id="", comment=""
        )
        for name in given.model_fields_set:
            value = getattr(given, name)
            setattr(row, name, "" if name == "comment" and value is None else value)
        row.graded_by_id, row.graded_at = user.id, now
        db.add(row)
    db.flush()
    return ws


def return_to_team(db: Session, *, user: User, worksheet_id: int) -> Worksheet:
    """Return a graded worksheet: the team sees its grades, comments and the expected answers."""
    ws = lock(db, require_grader(db, user=user, worksheet_id=worksheet_id))
    if ws.status == WorksheetStatus.OPEN:
        raise Conflict("the worksheet has not been submitted yet")
    ws.status, ws.returned_at = WorksheetStatus.RETURNED, utcnow()
    db.flush()
    return ws


def reopen(db: Session, *, user: User, worksheet_id: int, due_at: datetime | None) -> Worksheet:
    """Give the worksheet back to the team for editing (e.g. for the paper's extra session).

    A new ``due_at`` is needed once the deadline has passed (``InvalidInput`` on ``due_at``).
    """
    ws = lock(db, require_grader(db, user=user, worksheet_id=worksheet_id))
    if ws.status == WorksheetStatus.OPEN and due_at is None:
        raise Conflict("the worksheet is open already")
    now = utcnow()
    if due_at is None and ws.due_at <= now:
        raise InvalidInput("the deadline has passed: give a new due_at", field="due_at")
    if due_at is not None:
        template = templates.get(db, user=user, template_id=ws.template_id)
        ws.due_at = sessions.deadline(template=template, now=now, due_at=due_at)
    ws.status = WorksheetStatus.OPEN
    db.flush()
    return ws
