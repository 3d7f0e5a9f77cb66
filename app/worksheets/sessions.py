"""The coupling of worksheets to lab sessions, in one place.

Lab sessions (a calendar of sessions per course group and lab, with start and end times) are
being built separately. Until they are merged a worksheet carries its own ``due_at`` and a bare
``session_id``. On merge, :func:`deadline` reads the session's ``ends_at`` (and checks that the
session is the team's group's session for that lab), ``Worksheet.session_id`` gets its foreign
key, and :func:`in_session` filters by it; the rest of the package only calls these functions.
"""

from __future__ import annotations

from datetime import datetime, timedelta

from sqlalchemy import ColumnElement, true

from app.core.errors import InvalidInput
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


def in_session(session_id: int | None) -> ColumnElement[bool]:
    """A filter on worksheets of one lab session (everything when None)."""
    return true() if session_id is None else Worksheet.session_id == session_id
