"""Run API shapes: what a client submits and what it reads back."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator
from pydantic_core import InitErrorDetails, PydanticCustomError

from app.core.inputs import Id, Text
from app.labs.controller_schemas import PidControllerIn, StateSpaceControllerIn

Finite = Annotated[float, Field(allow_inf_nan=False, ge=-1e6, le=1e6)]
Positive = Annotated[float, Field(allow_inf_nan=False, gt=0, le=1e6)]
NonNegative = Annotated[float, Field(allow_inf_nan=False, ge=0, le=1e6)]
Matrix = list[list[Annotated[float, Field(allow_inf_nan=False)]]]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class StepRef(_Strict):
    """``offset`` before ``delay_s``, then ``offset + amplitude``."""

    kind: Literal["step"]
    amplitude: Finite
    delay_s: NonNegative = 0.0
    offset: Finite = 0.0


class PulseRef(_Strict):
    """Pulse train; the paper's Lab 1 input is amplitude 20, width 2.5 s, period 5 s.

    ``amplitude2``: every other pulse has this height instead (two heights separate a dead
    zone from the gain in a Lab 1 fit).
    """

    kind: Literal["pulse"]
    amplitude: Finite
    width_s: Positive
    period_s: Positive
    delay_s: NonNegative = 0.0
    offset: Finite = 0.0
    amplitude2: Finite | None = None


class RampRef(_Strict):
    """``offset`` until ``delay_s``, then rising at ``slope_per_s``."""

    kind: Literal["ramp"]
    slope_per_s: Finite
    delay_s: NonNegative = 0.0
    offset: Finite = 0.0


class SineRef(_Strict):
    """``offset + amplitude·sin(2π·freq_hz·t + phase_rad)``."""

    kind: Literal["sine"]
    amplitude: Finite
    freq_hz: Positive
    phase_rad: Finite = 0.0
    offset: Finite = 0.0


class ChirpRef(_Strict):
    """A linear frequency sweep from ``f0_hz`` to ``f1_hz`` over ``sweep_s``, then ``offset``."""

    kind: Literal["chirp"]
    amplitude: Finite
    f0_hz: NonNegative
    f1_hz: Positive
    sweep_s: Positive
    delay_s: NonNegative = 0.0
    offset: Finite = 0.0


Reference = Annotated[
    StepRef | PulseRef | RampRef | SineRef | ChirpRef, Field(discriminator="kind")
]


class OpenLoop(_Strict):
    """Lab 1: the motor power is the reference, ``u = r``."""

    kind: Literal["open_loop"]


class LtiControllerIn(_Strict):
    """A controller given directly in the universal form of architecture §2.

    ``A`` n×n, ``B`` n×2 (acting on ``[r, y]``), ``C`` 1×n, ``D`` 1×2, ``E`` n×1 (fed with the
    saturated ``u``), ``x0`` n; n ≤ 8.
    """

    kind: Literal["lti"]
    A: Matrix = Field(default_factory=list)
    B: Matrix = Field(default_factory=list)
    C: Matrix = Field(default_factory=lambda: [list[float]()])
    D: Matrix
    E: Matrix = Field(default_factory=list)
    x0: list[Annotated[float, Field(allow_inf_nan=False)]] | None = None


Controller = Annotated[
    OpenLoop | LtiControllerIn | PidControllerIn | StateSpaceControllerIn,
    Field(discriminator="kind"),
]
"""``open_loop`` and ``lti`` run as given; ``pid`` and ``state_space`` designs are compiled by
the server (app/labs) at the run's ``ts_ms``, and the run keeps both the design and the matrices."""


class LimitsIn(_Strict):
    """Safety limits that travel with the run."""

    u_max: int = Field(default=100, ge=1, le=100)
    max_angle_deg: float = Field(default=100_000.0, gt=0, le=1e7, allow_inf_nan=False)


MOTOR_POWER_MAX = 100  # the NXT's motor power range is ±100


