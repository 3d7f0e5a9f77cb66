"""Which worksheets an export or a report covers: a course's lab, optionally one group, a due
window (``due_from`` ≤ due_at < ``due_to``) or one lab session."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.courses.models import Team
from app.worksheets import sessions
from app.worksheets.models import Worksheet


@dataclass(frozen=True)
class Selection:
    """The filters of an export or a report."""

    course_id: int
    lab: int | None = None
    group_id: int | None = None
    due_from: datetime | None = None
    due_to: datetime | None = None
    session_id: int | None = None


def worksheets(db: Session, sel: Selection) -> list[tuple[Worksheet, Team]]:
    """The selected worksheets with their teams, by team name then lab."""
    query = (
        select(Worksheet, Team)
        .join(Team, Team.id == Worksheet.team_id)
        .where(Worksheet.course_id == sel.course_id, sessions.in_session(sel.session_id))
        .order_by(Team.name, Worksheet.lab)
    )
    if sel.lab is not None:
        query = query.where(Worksheet.lab == sel.lab)
    if sel.group_id is not None:
        query = query.where(Team.group_id == sel.group_id)
    if sel.due_from is not None:
        query = query.where(Worksheet.due_at >= sel.due_from)
    if sel.due_to is not None:
        query = query.where(Worksheet.due_at < sel.due_to)
    return [(ws, team) for ws, team in db.execute(query)]


def teams(db: Session, sel: Selection) -> list[Team]:
    """The course's teams (of the group, if one is selected), by name."""
    query = select(Team).where(Team.course_id == sel.course_id).order_by(Team.name)
    if sel.group_id is not None:
        query = query.where(Team.group_id == sel.group_id)
    return list(db.scalars(query))
