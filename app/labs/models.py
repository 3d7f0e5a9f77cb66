"""Team models: the plant a team identified in Lab 1, used by Labs 2 and 3 by default."""

from __future__ import annotations

from datetime import datetime
from enum import StrEnum
from typing import Any

from sqlalchemy import JSON, Float, ForeignKey, String
from sqlalchemy.orm import Mapped, mapped_column

from app.core.db import Base, UtcDateTime, utcnow


class ModelSource(StrEnum):
    """Where a saved team model came from."""

    FIT = "fit"
    """``POST /api/v1/fits`` with ``save: true``."""
    MANUAL = "manual"
    """``PUT /api/v1/models/team`` (e.g. the paper's trial-and-error ζ and ωn)."""


class TeamModel(Base):
    """One saved plant of a team; the newest row (highest id) is the team's current model and
    the older ones are its history."""

    __tablename__ = "team_models"

    id: Mapped[int] = mapped_column(primary_key=True)
    team_id: Mapped[int] = mapped_column(ForeignKey("teams.id", ondelete="CASCADE"), index=True)
    k: Mapped[float] = mapped_column(Float)
    zeta: Mapped[float] = mapped_column(Float)
    wn_rad_s: Mapped[float] = mapped_column(Float)
    deadzone: Mapped[float] = mapped_column(Float, default=0.0)
    source: Mapped[str] = mapped_column(String(16))
    source_run_id: Mapped[int | None] = mapped_column(
        ForeignKey("runs.id", ondelete="SET NULL"), nullable=True
    )
    residual_rms_deg: Mapped[float | None] = mapped_column(Float, nullable=True)
    sigma: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    note: Mapped[str] = mapped_column(String(500), default="")
    created_by_id: Mapped[int | None] = mapped_column(
        ForeignKey("users.id", ondelete="SET NULL"), nullable=True
    )
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
