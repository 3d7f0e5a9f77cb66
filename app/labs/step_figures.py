"""Step-response figures of a stable linear closed loop r → y: overshoot, rise and settling.

The figures are those of the unit step, relative to the loop's final value y∞ (its DC gain):
overshoot (peak − y∞)/|y∞| [%] (0 when the response never exceeds y∞), the 10–90 % rise time
[s] and the 1 % settling time [s] (the last time |y − y∞| leaves 1 % of |y∞|).

A discrete loop is read at its samples, as a station logs it, with crossings interpolated
linearly between samples. A continuous loop is sampled exactly (a constant input makes the
zero-order hold exact) on a grid fine enough for its fastest pole, and every crossing
and the peak are then refined on the exact response y(t) = c·∫₀ᵗ e^(aτ)dτ·b. Either is
simulated over ``TIME_CONSTANTS`` of its slowest pole (at most ``MAX_HORIZON_S``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.optimize import brentq, minimize_scalar

from app.labs.response_metrics import SETTLING_BAND
from app.labs.validate import FloatArray

RISE_LOW, RISE_HIGH = 0.1, 0.9
TIME_CONSTANTS = 12.0
MAX_HORIZON_S = 1200.0
MIN_SAMPLES = 4001
SAMPLES_PER_PERIOD = 40
MAX_SAMPLES = 2_000_000


@dataclass(frozen=True)
class StepFigures:
    """Overshoot [%], 10–90 % rise time [s] and 1 % settling time [s] of the unit step."""

    overshoot_pct: float
    rise_s: float
    settling_s: float


def discrete_step_figures(
    a: FloatArray, b: FloatArray, c: FloatArray, d: float, ts_s: float
) -> StepFigures | None:
    """Figures of x⁺ = a·x + b·r, y = c·x + d·r at its samples (period ``ts_s`` [s]); None
    when the loop is not stable or its DC gain is 0."""
    poles = np.linalg.eigvals(a) if a.shape[0] else np.zeros(0)
    radius = float(np.max(np.abs(poles), initial=0.0))
    if radius >= 1.0:
        return None
    decay = -math.log(radius) / ts_s if radius > 0.0 else math.inf
    n = max(_samples(min(TIME_CONSTANTS / decay, MAX_HORIZON_S), ts_s), 4 * a.shape[0] + 10)
    y = step_samples(a, b, c, d, n)
    final = _final_value(a, b, c, d, discrete=True)
    if final is None:
        return None
    return _figures(y / final, ts_s, lambda t: _interpolated(y / final, ts_s, t))


def continuous_step_figures(a: FloatArray, b: FloatArray, c: FloatArray) -> StepFigures | None:
    """Figures of x' = a·x + b·r, y = c·x (exact); None when the loop is not stable or its DC
    gain is 0."""
    poles = np.linalg.eigvals(a)
    if poles.size == 0 or float(np.max(poles.real)) >= 0.0:
        return None
    horizon = min(TIME_CONSTANTS / float(np.min(-poles.real)), MAX_HORIZON_S)
    fastest = float(np.max(np.abs(poles)))
    n = min(
        max(MIN_SAMPLES, math.ceil(horizon * fastest / (2 * math.pi) * SAMPLES_PER_PERIOD)),
        MAX_SAMPLES,
    )
    h = horizon / (n - 1)
    dim = a.shape[0]
    block = np.zeros((dim + 1, dim + 1))
    block[:dim, :dim], block[:dim, dim:] = a, b
    step = scipy.linalg.expm(block * h)
    y = step_samples(step[:dim, :dim], step[:dim, dim:], c, 0.0, n)
    final = _final_value(a, b, c, 0.0, discrete=False)
    if final is None:
        return None

    def exact(t: float) -> float:
        return float((c @ scipy.linalg.expm(block * t)[:dim, dim:])[0, 0]) / final

    return _figures(y / final, h, exact, refine=True)


def step_samples(a: FloatArray, b: FloatArray, c: FloatArray, d: float, n: int) -> FloatArray:
    """y[0..n−1] of x⁺ = a·x + b, y = c·x + d from x = 0, in blocks of about √n samples
    (y[kM + j] = c·aʲ·x[kM] + Σᵢ₍ᵢ<ⱼ₎ c·aⁱ·b + d), so the Python loop runs about 2√n times."""
    dim = a.shape[0]
    if dim == 0:
        return np.full(n, d)
    m = min(n, math.isqrt(n) + 1)
    observe, free = np.empty((m, dim)), np.empty(m)
    power, total = np.eye(dim), np.zeros((dim, 1))
    for j in range(m):
        observe[j], free[j] = (c @ power)[0], float((c @ total)[0, 0]) + d
        power, total = a @ power, a @ total + b
    blocks = math.ceil(n / m)
    out = np.empty(blocks * m)
    x = np.zeros((dim, 1))
    for k in range(blocks):
        out[k * m : (k + 1) * m] = (observe @ x)[:, 0] + free
        x = power @ x + total
    return out[:n]


def _samples(horizon_s: float, h: float) -> int:
    return min(max(math.ceil(horizon_s / h) + 1, 2), MAX_SAMPLES)


def _final_value(
    a: FloatArray, b: FloatArray, c: FloatArray, d: float, *, discrete: bool
) -> float | None:
    dim = a.shape[0]
    if dim == 0:
        value = d
    else:
        m = (np.eye(dim) if discrete else np.zeros((dim, dim))) - a
        value = float((c @ np.linalg.solve(m, b))[0, 0]) + d
    return value if abs(value) > 1e-12 and math.isfinite(value) else None


def _interpolated(e: FloatArray, h: float, t: float) -> float:
    return float(np.interp(t / h, np.arange(e.size), e))


def _figures(
    e: FloatArray, h: float, value: Callable[[float], float], *, refine: bool = False
) -> StepFigures | None:
    """Figures of the normalized response ``e`` (samples every ``h`` s); crossings are refined
    on ``value(t)`` and, when ``refine``, the peak too."""
    outside = np.flatnonzero(np.abs(e - 1.0) > SETTLING_BAND)
    if outside.size and outside[-1] == e.size - 1:
        return None  # not settled within the horizon: no honest figure
    peak = float(np.max(e))
    if refine and peak > 1.0:
        i = int(np.argmax(e))
        lo, hi = max(i - 1, 0) * h, min(i + 1, e.size - 1) * h
        best = minimize_scalar(
            lambda t: -value(t), bounds=(lo, hi), method="bounded", options={"xatol": 1e-12}
        )
        peak = max(peak, -float(best.fun))
    rise = _first(e, h, RISE_HIGH, value) - _first(e, h, RISE_LOW, value)
    settling = 0.0
    if outside.size:
        last = int(outside[-1])
        target = 1.0 + SETTLING_BAND if e[last] > 1.0 else 1.0 - SETTLING_BAND
        settling = _root(value, target, last * h, (last + 1) * h)
    return StepFigures(max(0.0, peak - 1.0) * 100.0, rise, settling)


def _first(e: FloatArray, h: float, level: float, value: Callable[[float], float]) -> float:
    """The first time [s] the normalized response reaches ``level``."""
    i = int(np.argmax(e >= level))
    return 0.0 if i == 0 else _root(value, level, (i - 1) * h, i * h)


def _root(value: Callable[[float], float], level: float, lo: float, hi: float) -> float:
    f_lo, f_hi = value(lo) - level, value(hi) - level
    if f_lo == 0.0 or f_lo * f_hi > 0.0:
        return lo if abs(f_lo) <= abs(f_hi) else hi
    return float(brentq(lambda t: value(t) - level, lo, hi, xtol=1e-12))
