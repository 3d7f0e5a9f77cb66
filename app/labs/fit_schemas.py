"""Fit and team-model API shapes (Lab 1)."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field

from app.core.inputs import Id, MultilineText
from app.labs.controller_schemas import PlantIn, Strict
from app.labs.schemas import WarningOut

MAX_UPLOAD = 200_000
Sample = Annotated[float, Field(allow_inf_nan=False, ge=-1e9, le=1e9)]
Samples = Annotated[list[Sample], Field(max_length=MAX_UPLOAD)]


FitModelName = Literal["auto", "linear", "friction"]


class FitOptions(Strict):
    """How to fit: the model, its free parameters, the encoder correction, where to save it."""

    model: FitModelName = Field(
        default="auto",
        description="linear: eq. 1 behind a dead zone; friction: eq. 1 with Coulomb friction, "
        "breakaway and the gears' friction ripple (ζ ≥ 1 fitted unless fixed); auto: friction "
        "for a stored motor run, linear for uploaded samples",
    )
    fit_deadzone: bool = Field(default=True, description="fit the dead zone (needs 2 heights)")
    fixed_zeta: float | None = Field(
        default=None, gt=0, le=20, description="fix ζ at this value (e.g. 1); null: fit it"
    )
    truncated_encoder: bool = Field(default=True, description="add 0.5° to truncated counts")
    save: bool = Field(default=False, description="save the fitted model as the team's model")
    team_id: Id | None = Field(default=None, description="the team to save for")
    note: MultilineText = Field(default="", max_length=500)


class FitIn(FitOptions):
    """A stored run (``run_id``) or uploaded samples: ``u`` [power units] and ``y_deg`` [deg]
    with the sample period ``ts_ms`` or the instants ``t_s`` [s], at most 200 000 each."""

    run_id: Id | None = None
    ts_ms: int | None = Field(default=None, ge=1, le=1000)
    t_s: Samples | None = None
    u: Samples | None = None
    y_deg: Samples | None = None


class PlantValues(BaseModel):
    """A plant's parameters, the shape designs and runs take as ``plant``."""

    k: float
    zeta: float
    wn_rad_s: float
    deadzone: float


class SigmaOut(BaseModel):
    """1-σ uncertainties (same units), residual-based (model error included as far as the
    residuals show it); null for a fixed or undetermined parameter. ``lag_s``: of 2ζ/ωn."""

    k: float | None
    zeta: float | None
    wn_rad_s: float | None
    deadzone: float | None
    lag_s: float | None
    breakaway: float | None = None


class IntervalOut(BaseModel):
    """A 95 % interval (estimate ± 1.96 σ), same units as the parameter."""

    low: float
    high: float


class IntervalsOut(BaseModel):
    """The 95 % intervals of the fitted parameters; null for a fixed one."""

    k: IntervalOut | None
    zeta: IntervalOut | None
    wn_rad_s: IntervalOut | None
    deadzone: IntervalOut | None
    lag_s: IntervalOut | None


class WnMethodsOut(BaseModel):
    """ωn [rad/s] three ways: the fit with ζ free, with ζ = 1 (the friction fit for the
    friction model), and 2/lag of the ramp asymptote; ``spread``: (max − min)/min."""

    free_fit: float | None
    zeta_fixed: float | None
    lag: float | None
    spread: float | None


class AreaOut(BaseModel):
    """The area method: k, and the dead zone when two pulse heights allow it."""

    k: float
    deadzone: float | None
    n_pulses: int


class AnalyticOut(BaseModel):
    """The two-stage estimate: k (and d) from the areas, ωn = 2/lag with ζ = 1."""

    k: float
    zeta: float
    wn_rad_s: float
    deadzone: float | None
    lag_s: float


class FitSeriesOut(BaseModel):
    """Fig. 3: the measured angle (from its first sample) with k/s and the fitted third-order
    model simulated on the measured input [deg]. ``integrator_k``: the k of k/s (the area
    method's, else the fit's). ``y_model_deg`` includes the fitted constant offset."""

    t_s: list[float]
    u: list[float]
    y_deg: list[float]
    y_integrator_deg: list[float]
    y_model_deg: list[float]
    integrator_k: float
    n_samples: int
    stride: int


class TeamModelOut(BaseModel):
    """A team's saved model; the newest is the one designs use by default."""

    id: int
    team_id: int
    plant: PlantValues
    source: str
    source_run_id: int | None
    residual_rms_deg: float | None
    sigma: dict[str, Any] | None
    note: str
    created_by_id: int | None
    created_at: datetime


class TeamModelCurrentOut(BaseModel):
    """Whether a team has a saved model yet, as a plain answer (no 404 for "none yet")."""

    team_id: int | None = Field(
        description="the team asked about; null when the caller names none and has none "
        "(an instructor, a student in no team yet)"
    )
    model: TeamModelOut | None = Field(description="its current model; null when none yet")


class TeamModelPut(Strict):
    """Save a model by hand as the team's (e.g. the paper's trial-and-error ζ and ωn)."""

    team_id: Id | None = None
    plant: PlantIn
    source_run_id: Id | None = None
    note: MultilineText = Field(default="", max_length=500)


class FitOut(BaseModel):
    """The grey-box fit (``k``, ``zeta``, ``wn_rad_s``, ``deadzone`` with ``sigma`` and
    95 % ``intervals``), the hand estimates, the Fig. 3 series, the saved model if any, and
    advice. ``model``: the model fitted; for ``friction`` the dead zone is the Coulomb level
    and ``breakaway`` the level a stuck motor must exceed [power units]."""

    run_id: int | None
    ts_s: float
    n_samples: int
    k: float
    zeta: float
    wn_rad_s: float
    deadzone: float
    plant: PlantValues
    sigma: SigmaOut
    offset_deg: float
    residual_rms_deg: float
    deadzone_fitted: bool
    zeta_fixed: bool
    area: AreaOut | None
    area_error: str | None
    analytic: AnalyticOut | None
    analytic_error: str | None
    series: FitSeriesOut
    saved_model: TeamModelOut | None
    warnings: list[WarningOut]
    model: Literal["linear", "friction"]
    breakaway: float | None
    intervals: IntervalsOut
    wn_methods: WnMethodsOut


class FitCsvQuery(FitOptions):
    """``POST /api/v1/fits/csv`` query parameters: the options, and ``ts_ms`` unless the CSV
    has a ``t_s`` column."""

    ts_ms: int | None = Field(default=None, ge=1, le=1000)
