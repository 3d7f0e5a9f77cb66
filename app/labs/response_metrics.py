"""Time-domain facts of the motor's speed response, a standard second-order step.

The speed of paper eq. 1 answers a power step like ωn²/(s² + 2ζωn s + ωn²); at ζ = 1 that is
1 − (1 + ωn t)·e^(−ωn t), with a 10–90 % rise time of 3.358/ωn and a 1 % settling time of
6.638/ωn. The textbook ts = 4.6/(ζωn) and Mp = exp(−πζ/√(1−ζ²)) describe the envelope of an
underdamped response and do not apply near ζ = 1: :func:`formula_advice` says so with numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from app.labs import validate
from app.labs.errors import LabWarning
from app.labs.validate import FloatArray

SETTLING_BAND = 0.01
TEXTBOOK_SETTLING = 4.6  # ts = 4.6/(ζωn): the 1 % envelope of an underdamped response
FORMULA_ZETA_LIMIT = 0.9
CRITICAL_TOL = 1e-9


@dataclass(frozen=True)
class SpeedMetrics:
    """10–90 % rise time [s], 1 % settling time [s] and overshoot [%] of the speed step."""

    rise_s: float
    settling_s: float
    overshoot_pct: float


def unit_step(zeta: float, wn_rad_s: float, t_s: float) -> float:
    """Step response of ωn²/(s² + 2ζωn s + ωn²) at ``t_s`` [s] ≥ 0, closed form."""
    return float(_step(zeta, np.array([wn_rad_s * t_s]))[0])


def _step(zeta: float, x: FloatArray) -> FloatArray:
    """Unit step response at the normalized times ``x`` = ωn·t (vectorized)."""
    if abs(zeta - 1.0) < CRITICAL_TOL:
        return validate.floats(1.0 - (1.0 + x) * np.exp(-x))
    if zeta < 1.0:
        root = math.sqrt(1.0 - zeta**2)
        phase = root * x
        decay = np.exp(-zeta * x)
        return validate.floats(1.0 - decay * (np.cos(phase) + zeta / root * np.sin(phase)))
    root = math.sqrt(zeta**2 - 1.0)
    s1, s2 = -zeta + root, -zeta - root  # in units of ωn
    return validate.floats(1.0 - (s2 * np.exp(s1 * x) - s1 * np.exp(s2 * x)) / (s2 - s1))


def speed_metrics(zeta: float, wn_rad_s: float) -> SpeedMetrics:
    """Rise, settling and overshoot of the speed step for ``zeta`` > 0, ``wn_rad_s`` > 0."""
    z = validate.positive("zeta", zeta)
    wn = validate.positive("wn_rad_s", wn_rad_s)
    peak_x = math.pi / math.sqrt(1.0 - z**2) if z < 1.0 else 60.0 / z + 60.0 * z
    rise_x = _crossing(z, 0.9, peak_x) - _crossing(z, 0.1, peak_x)
    overshoot = 100.0 * math.exp(-math.pi * z / math.sqrt(1.0 - z**2)) if z < 1.0 else 0.0
    return SpeedMetrics(rise_x / wn, _settling_x(z) / wn, overshoot)


def _crossing(zeta: float, level: float, upper_x: float) -> float:
    return float(brentq(lambda x: unit_step(zeta, 1.0, x) - level, 0.0, upper_x, xtol=1e-14))


def _settling_x(zeta: float) -> float:
    if zeta >= 1.0:
        return _crossing(zeta, 1.0 - SETTLING_BAND, 60.0 / zeta + 60.0 * zeta)
    envelope_x = math.log(1.0 / (SETTLING_BAND * math.sqrt(1.0 - zeta**2))) / zeta
    grid = np.linspace(0.0, envelope_x, 20_001)
    last = int(np.flatnonzero(np.abs(_step(zeta, grid) - 1.0) > SETTLING_BAND)[-1])
    x0, x1 = grid[last], grid[last + 1]
    target = 1.0 + SETTLING_BAND if unit_step(zeta, 1.0, x0) > 1.0 else 1.0 - SETTLING_BAND
    return float(brentq(lambda x: unit_step(zeta, 1.0, x) - target, x0, x1, xtol=1e-14))


def formula_advice(zeta: float, wn_rad_s: float) -> list[LabWarning]:
    """A warning when ts = 4.6/(ζωn) and the Mp formula would mislead (ζ ≥ 0.9), with numbers.

    At ζ = 1, ωn = 40 the speed settles (1 %) in 0.166 s, and 4.6/(ζ·ts) gives ωn ≈ 27.7.
    """
    if zeta < FORMULA_ZETA_LIMIT:
        return []
    metrics = speed_metrics(zeta, wn_rad_s)
    wrong_wn = TEXTBOOK_SETTLING / (zeta * metrics.settling_s)
    mp = "is undefined (division by zero)" if zeta >= 1.0 else "predicts a negligible overshoot"
    message = (
        f"ts = 4.6/(ζωn) and Mp = exp(−πζ/√(1−ζ²)) describe an underdamped response; at "
        f"ζ = {zeta:.3g} they do not apply. The speed settles to 1 % in "
        f"{metrics.settling_s:.4g} s = {metrics.settling_s * wn_rad_s:.4g}/ωn (10–90 % rise "
        f"{metrics.rise_s * wn_rad_s:.4g}/ωn); solving ts = 4.6/(ζωn) with that time would "
        f"give ωn ≈ {wrong_wn:.3g} rad/s instead of {wn_rad_s:.3g}, and the Mp formula {mp}."
    )
    return [LabWarning("settling_formula_not_applicable", message)]