def _power_levels(
    ref: StepRef | PulseRef | RampRef | SineRef | ChirpRef, duration_s: float
) -> list[tuple[str, float]]:
    """(field to blame, a level the reference reaches within ``duration_s``) pairs: the
    extremes of r(t) for t in [0, duration_s]."""
    if isinstance(ref, PulseRef):
        second = [] if ref.amplitude2 is None else [("amplitude2", ref.offset + ref.amplitude2)]
        return [("offset", ref.offset), ("amplitude", ref.offset + ref.amplitude), *second]
    if isinstance(ref, StepRef):
        return [("offset", ref.offset), ("amplitude", ref.offset + ref.amplitude)]
    if isinstance(ref, RampRef):
        end = ref.offset + ref.slope_per_s * max(duration_s - ref.delay_s, 0.0)
        return [("offset", ref.offset), ("slope_per_s", end)]
    return [("offset", ref.offset), ("amplitude", abs(ref.offset) + abs(ref.amplitude))]


def _power_problem(field: str, level: float) -> InitErrorDetails:
    message = (
        "would drive the motor at a power of {level}: in open loop the input u is the "
        "reference, and the motor's power lies between -{limit} and {limit}"
    )
    context = {"level": f"{level:g}", "limit": MOTOR_POWER_MAX}
    return InitErrorDetails(
        type=PydanticCustomError("power_out_of_range", message, context),
        loc=("reference", field),
        input=level,
    )


class RunCreate(_Strict):
    """An experiment to queue. ``station_id`` null means any idle station.

    ``simulate`` runs it on the station's simulated twin instead (its calibrated model on the
    server's simulator; any station's when ``station_id`` is null): it never occupies the
    station, and every export labels it.

    In open loop the reference is the motor power: it must stay within ±100 over the run (a
    422 names the reference field that leaves it), instead of being clipped without a word.
    """

    station_id: Id | None = None
    simulate: bool = False
    team_id: Id | None = None
    label: Text = Field(default="", max_length=200)
    ts_ms: int = Field(ge=1, le=1000, description="sample period, whole milliseconds")
    duration_s: float = Field(gt=0, allow_inf_nan=False, description="run length in seconds")
    reference: Reference
    controller: Controller
    limits: LimitsIn = Field(default_factory=LimitsIn)

    @model_validator(mode="after")
    def _open_loop_power_in_range(self) -> RunCreate:
        if not isinstance(self.controller, OpenLoop):
            return self
        levels = _power_levels(self.reference, self.duration_s)
        problems = {f: lvl for f, lvl in levels if abs(lvl) > MOTOR_POWER_MAX}
        if problems:
            details = [_power_problem(f, lvl) for f, lvl in problems.items()]
            raise ValidationError.from_exception_data(type(self).__name__, details)
        return self


class TwinRead(BaseModel):
    """The model a simulated-twin run executes: the station's baseline, or the paper's model
    (``calibration_id`` null) when the station has none. ``label`` is what exports say."""

    station_id: int
    station_name: str
    calibration_id: int | None
    k: float
    zeta: float
    wn_rad_s: float
    label: str


class RunRead(BaseModel):
    """A run as a client sees it."""

    id: int
    status: str
    status_reason: str | None
    label: str
    station_id: int | None
    requested_station_id: int | None
    team_id: int | None
    simulated: bool | None
    purpose: str = Field(
        default="experiment", description="experiment, or the server's calibration / health run"
    )
    twin_of_station_id: int | None = Field(
        default=None, description="set for a run on that station's simulated twin"
    )
    twin: TwinRead | None = None
    ts_ms: int
    duration_s: float
    reference: dict[str, Any]
    controller: dict[str, Any] = Field(description="the controller as submitted (the design)")
    compiled_controller: dict[str, Any] = Field(
        description="the universal-form matrices the station executes (A, B, C, D, E, x0)"
    )
    limits: dict[str, Any]
    n_samples: int
    queue_position: int | None = Field(
        default=None, description="1 = dispatched next; null unless queued"
    )
    eta: datetime | None = Field(
        default=None,
        description="estimated start (UTC) under the queue policy; null when no station in "
        "service can take the run, or when it is not queued",
    )
    estimated_start_at: datetime | None = Field(default=None, description="the same as eta")
    created_at: datetime
    assigned_at: datetime | None
    started_at: datetime | None
    finished_at: datetime | None
