"""Station API shapes."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

from pydantic import BaseModel, Field, StringConstraints

from app.core.inputs import Text
from app.runs.models import RunStatus

StationStatus = Literal["offline", "idle", "busy", "maintenance", "faulted"]
Reason = Annotated[str, StringConstraints(strip_whitespace=True, min_length=1, max_length=500)]


class StationCreate(BaseModel):
    """An instructor registers a station; its agent token is returned once."""

    name: Text = Field(min_length=1, max_length=64)
    kind: Literal["sim", "nxt"] = "sim"


class BaselineRead(BaseModel):
    """A calibration: the Lab 1 fit of the standard pulse run ``run_id`` on the station.

    ``k`` [°/(s·power unit)], ``zeta`` [-], ``wn_rad_s`` [rad/s], ``deadzone`` [power units],
    ``residual_rms_deg`` [deg] of the linear eq. 1 (health checks compare with it); the
    ``friction_*`` figures are the Lab 1 page's default fit, with Coulomb friction (its k the
    linear core's, the Coulomb level its dead zone), which worksheets check answers against;
    null for a calibration made without it.
    """

    id: int
    run_id: int | None
    k: float
    zeta: float
    wn_rad_s: float
    deadzone: float
    residual_rms_deg: float
    fitted_at: datetime
    friction_k: float | None = None
    friction_zeta: float | None = None
    friction_wn_rad_s: float | None = None
    friction_coulomb: float | None = None


class HealthRead(BaseModel):
    """The last health check (or calibration): when, whether it passed, the figures."""

    checked_at: datetime | None
    ok: bool | None
    detail: str | None


class StationRead(BaseModel):
    """A station with its derived status.

    ``status_reason`` says why a station in ``maintenance`` or ``faulted`` is out of service (the
    instructor's reason, or the fault found); None otherwise. A station in maintenance may still
    be finishing its ``current_run_id``.
    """

    id: int
    name: str
    kind: str
    simulated: bool
    status: StationStatus
    status_reason: str | None
    fault_reason: str | None
    battery_mv: int | None
    firmware: str | None
    last_seen_at: datetime | None
    current_run_id: int | None
    baseline: BaselineRead | None = Field(
        default=None, description="the newest calibration (the model health checks compare with)"
    )
    health: HealthRead | None = None


class StationDetail(StationRead):
    """One station with its calibration history, newest first."""

    calibrations: list[BaselineRead]


class CalibrationQueued(BaseModel):
    """A calibration or health run queued on a station; follow it at ``/api/v1/runs/{run_id}``."""

    run_id: int
    station_id: int
    purpose: str
    status: str


class StationCreated(StationRead):
    """The new station and its agent token (shown only now)."""

    token: str


class StationMaintenance(BaseModel):
    """Take a station out of service, saying why (shown with the station)."""

    reason: Reason


class StationIdentified(BaseModel):
    """The agent's answer to ``station.identify``: did the station beep, and what it said."""

    ok: bool
    detail: str | None


class StationAborted(BaseModel):
    """The run that an abort cancelled, and its status right after the request.

    A running run stays ``running`` (``status_reason`` "cancel requested") until its station has
    stopped the motor and sent the data so far; then it is ``cancelled``.
    """

    run_id: int
    status: RunStatus


class CheckRead(BaseModel):
    """One verdict of the station's history: a health check's or a calibration's.

    ``purpose`` is ``health`` or ``calibration``; ``detail`` names the figures or the fault.
    """

    id: int
    run_id: int | None
    purpose: str
    ok: bool
    detail: str
    checked_at: datetime


class CalibrationFit(BaseModel):
    """A calibration's pulse run and its fitted model's response, sample by sample (thinned
    to ≤ 500 points): ``t_s`` [s], ``u`` [power units], ``measured_deg`` and ``fitted_deg``
    [deg]; ``residual_rms_deg`` [deg] as the fit found it."""

    calibration_id: int
    run_id: int
    residual_rms_deg: float
    t_s: list[float]
    u: list[float]
    measured_deg: list[float]
    fitted_deg: list[float]
