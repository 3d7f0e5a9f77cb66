"""Labs API shapes: designs (Lab 2 PID, Lab 3 state space) and simulations.

Every float in a response is finite: JSON has no NaN or infinity, so an infinite margin or a
deadbeat pole's s-plane image is ``null`` and a warning says why. Complex numbers are
``[re, im]`` pairs. Matrices are lists of rows. Time series hold at most ``MAX_POINTS``
samples: longer ones are decimated (every ``stride``-th sample, ``n_samples`` before).
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

from app.core.inputs import Id
from app.labs.controller_schemas import PidGainsIn, PlantIn, PlantSource, PoleChoiceIn, Strict
from app.runs.schemas import LimitsIn, Reference, RunCreate

MAX_COMPARE = 10
PidOmittable = Literal["root_locus", "bode", "compare.continuous"]
PID_OMITTABLE: tuple[PidOmittable, ...] = ("root_locus", "bode", "compare.continuous")
Pair = list[float | None]
"""A complex number as ``[re, im]``; ``null`` for a part that is not finite."""
Matrix = list[list[float]]
PredictionModel = Literal["linear", "faithful"]


class WarningOut(BaseModel):
    """Advice for the student: a machine ``code`` and a sentence."""

    code: str
    message: str


class PlantOut(BaseModel):
    """The plant a computation used; ``source``: the request, the team's model, the paper's."""

    k: float
    zeta: float
    wn_rad_s: float
    deadzone: float
    source: PlantSource
    team_model_id: int | None = None


class SaturationOut(BaseModel):
    """How much of a prediction sits at the power limit, and the largest linear step.

    ``share_at_limit``: the share of the samples with |u| ≥ ``u_max`` (continuous: where the
    linear u would be clipped on a station); ``largest_linear_step`` [°]: the largest reference
    step whose linear response keeps |u| below ``u_max`` (null: unstable loop, or unknown u);
    ``reference_step`` [°]: the reference's largest jump. A ``saturation`` warning says when the
    limit hides the designed response."""

    u_max: float
    samples_at_limit: int
    share_at_limit: float
    largest_linear_step: float | None
    reference_step: float


class PredictionOut(BaseModel):
    """A predicted response: columns ``t_s, r, y_deg, u`` as in a run's data.

    ``model``: ``linear`` (the model plant: exact zero-order hold, encoder truncation, power
    saturated), ``faithful`` (the simulated NXT motor, ``seed`` its station spread) or
    ``continuous`` (the continuous-time linear loop: no sampling, saturation or quantization;
    ``u`` null for an improper controller). ``outcome``/``reason`` as a station reports them.
    """

    model: Literal["linear", "faithful", "continuous"]
    seed: int | None = None
    outcome: str
    reason: str | None
    t_s: list[float]
    r: list[float]
    y_deg: list[float]
    u: list[float] | None
    n_samples: int = Field(description="samples before decimation")
    stride: int = Field(description="every stride-th sample is returned (1: all of them)")
    saturation: SaturationOut | None = Field(
        default=None, description="samples at the power limit and the largest linear step"
    )


class MarginsOut(BaseModel):
    """Gain margin (the factor by which the loop gain may grow, and in dB) and phase margin
    [deg] with their crossover frequencies [rad/s], from the loop's frequency response;
    ``null`` when infinite or absent, and all ``null`` when the closed loop is unstable
    (margins describe a stable loop): a warning says which."""

    gain_margin: float | None
    gain_margin_db: float | None
    gm_omega_rad_s: float | None
    phase_margin_deg: float | None
    pm_omega_rad_s: float | None


class RootLocusOut(BaseModel):
    """Closed-loop poles ``loci[i]`` (s- or z-plane) for ``gains[i]`` of the gain ``vary``."""

    vary: str
    plane: Literal["s", "z"]
    gains: list[float]
    loci: list[list[Pair]]
    open_loop_poles: list[Pair]
    zeros: list[Pair]


class BodeOut(BaseModel):
    """|L| and its unwrapped phase on ``omega_rad_s`` (up to π/Ts for a discrete loop)."""

    omega_rad_s: list[float]
    magnitude: list[float | None]
    magnitude_db: list[float | None]
    phase_deg: list[float | None]


class _PredictionIn(Strict):
    """What the predicted response runs: reference, duration, limits, plant model."""

    reference: Reference | None = Field(default=None, description="as in runs")
    duration_s: float = Field(default=5.0, gt=0, description="predicted duration [s]")
    limits: LimitsIn = Field(default_factory=LimitsIn)
    model: PredictionModel = Field(default="linear", description="plant of the prediction")
    seed: int | None = Field(default=None, ge=0, le=2**31 - 1, description="faithful spread")


class PidDesignIn(PidGainsIn, _PredictionIn):
    """A Lab 2 design. ``ts_ms`` null: the continuous loop only (no station controller).

    ``plant`` null: the team's saved model, else the paper's. Reference default: a ramp of
    90 °/s (Fig. 5). ``compare``: more gains, each predicted the same way (Fig. 5);
    ``compare_continuous``: the continuous loop's facts and response alongside (effect of Ts),
    for the design and for each compared set (``compare.continuous``) unless ``omit`` names it.
    """

    plant: PlantIn | None = None
    team_id: Id | None = None
    ts_ms: int | None = Field(default=10, ge=1, le=1000, description="whole ms; null: continuous")
    plant_method: Literal["zoh", "tustin"] = Field(
        default="zoh", description="plant discretization of the analysis (tustin: to see why not)"
    )
    compare: list[PidGainsIn] = Field(default_factory=list, max_length=MAX_COMPARE)
    compare_continuous: bool = False
    omit: list[PidOmittable] = Field(
        default_factory=list,
        max_length=len(PID_OMITTABLE),
        description="parts of the reply a client does not draw, left out (null) and not computed: "
        "the Lab 2 page omits all three, which keeps its load small",
    )


class StabilityOut(BaseModel):
    """The loop's verdict, its poles and its critical gains."""

    stable: bool
    verdict: str
    closed_loop_poles: list[Pair]
    pole_plane: Literal["s", "z"]
    slowest_pole_s: Pair = Field(description="the slowest pole as an s-plane value [rad/s]")
    kp_critical: float | None
    kp_stable_min: float | None = Field(
        None, description="with ki > 0 the loop is unstable below this kp (null: no lower bound)"
    )
    kp_critical_omega_rad_s: float | None
    kp_critical_reason: str | None
    ki_critical: float | None = Field(description="critical ki at this kp")
    ki_critical_omega_rad_s: float | None
    ki_critical_reason: str | None
    ramp_error_per_slope: float | None = Field(
        description="e_ss/R [s] for r = R·t; null when unstable or without kp"
    )


