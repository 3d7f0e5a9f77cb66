"""API shapes of a plant and of the design controllers a run can carry (``pid``, ``state_space``).

They live apart from :mod:`app.labs.schemas` because :mod:`app.runs.schemas` needs them for
``POST /api/v1/runs`` while the labs' own request shapes reuse the runs' reference and limits.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

from app.labs.pid import PidGains
from app.labs.plant import PlantModel
from app.labs.statespace import MIN_DECAY_RAD_S

Gain = Annotated[float, Field(allow_inf_nan=False, ge=-1e6, le=1e6)]
EstimatorName = Literal["prediction", "current"]
PlantSource = Literal["request", "team", "paper"]
"""Where a computation's plant came from: the request, the team's saved model, the paper."""


class Strict(BaseModel):
    """Unknown fields and non-finite numbers are refused (422 naming the field)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class PlantIn(Strict):
    """Paper eq. 1, G(s) = k·ωn²/(s·(s² + 2ζωn s + ωn²)), behind an optional input dead zone."""

    k: float = Field(ge=1e-3, le=1e3, description="gain [°/(s·power unit)]; the paper: 8.34")
    zeta: float = Field(ge=0, le=20, description="damping ratio ζ [-]; the paper: 1")
    wn_rad_s: float = Field(ge=1e-2, le=2e3, description="natural frequency ωn [rad/s]; 40")
    deadzone: float = Field(default=0.0, ge=0, le=100, description="input dead zone [units]")

    def to_model(self) -> PlantModel:
        """The plant as the labs' computations take it."""
        return PlantModel(self.k, self.zeta, self.wn_rad_s, self.deadzone)


class PidGainsIn(Strict):
    """C = kp + ki/s + kd·N·s/(s + N) on e = r − y [deg], Tustin when discrete."""

    kp: Gain = Field(description="proportional gain [power unit/deg]")
    ki: Gain = Field(default=0.0, description="integral gain [power unit/(deg·s)]")
    kd: Gain = Field(default=0.0, description="derivative gain [power unit·s/deg]")
    filter_rad_s: float | None = Field(
        default=None,
        gt=0,
        le=1e6,
        description="derivative filter N [rad/s]; null: ideal when continuous, 1/Ts when discrete",
    )

    def gains(self) -> PidGains:
        """The gains as the labs' computations take them."""
        return PidGains(self.kp, self.ki, self.kd, self.filter_rad_s)


_SLOWEST = f"; p and ζ̄·ω̄n at least {MIN_DECAY_RAD_S} (poles slower never settle in a run)"


class PoleChoiceIn(Strict):
    """Paper eq. 3 poles, s = −p and −ζ̄ω̄n ± jω̄n√(1 − ζ̄²), and the estimator γ times faster."""

    zeta_cl: float = Field(gt=0, le=1, description="damping ζ̄ of the dominant pair [-]")
    wn_cl_rad_s: float = Field(
        gt=0, le=1e5, description=f"ω̄n of the dominant pair [rad/s]{_SLOWEST}"
    )
    p: float = Field(gt=0, le=1e5, description=f"the real pole is at s = −p [rad/s]{_SLOWEST}")
    gamma: float | None = Field(
        default=None,
        gt=0,
        le=1e3,
        description="estimator s-poles = controller s-poles × γ; required for state feedback",
    )
    estimator: EstimatorName = Field(default="prediction", description="estimator form")
    output_feedback_only: bool = Field(
        default=False, description="K = 0: u = kp·(r − y) with eq. 6's kp, no estimator"
    )


class PidControllerIn(PidGainsIn):
    """A Lab 2 design as a run's controller: the discrete Tustin PID at the run's ``ts_ms``."""

    kind: Literal["pid"]


class StateSpaceControllerIn(PoleChoiceIn):
    """A Lab 3 design as a run's controller: eq. 6 at the run's ``ts_ms`` with its estimator.

    ``plant`` null: the team's saved model, else the paper's (the stored run records which).
    """

    kind: Literal["state_space"]
    plant: PlantIn | None = None
