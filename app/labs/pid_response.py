"""Lab 2 responses: ramp tracking of the PID loop (Fig. 5), continuous against discrete.

Steady state for r = R·t: with a P or PD controller e_ss / R = 1/(k·kp) [s] (the loop is type
1: 1.19904 s for kp = 0.1, 0.23981 s for kp = 0.5 with k = 8.34); any integral action makes it
0. Both hold only for a stable loop, and equally for the zoh-discretized loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import control
import numpy as np
import scipy.signal

from app.labs import validate
from app.labs.critical import Stability, stability
from app.labs.errors import LabInputError
from app.labs.pid import PidGains, closed_loop_tf, loop_polys
from app.labs.plant import PlantModel
from app.labs.validate import FloatArray, polyadd

MAX_SAMPLES = 200_000
DIVERGED = 1e12  # deg; samples beyond are reported as NaN (an unstable loop)


@dataclass(frozen=True)
class RampResponse:
    """One design's response to r = R·t at t = k·Ts: continuous and zoh-discrete loops [deg]."""

    gains: PidGains
    t_s: FloatArray
    r: FloatArray
    y_continuous: FloatArray
    y_discrete: FloatArray
    continuous: Stability
    discrete: Stability
    error_per_slope_s: float | None


def ramp_error_per_slope(
    model: PlantModel, gains: PidGains, ts_ms: int | None = None
) -> float | None:
    """e_ss / R [s] for a ramp of slope R; None when the loop is unstable."""
    if not stability(model, gains, ts_ms).stable:
        return None
    if gains.ki != 0.0:
        return 0.0
    if gains.kp == 0.0:
        return None
    return 1.0 / (model.k * gains.kp)


def ramp_responses(
    model: PlantModel,
    designs: Sequence[PidGains],
    *,
    slope_per_s: float,
    duration_s: float,
    ts_ms: int,
) -> list[RampResponse]:
    """Ramp responses of every design, the continuous loop and the discrete one (zoh plant,
    Tustin PID) side by side; diverging samples (|y| > 1e12°) become NaN."""
    slope = validate.finite("slope_per_s", slope_per_s)
    period_ms = validate.ts_ms(ts_ms)
    n = round(validate.positive("duration_s", duration_s) * 1000.0 / period_ms) + 1
    if n > MAX_SAMPLES:
        raise LabInputError("duration_s", f"gives more than {MAX_SAMPLES} samples")
    if not designs:
        raise LabInputError("designs", "must hold at least one design")
    t = validate.floats(np.arange(n) * (period_ms / 1000.0))
    r = slope * t
    return [_response(model, gains, t, r, period_ms) for gains in designs]


def _response(
    model: PlantModel, gains: PidGains, t: FloatArray, r: FloatArray, ts_ms: int
) -> RampResponse:
    with np.errstate(all="ignore"):
        # A ramp is linear between samples, so forced_response's interpolation is exact here.
        continuous = control.forced_response(closed_loop_tf(model, gains), t, r)
        y_c = np.asarray(continuous.outputs, dtype=np.float64)
        num, den = loop_polys(model, gains, ts_ms)
        closed_den = polyadd(den, num)
        num = np.pad(num, (len(closed_den) - len(num), 0))
        y_d = np.asarray(scipy.signal.lfilter(num, closed_den, r), dtype=np.float64)
    return RampResponse(
        gains,
        t,
        r,
        _bounded(y_c),
        _bounded(y_d),
        stability(model, gains),
        stability(model, gains, ts_ms),
        ramp_error_per_slope(model, gains),
    )


def _bounded(y: FloatArray) -> FloatArray:
    out = y.copy()
    out[~np.isfinite(out) | (np.abs(out) > DIVERGED)] = np.nan
    return out
