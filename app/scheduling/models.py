"""Lab sessions: when a group is in the lab, and which team works at which station."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import ForeignKey, Integer, String, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column

from app.core.db import Base, UtcDateTime, utcnow


class LabSession(Base):
    """One supervised session of a course group: lab 1–3 from ``starts_at`` to ``ends_at``.

    While it is on, each assigned team's runs go to its own station first (see ``policy``).
    Sessions of one group never overlap (the service refuses it).
    """

    __tablename__ = "lab_sessions"

    id: Mapped[int] = mapped_column(primary_key=True)
    course_id: Mapped[int] = mapped_column(ForeignKey("courses.id", ondelete="CASCADE"), index=True)
    group_id: Mapped[int] = mapped_column(
        ForeignKey("course_groups.id", ondelete="CASCADE"), index=True
    )
    lab: Mapped[int] = mapped_column(Integer)
    starts_at: Mapped[datetime] = mapped_column(UtcDateTime, index=True)
    ends_at: Mapped[datetime] = mapped_column(UtcDateTime, index=True)
    title: Mapped[str | None] = mapped_column(String(200), nullable=True)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)


class SessionAssignment(Base):
    """A team at a station for one session: one station per team, one team per station."""

    __tablename__ = "session_assignments"
    __table_args__ = (UniqueConstraint("session_id", "station_id"),)

    session_id: Mapped[int] = mapped_column(
        ForeignKey("lab_sessions.id", ondelete="CASCADE"), primary_key=True
    )
    team_id: Mapped[int] = mapped_column(
        ForeignKey("teams.id", ondelete="CASCADE"), primary_key=True, index=True
    )
    station_id: Mapped[int] = mapped_column(
        ForeignKey("stations.id", ondelete="CASCADE"), index=True
    )
