"""Runs (one experiment each) and their stored samples."""

from __future__ import annotations

from datetime import datetime
from enum import StrEnum
from typing import Any

from sqlalchemy import JSON, Boolean, Float, ForeignKey, Integer, LargeBinary, String
from sqlalchemy.orm import Mapped, mapped_column

from app.core.db import Base, UtcDateTime, utcnow


class RunStatus(StrEnum):
    """Where a run is in its life."""

    QUEUED = "queued"
    """Waiting for an idle station."""
    ASSIGNED = "assigned"
    """Sent to a station's agent, not started yet."""
    RUNNING = "running"
    """The station is executing it."""
    COMPLETED = "completed"
    """Finished; the complete log is stored."""
    FAILED = "failed"
    """The station refused or could not execute it; the reason says why."""
    CANCELLED = "cancelled"
    """Cancelled by its owner or an instructor."""
    INTERRUPTED = "interrupted"
    """The station went away mid-run; what it had sent is stored."""


class RunPurpose(StrEnum):
    """Why a run exists: a user's experiment, or the server's own test of a station."""

    EXPERIMENT = "experiment"
    """Submitted by a student, an instructor or a script."""
    CALIBRATION = "calibration"
    """The standard pulse test whose fit becomes the station's baseline."""
    HEALTH = "health"
    """A short pulse test compared with the station's baseline."""


ACTIVE = (RunStatus.QUEUED, RunStatus.ASSIGNED, RunStatus.RUNNING)
FINISHED = (RunStatus.COMPLETED, RunStatus.FAILED, RunStatus.CANCELLED, RunStatus.INTERRUPTED)


class Run(Base):
    """One experiment: what was asked (``request``), what the station ran (``spec``), outcome.

    ``purpose`` tells a user's experiment from the server's calibration and health runs (those
    have no team and no creator for health checks). A run with ``twin_of_station_id`` executes
    on the server's simulator with that station's calibrated model, never on the station.
    """

    __tablename__ = "runs"

    id: Mapped[int] = mapped_column(primary_key=True)
    created_by_id: Mapped[int | None] = mapped_column(
        ForeignKey("users.id"), nullable=True, index=True
    )
    team_id: Mapped[int | None] = mapped_column(
        ForeignKey("teams.id", ondelete="SET NULL"), nullable=True, index=True
    )
    requested_station_id: Mapped[int | None] = mapped_column(
        ForeignKey("stations.id", ondelete="SET NULL"), nullable=True
    )
    station_id: Mapped[int | None] = mapped_column(
        ForeignKey("stations.id", ondelete="SET NULL"), nullable=True, index=True
    )
    status: Mapped[str] = mapped_column(String(16), default=RunStatus.QUEUED, index=True)
    status_reason: Mapped[str | None] = mapped_column(String(500), nullable=True)
    simulated: Mapped[bool | None] = mapped_column(Boolean, nullable=True)
    purpose: Mapped[str] = mapped_column(
        String(16), default=RunPurpose.EXPERIMENT, server_default=RunPurpose.EXPERIMENT.value
    )
    twin_of_station_id: Mapped[int | None] = mapped_column(
        ForeignKey("stations.id", ondelete="SET NULL"), nullable=True
    )
    label: Mapped[str] = mapped_column(String(200), default="")
    ts_ms: Mapped[int] = mapped_column(Integer)
    duration_s: Mapped[float] = mapped_column(Float)
    request: Mapped[dict[str, Any]] = mapped_column(JSON)
    spec: Mapped[dict[str, Any]] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow, index=True)
    assigned_at: Mapped[datetime | None] = mapped_column(UtcDateTime, nullable=True)
    started_at: Mapped[datetime | None] = mapped_column(UtcDateTime, nullable=True)
    finished_at: Mapped[datetime | None] = mapped_column(UtcDateTime, nullable=True)
    cancel_requested_at: Mapped[datetime | None] = mapped_column(UtcDateTime, nullable=True)
    """When someone asked to stop the run (its owner, or an instructor's abort)."""
    n_samples: Mapped[int] = mapped_column(Integer, default=0)


class RunData(Base):
    """A run's samples as compressed column-major float64 (not a row per sample)."""

    __tablename__ = "run_data"

    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"), primary_key=True)
    columns: Mapped[list[str]] = mapped_column(JSON)
    n_samples: Mapped[int] = mapped_column(Integer)
    complete: Mapped[bool] = mapped_column(Boolean)
    encoding: Mapped[str] = mapped_column(String(16), default="zlib-f8le")
    data: Mapped[bytes] = mapped_column(LargeBinary)
    sha256: Mapped[str] = mapped_column(String(64))
    stored_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
