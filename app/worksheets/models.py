"""Worksheet templates (one per course and lab), team worksheets and their answers.

A worksheet keeps a copy of its template's sections from when it was opened (``sections``), so
that editing a template never changes what a team has already answered or been graded on.
Answers are stored one row per question: two partners editing different questions never touch
the same row, and each row remembers the worksheet revision at which it last changed.
"""

from __future__ import annotations

from datetime import datetime
from enum import StrEnum
from typing import Any

from sqlalchemy import JSON, Boolean, Float, ForeignKey, Integer, String, Text, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column

from app.core.db import Base, UtcDateTime, utcnow


class WorksheetStatus(StrEnum):
    """Where a team's worksheet is in its life."""

    OPEN = "open"
    """The team fills it in; answers autosave."""
    SUBMITTED = "submitted"
    """Handed in: locked for the team, awaiting grading."""
    RETURNED = "returned"
    """Graded and returned: the team sees its grades and comments; still locked."""


class WorksheetTemplate(Base):
    """The form of one lab in one course: sections of questions, editable by instructors."""

    __tablename__ = "worksheet_templates"
    __table_args__ = (UniqueConstraint("course_id", "lab"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    course_id: Mapped[int] = mapped_column(ForeignKey("courses.id", ondelete="CASCADE"))
    lab: Mapped[int] = mapped_column(Integer)
    title: Mapped[str] = mapped_column(String(200))
    intro: Mapped[str] = mapped_column(Text, default="")
    due_minutes: Mapped[int] = mapped_column(Integer, default=90)
    immediate_feedback: Mapped[bool] = mapped_column(Boolean, default=False)
    sections: Mapped[list[dict[str, Any]]] = mapped_column(JSON)
    version: Mapped[int] = mapped_column(Integer, default=1)
    updated_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    updated_by_id: Mapped[int | None] = mapped_column(
        ForeignKey("users.id", ondelete="SET NULL"), nullable=True
    )


class Worksheet(Base):
    """A team's copy of a lab's form, with its deadline and state.

    ``session_id`` is the lab session (calendar) the worksheet belongs to (None when its group
    had no session for the lab, or the session was deleted); :mod:`app.worksheets.sessions` is
    the one place that chooses and reads it.
    """

    __tablename__ = "worksheets"
    __table_args__ = (UniqueConstraint("team_id", "lab"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    template_id: Mapped[int] = mapped_column(
        ForeignKey("worksheet_templates.id", ondelete="CASCADE"), index=True
    )
    team_id: Mapped[int] = mapped_column(ForeignKey("teams.id", ondelete="CASCADE"))
    course_id: Mapped[int] = mapped_column(ForeignKey("courses.id", ondelete="CASCADE"), index=True)
    lab: Mapped[int] = mapped_column(Integer)
    session_id: Mapped[int | None] = mapped_column(
        ForeignKey("lab_sessions.id", ondelete="SET NULL"), nullable=True, index=True
    )
    title: Mapped[str] = mapped_column(String(200))
    immediate_feedback: Mapped[bool] = mapped_column(Boolean, default=False)
    sections: Mapped[list[dict[str, Any]]] = mapped_column(JSON)
    template_version: Mapped[int] = mapped_column(Integer)
    status: Mapped[str] = mapped_column(String(16), default=WorksheetStatus.OPEN, index=True)
    revision: Mapped[int] = mapped_column(Integer, default=0)
    opened_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    due_at: Mapped[datetime] = mapped_column(UtcDateTime, index=True)
    initial_due_at: Mapped[datetime] = mapped_column(UtcDateTime)
    first_saved_at: Mapped[datetime | None] = mapped_column(UtcDateTime, nullable=True)
    last_saved_at: Mapped[datetime | None] = mapped_column(UtcDateTime, nullable=True)
    submitted_at: Mapped[datetime | None] = mapped_column(UtcDateTime, nullable=True)
    first_submitted_at: Mapped[datetime | None] = mapped_column(UtcDateTime, nullable=True)
    submitted_by_id: Mapped[int | None] = mapped_column(
        ForeignKey("users.id", ondelete="SET NULL"), nullable=True
    )
    returned_at: Mapped[datetime | None] = mapped_column(UtcDateTime, nullable=True)


class WorksheetAnswer(Base):
    """One question's answer (``value``, its JSON shape set by the question's kind) and grade.

    ``revision`` is the worksheet revision of the answer's last change and ``client_id`` the
    page that made it: a save based on an older revision conflicts only with another page's
    change to the same question.
    """

    __tablename__ = "worksheet_answers"

    worksheet_id: Mapped[int] = mapped_column(
        ForeignKey("worksheets.id", ondelete="CASCADE"), primary_key=True
    )
    question_key: Mapped[str] = mapped_column(String(64), primary_key=True)
    value: Mapped[Any] = mapped_column(JSON, nullable=True)
    revision: Mapped[int] = mapped_column(Integer, default=0)
    client_id: Mapped[str] = mapped_column(String(64), default="")
    updated_by_id: Mapped[int | None] = mapped_column(
        ForeignKey("users.id", ondelete="SET NULL"), nullable=True
    )
    updated_at: Mapped[datetime | None] = mapped_column(UtcDateTime, nullable=True)
    points: Mapped[float | None] = mapped_column(Float, nullable=True)
    comment: Mapped[str] = mapped_column(Text, default="")
    matched: Mapped[bool | None] = mapped_column(Boolean, nullable=True)
    graded_by_id: Mapped[int | None] = mapped_column(
        ForeignKey("users.id", ondelete="SET NULL"), nullable=True
    )
    graded_at: Mapped[datetime | None] = mapped_column(UtcDateTime, nullable=True)
