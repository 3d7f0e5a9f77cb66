"""Lab 3 estimator: gains of the prediction and current estimators for a discrete design.

"γ times faster": the estimator's s-poles are the controller's desired s-poles times γ, mapped
with z = e^(s·Ts) (never the z-poles times γ). Gains by Ackermann on the dual system:
L = acker(Φᵀ, Hᵀ, poles)ᵀ.

- Prediction estimator (the default): x̂⁺ = Φx̂ + Γu + Lp·(y − Hx̂).
- Current estimator: x̂ = x̄ + Lc·(y − Hx̄), x̄⁺ = Φx̂ + Γu, with Lp = Φ·Lc (same error poles).

The paper does not say which it used; both are offered. Either must be fed the saturated u
that the motor received (the universal controller's E does that). At Ts = 0.01, γ = 10 puts the
complex estimator poles beyond Nyquist (|Im s| = 346 > π/Ts = 314): the z-poles are valid but
nearly deadbeat, and the 1° encoder steps turn into heavy chatter of u. A warning says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from app.labs import validate
from app.labs.errors import LabInputError, LabWarning
from app.labs.statespace import DiscreteDesign, acker
from app.labs.validate import ComplexArray, FloatArray

EstimatorForm = Literal["prediction", "current"]


@dataclass(frozen=True)
class Estimator:
    """Estimator of ``form`` for speed-up ``gamma``: poles and both gains Lp, Lc (3×1)."""

    form: EstimatorForm
    gamma: float
    s_poles: ComplexArray
    z_poles: ComplexArray
    Lp: FloatArray
    Lc: FloatArray
    warnings: tuple[LabWarning, ...]
    L: FloatArray = field(init=False, repr=False)
    """The gain of the chosen form (Lp or Lc)."""

    def __post_init__(self) -> None:
        """Select ``L`` by ``form``."""
        object.__setattr__(self, "L", self.Lp if self.form == "prediction" else self.Lc)


def design_estimator(
    design: DiscreteDesign, *, gamma: float, form: EstimatorForm = "prediction"
) -> Estimator:
    """Estimator poles γ times faster than ``design``'s in the s-plane, and its gains.

    Raises ``LabInputError``: ``gamma`` not positive and finite, an unknown ``form``, or an
    unobservable model (field ``poles``).
    """
    speed_up = validate.positive("gamma", gamma)
    if form not in ("prediction", "current"):
        raise LabInputError("form", "must be 'prediction' or 'current'")
    plant = design.plant
    s_poles = design.poles.s_poles() * speed_up
    z_poles = np.exp(s_poles * plant.ts_s)
    try:
        lp = acker(plant.Phi.T, plant.H.T, z_poles).T
    except LabInputError as err:
        reason = (
            "cannot be placed at this sample period: the model is not observable from y there "
            "(singular matrix); choose a shorter Ts"
        )
        raise LabInputError("poles", reason) from err
    phi = plant.Phi
    if abs(np.linalg.det(phi)) < 1e-300:
        raise LabInputError("ts_ms", "Φ is singular: the current estimator is undefined")
    lc = validate.floats(np.linalg.solve(phi, lp))
    advice = aliasing_advice(s_poles, plant.ts_s, gamma=speed_up)
    return Estimator(form, speed_up, s_poles, z_poles, lp, lc, advice)


def aliasing_advice(s_poles: ComplexArray, ts_s: float, *, gamma: float) -> tuple[LabWarning, ...]:
    """A warning when a pole's |Im s| exceeds π/Ts: it aliases, the z-pole is nearly deadbeat.

    The sentence says why it is expected: the estimator poles are the controller's times
    ``gamma``, as in the paper's experiment (a) (γ = 10 at Ts = 10 ms).
    """
    nyquist = math.pi / ts_s
    fastest = float(np.max(np.abs(s_poles.imag)))
    if fastest <= nyquist:
        return ()
    why = (
        f" Expected with a fast estimator: its poles are the controller's times γ = {gamma:.4g}, "
        "and the paper's experiment (a) uses exactly this (γ = 10 at Ts = 10 ms) to show what "
        "it does."
    )
    return (
        LabWarning(
            "estimator_beyond_nyquist",
            f"The estimator poles have |Im s| = {fastest:.0f} rad/s > π/Ts = {nyquist:.0f} "
            f"rad/s: beyond Nyquist.{why} The z-poles are valid but nearly deadbeat, and the 1° "
            "encoder steps will make u chatter. For a quieter u, lower γ (experiment (b): "
            "0.84) or the sample period.",
        ),
    )
