"""Experiment stations (one NXT motor each, real or simulated)."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import Boolean, Float, ForeignKey, Integer, String
from sqlalchemy.orm import Mapped, mapped_column

from app.core.db import Base, UtcDateTime, utcnow


class Station(Base):
    """A station; its agent authenticates with a token whose SHA-256 is stored here.

    Connection state (``online``, ``connection_id``, ``server_id``, ``last_seen_at``) is kept
    in the database so that every server process derives the same status. ``in_maintenance``
    (with the instructor's ``maintenance_reason``) and ``fault_reason`` take a station out of
    dispatch.
    """

    __tablename__ = "stations"

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(64), unique=True)
    kind: Mapped[str] = mapped_column(String(16), default="sim")
    simulated: Mapped[bool] = mapped_column(Boolean, default=True)
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)
    in_maintenance: Mapped[bool] = mapped_column(Boolean, default=False)
    maintenance_reason: Mapped[str | None] = mapped_column(String(500), nullable=True)
    fault_reason: Mapped[str | None] = mapped_column(String(500), nullable=True)
    online: Mapped[bool] = mapped_column(Boolean, default=False)
    connection_id: Mapped[str | None] = mapped_column(String(64), nullable=True)
    server_id: Mapped[str | None] = mapped_column(String(100), nullable=True)
    """The server process holding the agent's connection (``NXTLAB_SERVER_ID``)."""
    max_log_samples: Mapped[int | None] = mapped_column(Integer, nullable=True)
    """The log length the connected agent declared it can keep (its hello's capabilities)."""
    last_seen_at: Mapped[datetime | None] = mapped_column(UtcDateTime, nullable=True)
    battery_mv: Mapped[int | None] = mapped_column(Integer, nullable=True)
    firmware: Mapped[str | None] = mapped_column(String(64), nullable=True)
    device_name: Mapped[str | None] = mapped_column(String(64), nullable=True)
    current_run_id: Mapped[int | None] = mapped_column(
        ForeignKey("runs.id", use_alter=True, ondelete="SET NULL"), nullable=True
    )
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    last_health_at: Mapped[datetime | None] = mapped_column(UtcDateTime, nullable=True)
    last_health_ok: Mapped[bool | None] = mapped_column(Boolean, nullable=True)
    last_health_detail: Mapped[str | None] = mapped_column(String(500), nullable=True)


class StationCalibration(Base):
    """One successful calibration: the Lab 1 fit of a standard pulse run on the station.

    The station's baseline is its newest calibration (highest id); older rows are its history.
    ``k`` [°/(s·power unit)], ``zeta`` [-], ``wn_rad_s`` [rad/s], ``deadzone`` [power units],
    ``residual_rms_deg`` [deg]: the linear eq. 1 fit (what the health checks compare and the
    twins run). ``friction_*``: the fit with Coulomb friction the Lab 1 page makes by default
    (its k is the linear core's, ``friction_coulomb`` the dead zone it implies), which
    worksheets check students' answers against; None for a calibration made before it existed
    or when that fit failed.
    """

    __tablename__ = "station_calibrations"

    id: Mapped[int] = mapped_column(primary_key=True)
    station_id: Mapped[int] = mapped_column(
        ForeignKey("stations.id", ondelete="CASCADE"), index=True
    )
    run_id: Mapped[int | None] = mapped_column(
        ForeignKey("runs.id", ondelete="SET NULL"), nullable=True
    )
    k: Mapped[float] = mapped_column(Float)
    zeta: Mapped[float] = mapped_column(Float)
    wn_rad_s: Mapped[float] = mapped_column(Float)
    deadzone: Mapped[float] = mapped_column(Float)
    residual_rms_deg: Mapped[float] = mapped_column(Float)
    fitted_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    friction_k: Mapped[float | None] = mapped_column(Float, nullable=True, default=None)
    friction_zeta: Mapped[float | None] = mapped_column(Float, nullable=True, default=None)
    friction_wn_rad_s: Mapped[float | None] = mapped_column(Float, nullable=True, default=None)
    friction_coulomb: Mapped[float | None] = mapped_column(Float, nullable=True, default=None)


class StationCheck(Base):
    """One verdict on a station: a health check's, or a calibration's (passed or failed).

    The station's ``last_health_*`` columns hold the newest; these rows are the history.
    ``purpose`` is the run's (``health`` or ``calibration``); ``run_id`` the run judged.
    """

    __tablename__ = "station_checks"

    id: Mapped[int] = mapped_column(primary_key=True)
    station_id: Mapped[int] = mapped_column(
        ForeignKey("stations.id", ondelete="CASCADE"), index=True
    )
    run_id: Mapped[int | None] = mapped_column(
        ForeignKey("runs.id", ondelete="SET NULL"), nullable=True
    )
    purpose: Mapped[str] = mapped_column(String(16))
    ok: Mapped[bool] = mapped_column(Boolean)
    detail: Mapped[str] = mapped_column(String(500))
    checked_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
