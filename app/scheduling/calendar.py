"""When sessions meet: overlap of sessions in time, and their one-line descriptions."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.db import utcnow
from app.scheduling.models import LabSession


def overlapping(
    db: Session, *, starts_at: datetime, ends_at: datetime, exclude_id: int | None = None
) -> list[LabSession]:
    """Sessions (of any group) that share some time with ``[starts_at, ends_at)``."""
    query = select(LabSession).where(LabSession.starts_at < ends_at, LabSession.ends_at > starts_at)
    if exclude_id is not None:
        query = query.where(LabSession.id != exclude_id)
    return list(db.scalars(query.order_by(LabSession.starts_at)))


def describe(session: LabSession) -> str:
    """``session 4 (lab 2, 2027-02-01 09:00–11:00 UTC)``, for error messages."""
    start, end = session.starts_at, session.ends_at
    return f"session {session.id} (lab {session.lab}, {start:%Y-%m-%d %H:%M}–{end:%H:%M} UTC)"


def is_active(session: LabSession, *, now: datetime | None = None) -> bool:
    """Whether the session is on at ``now`` (default: now)."""
    at = now or utcnow()
    return session.starts_at <= at < session.ends_at
