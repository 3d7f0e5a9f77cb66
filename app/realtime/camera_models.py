"""A course's video policy: whether its runs' video is kept, and for how long (off by default)."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import ForeignKey
from sqlalchemy.orm import Mapped, mapped_column

from app.core.db import Base, UtcDateTime, utcnow

DEFAULT_RETENTION_DAYS = 7


class CourseVideo(Base):
    """One course's recording setting; a course without a row records nothing."""

    __tablename__ = "course_video"

    course_id: Mapped[int] = mapped_column(
        ForeignKey("courses.id", ondelete="CASCADE"), primary_key=True
    )
    recording: Mapped[bool] = mapped_column(default=False)
    retention_days: Mapped[int] = mapped_column(default=DEFAULT_RETENTION_DAYS)
    updated_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow, onupdate=utcnow)
