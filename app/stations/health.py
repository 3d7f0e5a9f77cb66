"""Judging a station's pulse test against its baseline (pure numerics, no database).

A calibration fits the Lab 1 models to the standard pulse run (the linear eq. 1, and the fit
with Coulomb friction the Lab 1 page makes by default); a health check repeats a short
pulse test and compares two figures with the baseline: the fitted gain k, and the angle reached
at the end against the baseline model's prediction for the same input. A connectivity check
alone would miss a motor that is unplugged or blocked while the brick still answers; these
figures do not (no motion at all is reported as such, before any fit).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.labs.errors import LabInputError
from app.labs.fit import fit_model
from app.labs.model_sim import simulate_model
from app.labs.plant import PlantModel
from app.labs.validate import FloatArray

MIN_MOTION_DEG = 10.0
"""A 20-unit pulse turns a working motor by hundreds of degrees; less than this is no motion."""


class PulseTestFailed(Exception):
    """The pulse test cannot be used: no motion, or the fit failed; ``str()`` says why."""


@dataclass(frozen=True)
class Fitted:
    """A pulse test's fitted model and RMS residual [deg]; with friction, the model's dead
    zone is the Coulomb level and its k the linear core's."""

    model: PlantModel
    residual_rms_deg: float


@dataclass(frozen=True)
class Verdict:
    """A health check's outcome: ``ok`` and a one-line ``detail`` naming the figures."""

    ok: bool
    detail: str


def fit_pulse_test(
    u: FloatArray,
    y_deg: FloatArray,
    ts_ms: int,
    *,
    zeta: float | None = None,
    friction: bool = False,
) -> Fitted:
    """The Lab 1 fit of a pulse test (``zeta`` given: ζ fixed; ``friction``: the model with
    Coulomb friction, the Lab 1 page's default for motor runs); raises ``PulseTestFailed`` for
    no motion or a failed fit."""
    moved = float(np.max(y_deg) - np.min(y_deg)) if len(y_deg) else 0.0
    if moved < MIN_MOTION_DEG:
        raise PulseTestFailed(
            f"no motion: the encoder moved {moved:.0f}° during the pulse test "
            "(motor unplugged or blocked?)"
        )
    try:
        result = fit_model(u=u, y_deg=y_deg, ts_ms=ts_ms, zeta=zeta, friction=friction)
    except (LabInputError, ValueError, ArithmeticError) as err:
        raise PulseTestFailed(f"the fit failed: {err}") from err
    return Fitted(result.model, result.residual_rms_deg)


def judge(
    *, baseline: PlantModel, u: FloatArray, y_deg: FloatArray, ts_ms: int, tolerance: float
) -> Verdict:
    """Compare a health test (``u``, ``y_deg`` every ``ts_ms``) with ``baseline``.

    Fails when the fitted gain or the final angle differs from the baseline's by more than
    ``tolerance`` (relative, e.g. 0.25), or when the motor did not move. ζ is fixed at the
    baseline's: a short test determines the gain well, ζ and ωn apart less so.
    """
    try:
        fitted = fit_pulse_test(u, y_deg, ts_ms, zeta=baseline.zeta)
    except PulseTestFailed as err:
        return Verdict(False, f"health check: {err}")
    k, k0 = fitted.model.k, baseline.k
    final = float(y_deg[-1] - y_deg[0])
    predicted = float(simulate_model(u, ts_ms / 1000.0, baseline)[-1])
    gain_drift = k / k0 - 1.0
    angle_drift = final / predicted - 1.0 if predicted else float("inf")
    percent = f"{tolerance * 100:.0f} %"
    if abs(gain_drift) > tolerance:
        return Verdict(
            False, f"health check: gain {k:.2f} °/(s·unit) vs baseline {k0:.2f}, beyond {percent}"
        )
    if abs(angle_drift) > tolerance:
        return Verdict(
            False,
            f"health check: final angle {final:.0f}° vs {predicted:.0f}° predicted by the "
            f"baseline, beyond {percent}",
        )
    return Verdict(
        True,
        f"gain {k:.2f} °/(s·unit) vs baseline {k0:.2f} ({gain_drift * 100:+.1f} %), "
        f"final angle {final:.0f}° vs {predicted:.0f}° predicted ({angle_drift * 100:+.1f} %)",
    )