class ContinuousOut(StabilityOut, MarginsOut):
    """The same gains in continuous time (``compare_continuous``)."""

    prediction: PredictionOut


class CompareOut(BaseModel):
    """One more design of ``compare``: its verdict and predicted response."""

    kp: float
    ki: float
    kd: float
    filter_rad_s: float | None
    stable: bool
    ramp_error_per_slope: float | None
    prediction: PredictionOut
    continuous: PredictionOut | None = None


class PidDesignOut(StabilityOut, MarginsOut):
    """A Lab 2 design's facts, its compiled controller and its predicted responses."""

    plant: PlantOut
    ts_ms: int | None
    plant_method: str
    kp: float
    ki: float
    kd: float
    filter_rad_s: float | None = Field(description="the derivative filter N in use [rad/s]")
    controller: dict[str, Any] | None = Field(
        description='``{"kind": "lti", A, B, C, D, E, x0}``, ready for a run; null if continuous'
    )
    root_locus: RootLocusOut | None = Field(description="null when the request omits it")
    bode: BodeOut | None = Field(description="null when the request omits it")
    prediction: PredictionOut
    continuous: ContinuousOut | None = None
    compare: list[CompareOut] = Field(default_factory=list)
    warnings: list[WarningOut]
    notes: list[WarningOut] = Field(
        default_factory=list,
        description="how the design looks on the motor, which the linear prediction cannot show: "
        "limit_cycle (an unstable gain set saturates into a limit cycle that still follows the "
        "ramp on average), encoder_masks_ts (the 1° encoder hides most of the effect of Ts)",
    )


