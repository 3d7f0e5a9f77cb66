"""Courses, their groups (A–D in the paper) and teams of two students."""

from __future__ import annotations

from datetime import datetime
from enum import StrEnum

from sqlalchemy import ForeignKey, String, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column

from app.core.db import Base, UtcDateTime, utcnow


class Course(Base):
    """A course, e.g. third-year control engineering."""

    __tablename__ = "courses"

    id: Mapped[int] = mapped_column(primary_key=True)
    code: Mapped[str] = mapped_column(String(32), unique=True)
    title: Mapped[str] = mapped_column(String(200))
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)


class CourseGroup(Base):
    """A lab group of a course; each group attends its own lab sessions."""

    __tablename__ = "course_groups"
    __table_args__ = (UniqueConstraint("course_id", "name"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    course_id: Mapped[int] = mapped_column(ForeignKey("courses.id", ondelete="CASCADE"))
    name: Mapped[str] = mapped_column(String(32))


class Team(Base):
    """Students who share one station and one set of runs (two in the paper)."""

    __tablename__ = "teams"
    __table_args__ = (UniqueConstraint("course_id", "name"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    course_id: Mapped[int] = mapped_column(ForeignKey("courses.id", ondelete="CASCADE"))
    group_id: Mapped[int | None] = mapped_column(
        ForeignKey("course_groups.id", ondelete="SET NULL"), nullable=True
    )
    name: Mapped[str] = mapped_column(String(64))


class TeamMember(Base):
    """A student's membership of a team."""

    __tablename__ = "team_members"

    team_id: Mapped[int] = mapped_column(
        ForeignKey("teams.id", ondelete="CASCADE"), primary_key=True
    )
    user_id: Mapped[int] = mapped_column(
        ForeignKey("users.id", ondelete="CASCADE"), primary_key=True, index=True
    )


class CourseStudent(Base):
    """A student on a course's class list, in one of its lab groups (or none yet).

    Team members are always enrolled too; the class list is the course's roster, teams are how
    its students share stations.
    """

    __tablename__ = "course_students"

    course_id: Mapped[int] = mapped_column(
        ForeignKey("courses.id", ondelete="CASCADE"), primary_key=True
    )
    user_id: Mapped[int] = mapped_column(
        ForeignKey("users.id", ondelete="CASCADE"), primary_key=True, index=True
    )
    group_id: Mapped[int | None] = mapped_column(
        ForeignKey("course_groups.id", ondelete="SET NULL"), nullable=True
    )
    enrolled_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)


class StaffRole(StrEnum):
    """What a member of a course's staff may do in that course."""

    INSTRUCTOR = "instructor"
    """Manages the course: people, teams, worksheets, grading."""
    ASSISTANT = "assistant"
    """Sees and grades the course's teams; cannot change the course's people."""


class CourseStaff(Base):
    """A user on a course's teaching staff (instructor or assistant)."""

    __tablename__ = "course_staff"

    course_id: Mapped[int] = mapped_column(
        ForeignKey("courses.id", ondelete="CASCADE"), primary_key=True
    )
    user_id: Mapped[int] = mapped_column(
        ForeignKey("users.id", ondelete="CASCADE"), primary_key=True, index=True
    )
    role: Mapped[str] = mapped_column(String(16), default=StaffRole.ASSISTANT)
