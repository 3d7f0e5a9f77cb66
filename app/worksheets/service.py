"""Team worksheets: open, read, list, save answers (merged per question), submit.

A save names the worksheet revision the page last saw (``base_revision``, or per question in
``bases`` for a page that refreshed some answers while others were being edited). Each answer row
remembers the revision and page (``client_id``) of its last change, so a save merges with
every change made since on other questions; the same question changed since by another page
to another value is a conflict (409 with both versions, nothing saved). Repeating a save is
harmless: values equal to the stored ones change nothing, so a retry after a lost reply is not
a conflict. Saves take the worksheet row's write lock first (an ``UPDATE``, which serializes
writers on PostgreSQL and SQLite alike), then read the answers they compare against.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from app.core.db import utcnow
from app.core.errors import Conflict, Forbidden, InvalidInput, NotFound
from app.courses import access
from app.courses.models import Team
from app.courses.service import team_ids_for
from app.users.models import User
from app.worksheets import answers, sessions, templates
from app.worksheets.models import Worksheet, WorksheetAnswer, WorksheetStatus
from app.worksheets.questions import parse_sections, questions_of
from app.worksheets.schemas import AnswersSave, ConflictItem, WorksheetOpen


class EditConflict(Conflict):
    """Some questions were changed by another page since the save's base revision."""

    code = "edit_conflict"

    def __init__(self, *, revision: int, conflicts: list[ConflictItem]) -> None:
        keys = ", ".join(c.key for c in conflicts)
        super().__init__(f"changed by your partner since you loaded them: {keys}")
        self.revision = revision
        self.conflicts = conflicts


def require_worksheet(db: Session, *, user: User, worksheet_id: int) -> Worksheet:
    """A worksheet of a team the caller may see (its members, its course's staff); 404 else."""
    ws = db.get(Worksheet, worksheet_id)
    if ws is None or not access.can_see_team(db, user=user, team_id=ws.team_id):
        raise NotFound(f"no worksheet {worksheet_id}")
    return ws


def require_member(db: Session, *, user: User, ws: Worksheet) -> None:
    """Only the team's members write its answers (staff read and grade)."""
    if not access.is_member(db, user=user, team_id=ws.team_id):
        raise Forbidden("only the team's members can change its worksheet")


def _team_for(db: Session, *, user: User, team_id: int | None) -> Team:
    if team_id is not None:
        return access.require_team(db, user=user, team_id=team_id)
    mine = team_ids_for(db, user=user)
    if not mine:
        reason = "staff must name the team" if user.is_staff else "you are not in a team yet"
        raise InvalidInput(reason, field="team_id")
    team = db.get(Team, mine[0])
    assert team is not None
    return team


def _existing(db: Session, *, team_id: int, lab: int) -> Worksheet | None:
    query = select(Worksheet).where(Worksheet.team_id == team_id, Worksheet.lab == lab)
    return db.scalars(query).first()


def open_worksheet(db: Session, *, user: User, body: WorksheetOpen) -> tuple[Worksheet, bool]:
    """The team's worksheet for ``body.lab`` and whether it was created now (from the course's
    template, seeded from the paper on first use), attached to its group's lab session (see
    :mod:`app.worksheets.sessions`). Only staff set ``due_at``/``session_id``."""
    team = _team_for(db, user=user, team_id=body.team_id)
    if access.staff_role(db, user=user, course_id=team.course_id) is None:
        for name in ("due_at", "session_id"):
            if getattr(body, name) is not None:
                raise InvalidInput("only the course's staff set this", field=name)
    found = _existing(db, team_id=team.id, lab=body.lab)
    if found is not None:
        return found, False
    template = templates.ensure(db, course_id=team.course_id, lab=body.lab)
    now = utcnow()
    session_id, due = sessions.attach(
        db,
        team=team,
        lab=body.lab,
        template=template,
        now=now,
        session_id=body.session_id,
        due_at=body.due_at,
    )
    ws = Worksheet(
        template_id=template.id,
        team_id=team.id,
        course_id=team.course_id,
        lab=body.lab,
        session_id=session_id,
        title=template.title,
        immediate_feedback=template.immediate_feedback,
        sections=template.sections,
        template_version=template.version,
        status=WorksheetStatus.OPEN,
        revision=0,
        opened_at=now,
        due_at=due,
        initial_due_at=due,
    )
    db.add(ws)
    try:
        db.flush()
    except IntegrityError:  # the partner opened it at the same moment
        db.rollback()
        again = _existing(db, team_id=team.id, lab=body.lab)
        assert again is not None
        return again, False
    return ws, True


def list_visible(
    db: Session, *, user: User, course_id: int | None, lab: int | None, group_id: int | None
) -> list[Worksheet]:
    """Worksheets of the caller's teams and of the courses they are staff of."""
    query = select(Worksheet).join(Team, Team.id == Worksheet.team_id).order_by(Worksheet.id)
    staffed = access.staffed_course_ids(db, user=user)
    if staffed is not None:
        mine = team_ids_for(db, user=user)
        query = query.where(Worksheet.course_id.in_(staffed) | Worksheet.team_id.in_(mine))
    if course_id is not None:
        query = query.where(Worksheet.course_id == course_id)
    if lab is not None:
        query = query.where(Worksheet.lab == lab)
    if group_id is not None:
        query = query.where(Team.group_id == group_id)
    return list(db.scalars(query))