class StateSpaceDesignIn(PoleChoiceIn, _PredictionIn):
    """A Lab 3 design: eq. 6 at ``ts_ms``, or eq. 4 when ``ts_ms`` is null.

    ``plant`` null: the team's saved model, else the paper's. Reference default: a step of 90°.
    """

    plant: PlantIn | None = None
    team_id: Id | None = None
    ts_ms: int | None = Field(default=10, ge=1, le=1000, description="whole ms; null: eq. 4")


class StateSpaceDesignOut(MarginsOut):
    """A Lab 3 design. ``H`` is the output matrix of the design's model (b when discrete,
    [0, 0, kωn²] when continuous); ``F``, ``G``, ``H_continuous`` are always the paper's
    control-canonical realization. Discrete-only fields are null for eq. 4 and vice versa.
    Margins: of the loop cut at the measurement y with the estimator in it, in both: the
    compiled controller (discrete), the continuous estimator of the same poles (continuous;
    without an estimator the state is measured and its feedback stays closed). Step figures:
    the linear loop's unit step (discrete: at the samples); null when the loop is unstable."""

    plant: PlantOut
    ts_ms: int | None
    zeta_cl: float
    wn_cl_rad_s: float
    p: float
    gamma: float | None
    estimator: Literal["prediction", "current", "none"]
    output_feedback_only: bool
    F: Matrix
    G: Matrix
    H_continuous: Matrix
    H: Matrix
    alpha: list[float] | None
    a: list[float]
    b: list[float]
    Phi: Matrix | None
    Gamma: Matrix | None
    beta: list[float] | None
    K: Matrix
    kp: float
    k_total: Matrix = Field(description="K + kp·H: u = −k_total·x + kp·r")
    L: Matrix | None = Field(description="gain of the chosen estimator form (Lp or Lc)")
    Lp: Matrix | None
    Lc: Matrix | None
    desired_poles_s: list[Pair]
    desired_poles_z: list[Pair] | None
    estimator_poles_s: list[Pair] | None
    estimator_poles_z: list[Pair] | None
    closed_loop_poles: list[Pair] = Field(description="poles of the whole loop as compiled")
    pole_plane: Literal["s", "z"]
    stable: bool
    verdict: str
    overshoot_pct: float | None = Field(description="step overshoot of the linear loop [%]")
    rise_s: float | None = Field(description="10–90 % rise time of the linear loop's step [s]")
    settling_s: float | None = Field(description="1 % settling time of the linear step [s]")
    controller: dict[str, Any] | None
    prediction: PredictionOut
    warnings: list[WarningOut]


class SimulationIn(RunCreate):
    """A run as ``POST /api/v1/runs`` takes it, predicted instead of queued.

    ``plant`` (null: the team's model, else the paper's) is the simulated motor; a
    ``state_space`` controller is compiled exactly as a run would be (its own ``plant`` or the
    team's model). ``model``: ``faithful`` (default: the simulated NXT motor; ``seed`` its
    spread, or ``station_id`` for that station's twin) or ``linear`` (the model itself).
    """

    plant: PlantIn | None = None
    model: PredictionModel = "faithful"
    seed: int | None = Field(default=None, ge=0, le=2**31 - 1)


class SimulationOut(PredictionOut):
    """The prediction's columns and outcome, the plant and the compiled controller, advice."""

    plant: PlantOut
    controller: dict[str, Any]
    warnings: list[WarningOut]
