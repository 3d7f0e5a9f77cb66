"""The coupling of worksheets to lab sessions, in one place.

A worksheet belongs to the lab session (``app.scheduling``) of its team's group for its lab:

- **Chosen automatically** when a team opens it without ``session_id``: the group's session for
  the lab that is on now, else the next one to come. A group with only past sessions for the
  lab (a team opening late), a team without a group, or a group without sessions gets no
  session and the template's default deadline: a past session would make the worksheet overdue
  the moment it is opened.
- **Named by staff** (``session_id``): it must exist and be the team's group's session for
  that lab (``InvalidInput`` on ``session_id`` otherwise).

The deadline is the session's ``ends_at`` (a staff-given ``due_at`` still wins). Deleting the
session sets ``Worksheet.session_id`` to NULL (the foreign key's ``ON DELETE SET NULL``); the
worksheet keeps its deadline. :func:`in_session` filters exports and analytics by session.
"""

from __future__ import annotations

from datetime import datetime, timedelta

from sqlalchemy import ColumnElement, select, true
from sqlalchemy.orm import Session

from app.core.errors import InvalidInput
from app.courses.models import Team
from app.scheduling.calendar import describe
from app.scheduling.models import LabSession
from app.worksheets.models import Worksheet, WorksheetTemplate


def deadline(*, template: WorksheetTemplate, now: datetime, due_at: datetime | None) -> datetime:
    """When a worksheet opened ``now`` is due: ``due_at`` if given, else the template's
    ``due_minutes`` from now (the paper's 1.5-h session: 90). ``InvalidInput`` for a past or
    naive ``due_at``."""
    if due_at is None:
        return now + timedelta(minutes=template.due_minutes)
    if due_at.tzinfo is None:
        raise InvalidInput("give a time zone (e.g. 2027-02-01T10:30:00Z)", field="due_at")
    if due_at <= now:
        raise InvalidInput("must be in the future", field="due_at")
    return due_at


def current_or_next(db: Session, *, team: Team, lab: int, now: datetime) -> LabSession | None:
    """The team's group's session for ``lab`` that is on at ``now``, else the next one."""
    if team.group_id is None:
        return None
    query = (
        select(LabSession)
        .where(
            LabSession.group_id == team.group_id, LabSession.lab == lab, LabSession.ends_at > now
        )
        .order_by(LabSession.starts_at, LabSession.id)
        .limit(1)
    )
    return db.scalars(query).first()


def _named(db: Session, *, team: Team, lab: int, session_id: int) -> LabSession:
    session = db.get(LabSession, session_id)
    if session is None:
        raise InvalidInput(f"there is no session {session_id}", field="session_id")
    if session.group_id != team.group_id or session.course_id != team.course_id:
        raise InvalidInput(
            f"{describe(session)} is not a session of team {team.name}'s group", field="session_id"
        )
    if session.lab != lab:
        raise InvalidInput(f"{describe(session)} is not for lab {lab}", field="session_id")
    return session


def attach(
    db: Session,
    *,
    team: Team,
    lab: int,
    template: WorksheetTemplate,
    now: datetime,
    session_id: int | None,
    due_at: datetime | None,
) -> tuple[int | None, datetime]:
    """The session id and deadline of the worksheet ``team`` opens for ``lab`` at ``now``.

    ``session_id``/``due_at`` are the staff's (None: choose). ``InvalidInput`` for a session
    that is not the team's group's for ``lab``, or one that is over when no ``due_at`` is given.
    """
    if session_id is not None:
        session: LabSession | None = _named(db, team=team, lab=lab, session_id=session_id)
    else:
        session = current_or_next(db, team=team, lab=lab, now=now)
    if session is None or due_at is not None:
        due = deadline(template=template, now=now, due_at=due_at)
        return (session.id if session else None), due
    if session.ends_at <= now:
        raise InvalidInput(f"{describe(session)} is over: give a due_at", field="due_at")
    return session.id, session.ends_at


def in_session(session_id: int | None) -> ColumnElement[bool]:
    """A filter on worksheets of one lab session (everything when None)."""
    return true() if session_id is None else Worksheet.session_id == session_id
