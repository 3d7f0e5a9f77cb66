"""Identifiability advice for the Lab 1 fits: ωn three ways, ζ against ωn, the friction model.

A fit can be precise and still wrong: on a motor with friction the linear model's ζ and ωn
trade off against each other (the data fix mainly the lag 2ζ/ωn), and the three ways to ωn a
student meets in Lab 1 (the free fit, the fit with ζ = 1, 2/lag of the ramp asymptote) then
disagree by far more than any σ. These warnings say so, with the figures.
"""

from __future__ import annotations

from dataclasses import dataclass

from app.labs.errors import LabWarning
from app.labs.fit_friction import FrictionFit
from app.labs.plant import PlantModel
from app.labs.run_data import LabRun

METHODS_TOLERANCE = 0.10  # relative spread of the ωn methods beyond which they disagree
TRADE_OFF = 0.9  # |correlation| of ζ and ωn beyond which they trade off


@dataclass(frozen=True)
class WnMethods:
    """ωn [rad/s] three ways: the fit with ζ free, the fit with ζ = 1 (friction model: the
    friction fit), 2/lag of the ramp asymptote; None where not available."""

    free_fit: float | None
    zeta_fixed: float | None
    lag: float | None

    def spread(self) -> float | None:
        """(largest − smallest)/smallest of the available values, None with fewer than 2."""
        values = [v for v in (self.free_fit, self.zeta_fixed, self.lag) if v is not None]
        if len(values) < 2:
            return None
        return max(values) / min(values) - 1.0


def identifiability(
    methods: WnMethods, correlation: float | None, model: PlantModel
) -> list[LabWarning]:
    """Warnings when the ωn methods disagree by more than 10 % or ζ and ωn trade off."""
    warnings = []
    spread = methods.spread()
    if spread is not None and spread > METHODS_TOLERANCE:
        named = [
            f"{name} {value:.1f}"
            for name, value in (
                ("free fit", methods.free_fit),
                ("ζ = 1", methods.zeta_fixed),
                ("2/lag", methods.lag),
            )
            if value is not None
        ]
        warnings.append(
            LabWarning(
                "wn_methods_disagree",
                f"The ways to ωn disagree by {spread * 100:.0f} % ({', '.join(named)} rad/s): "
                "the run does not determine ωn that well. On a motor, friction biases the "
                "linear fits and the lag; the fit with friction is the one to trust.",
            )
        )
    if correlation is not None and abs(correlation) > TRADE_OFF:
        lag_ms = 2000.0 * model.zeta / model.wn_rad_s
        warnings.append(
            LabWarning(
                "zeta_wn_trade_off",
                f"ζ and ωn trade off (correlation {correlation:+.2f}): the run fixes the lag "
                f"2ζ/ωn = {lag_ms:.1f} ms better than either. Fix ζ (e.g. ζ = 1) to read ωn "
                "from the lag.",
            )
        )
    return warnings


def friction_advice(fit: FrictionFit, run: LabRun, breakaway_at_bound: bool) -> list[LabWarning]:
    """What the friction model's k and levels mean next to the area method's k."""
    k, coulomb, breakaway = fit.k, fit.coulomb, fit.breakaway
    height = float(max(abs(run.u.max()), abs(run.u.min())))
    seen = k * (height - coulomb) / height
    zeta = (
        f"ζ = {fit.zeta:.3g} fitted (ζ ≥ 1: two real lags)"
        if fit.zeta_free
        else f"ζ held at {fit.zeta:.3g}"
    )
    warnings = [
        LabWarning(
            "friction_model",
            f"Fitted with Coulomb friction of {coulomb:.2f} units (the dead zone it implies), "
            f"a gear ripple of ±{fit.ripple:.2f} units every 48° and {zeta}: "
            f"k = {k:.2f} is the motor's linear gain; at {height:g} "
            f"units friction leaves k·(A − c)/A = {seen:.2f}, what the area method measures.",
        )
    ]
    if breakaway_at_bound:
        warnings.append(
            LabWarning(
                "breakaway_not_identified",
                f"The breakaway level came out equal to the Coulomb level ({breakaway:.2f}): "
                "this run does not determine it (its σ is not given).",
            )
        )
    return warnings