def lock(db: Session, ws: Worksheet) -> Worksheet:
    """Take the worksheet row's write lock and return it as it now is in the database."""
    db.execute(update(Worksheet).where(Worksheet.id == ws.id).values(revision=Worksheet.revision))
    query = select(Worksheet).where(Worksheet.id == ws.id)
    return db.scalars(query.execution_options(populate_existing=True)).one()


def answer_rows(db: Session, *, worksheet_id: int) -> dict[str, WorksheetAnswer]:
    """The worksheet's stored answers by question key (fresh from the database)."""
    query = select(WorksheetAnswer).where(WorksheetAnswer.worksheet_id == worksheet_id)
    rows = db.scalars(query.execution_options(populate_existing=True))
    return {row.question_key: row for row in rows}


def _cleaned(db: Session, *, ws: Worksheet, given: dict[str, Any]) -> dict[str, Any]:
    questions = questions_of(parse_sections(ws.sections))
    cleaned = {}
    for key, value in given.items():
        question = questions.get(key)
        if question is None:
            raise InvalidInput(
                "there is no such question on this worksheet", field=f"answers.{key}"
            )
        cleaned[key] = answers.clean(db, question=question, value=value, team_id=ws.team_id)
    return cleaned


def _conflicts(
    db: Session, *, rows: dict[str, WorksheetAnswer], values: dict[str, Any], body: AnswersSave
) -> list[ConflictItem]:
    found = []
    for key, value in values.items():
        row = rows.get(key)
        if row is None or row.revision <= body.base_of(key) or row.value == value:
            continue
        if row.client_id and row.client_id == body.client_id:
            continue  # this page's own newer change: its history is linear
        by = db.get(User, row.updated_by_id) if row.updated_by_id else None
        found.append(
            ConflictItem(
                key=key,
                yours=value,
                theirs=row.value,
                theirs_revision=row.revision,
                theirs_by=by.username if by else None,
            )
        )
    return found


def _check_bases(body: AnswersSave, *, revision: int) -> None:
    ahead = f"is ahead of the worksheet (revision {revision})"
    if body.base_revision > revision:
        raise InvalidInput(ahead, field="base_revision")
    for key, base in body.bases.items():
        if base > revision:
            raise InvalidInput(ahead, field=f"bases.{key}")


def save(db: Session, *, user: User, worksheet_id: int, body: AnswersSave) -> Worksheet:
    """Store the changed answers as one new revision; see the module docstring for merging.

    Raises ``InvalidInput`` (``answers.<key>``, ``base_revision``, ``bases.<key>``),
    ``Conflict`` when the worksheet is locked, and ``EditConflict`` with both versions of each
    conflicting answer.
    """
    ws = require_worksheet(db, user=user, worksheet_id=worksheet_id)
    require_member(db, user=user, ws=ws)
    values = _cleaned(db, ws=ws, given=body.answers)
    ws = lock(db, ws)
    if ws.status != WorksheetStatus.OPEN:
        raise Conflict(f"the worksheet is {ws.status}: it is locked")
    _check_bases(body, revision=ws.revision)
    rows = answer_rows(db, worksheet_id=ws.id)
    conflicts = _conflicts(db, rows=rows, values=values, body=body)
    if conflicts:
        raise EditConflict(revision=ws.revision, conflicts=conflicts)
    changed = {k: v for k, v in values.items() if k not in rows or rows[k].value != v}
    if changed:
        _write(db, ws=ws, rows=rows, changed=changed, user=user, client_id=body.client_id)
    return ws


def _write(
    db: Session,
    *,
    ws: Worksheet,
    rows: dict[str, WorksheetAnswer],
    changed: dict[str, Any],
    user: User,
    client_id: str,
) -> None:
    now = utcnow()
    ws.revision += 1
    ws.first_saved_at = ws.first_saved_at or now
    ws.last_saved_at = now
    for key, value in changed.items():
        row = rows.get(key) or WorksheetAnswer(worksheet_id=ws.id, question_key=key, comment="")
        row.value, row.revision, row.client_id = value, ws.revision, client_id
        row.updated_by_id, row.updated_at = user.id, now
        db.add(row)
    db.flush()


def submit(db: Session, *, user: User, worksheet_id: int, revision: int | None) -> Worksheet:
    """Hand the worksheet in (locked from now on). Refused after its deadline (``InvalidInput``
    on ``due_at``), when already submitted (``Conflict``), and when ``revision`` is given but
    the partner saved since (``Conflict``: review their change first)."""
    ws = require_worksheet(db, user=user, worksheet_id=worksheet_id)
    require_member(db, user=user, ws=ws)
    ws = lock(db, ws)
    if ws.status != WorksheetStatus.OPEN:
        raise Conflict(f"the worksheet is already {ws.status}")
    if revision is not None and revision != ws.revision:
        raise Conflict(f"the worksheet changed since revision {revision}: review it first")
    now = utcnow()
    if now > ws.due_at:
        raise InvalidInput(
            f"the worksheet was due at {ws.due_at.isoformat(timespec='minutes')}: ask your "
            "instructor to reopen it",
            field="due_at",
        )
    ws.status, ws.submitted_at, ws.submitted_by_id = WorksheetStatus.SUBMITTED, now, user.id
    ws.first_submitted_at = ws.first_submitted_at or now
    db.flush()
    return ws
