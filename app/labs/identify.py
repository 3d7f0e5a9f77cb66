"""Lab 1 by hand: the area method and the two-stage analytic estimate of the motor model.

Area method: a pulse of height A and width w turns the shaft by k·A·w once it has come to rest,
whatever ζ and ωn (the paper: k = 417/(2.5·20) = 8.34). With a dead zone d the angle is
k·(A − d)·w, so one pulse height gives k·(A − d)/A; two heights separate k from d.

Ramp asymptote: during a long pulse the angle follows k·v·(t − t_on − 2ζ/ωn); its lag 2ζ/ωn
(0.050 s for the paper's motor) gives ωn = 2/lag once ζ = 1 is assumed.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from app.labs import validate
from app.labs.errors import LabInputError, LabWarning
from app.labs.response_metrics import formula_advice
from app.labs.run_data import LabRun

MIN_REST_S = 0.25  # a pulse counts for the area method only if this much rest follows it
MIN_RAMP_SAMPLES = 5


def area_gain(angle_gained_deg: float, amplitude: float, width_s: float) -> float:
    """k [°/(s·power unit)] = angle gained [deg] / (amplitude [power units] · width [s])."""
    angle = validate.finite("angle_gained_deg", angle_gained_deg)
    height = validate.finite("amplitude", amplitude)
    if height == 0.0:
        raise LabInputError("amplitude", "must not be 0")
    return angle / (height * validate.positive("width_s", width_s))


@dataclass(frozen=True)
class PulseSegment:
    """A stretch of constant non-zero input: samples ``start``..``stop − 1``, height, and the
    index ``rest`` of the last sample before the input changes again (the motor at rest)."""

    start: int
    stop: int
    amplitude: float
    rest: int


@dataclass(frozen=True)
class AreaEstimate:
    """k [°/(s·unit)], dead zone [units] (None when it cannot be identified), the pulses used."""

    k: float
    deadzone: float | None
    pulses: tuple[PulseSegment, ...]
    warnings: tuple[LabWarning, ...]


@dataclass(frozen=True)
class AnalyticEstimate:
    """The two-stage estimate: k (and d) from the areas, ωn from the ramp lag with ζ = 1."""

    k: float
    zeta: float
    wn_rad_s: float
    deadzone: float | None
    lag_s: float
    warnings: tuple[LabWarning, ...]


def pulse_segments(run: LabRun) -> list[PulseSegment]:
    """Every maximal run of equal non-zero input samples, in order."""
    u = run.u
    edges = np.flatnonzero(np.diff(u)) + 1
    bounds = [0, *edges.tolist(), len(u)]
    segments = []
    for i, (start, stop) in enumerate(itertools.pairwise(bounds)):
        if u[start] == 0.0:
            continue
        after = bounds[i + 2] if i + 2 < len(bounds) else len(u)
        rest = after - 1 if stop < len(u) and u[stop] == 0.0 else stop - 1
        segments.append(PulseSegment(start, stop, float(u[start]), rest))
    return segments


def single_height_warning() -> LabWarning:
    """The advice when the input has only one non-zero magnitude."""
    return LabWarning(
        "deadzone_not_identifiable",
        "The input has a single pulse height, which cannot separate a dead zone d from the "
        "gain: k comes out as k·(A − d)/A. Use two pulse heights to identify the dead zone.",
    )


def area_estimate(run: LabRun, *, truncated_encoder: bool = True) -> AreaEstimate:
    """k from every pulse followed by at least ``MIN_REST_S`` of rest; d too with two heights.

    ``truncated_encoder``: add 0.5° to readings after the first motion (see
    :meth:`LabRun.corrected_angle`). Raises ``LabInputError`` (field ``u``) when no pulse is
    followed by enough rest.
    """
    y = run.corrected_angle(truncated_encoder)
    rest_samples = round(MIN_REST_S / run.ts_s)
    usable = [p for p in pulse_segments(run) if p.rest - p.stop + 1 >= rest_samples]
    if not usable:
        raise LabInputError("u", f"needs a pulse followed by at least {MIN_REST_S} s at 0")
    heights = np.array([p.amplitude for p in usable])
    rates = np.array([(y[p.rest] - y[p.start]) / ((p.stop - p.start) * run.ts_s) for p in usable])
    if len(np.unique(np.abs(heights))) < 2:
        k = float(np.mean(rates / heights))
        return AreaEstimate(k, None, tuple(usable), (single_height_warning(),))
    design = np.column_stack([heights, -np.sign(heights)])
    (k, kd), *_ = np.linalg.lstsq(design, rates, rcond=None)
    if k <= 0.0:
        raise LabInputError("y_deg", "the angle does not follow the input (gain ≤ 0)")
    return AreaEstimate(float(k), float(kd / k), tuple(usable), ())


def ramp_lag(run: LabRun, pulse: PulseSegment, *, truncated_encoder: bool = True) -> float:
    """Lag [s] of the angle's asymptote behind the start of ``pulse``: 2ζ/ωn for eq. 1.

    A straight line is fitted to the second half of the pulse. Raises ``LabInputError`` (field
    ``u``) for a pulse of fewer than 2·``MIN_RAMP_SAMPLES`` samples.
    """
    n = pulse.stop - pulse.start
    if n < 2 * MIN_RAMP_SAMPLES:
        raise LabInputError("u", f"a pulse needs at least {2 * MIN_RAMP_SAMPLES} samples")
    y, t = run.corrected_angle(truncated_encoder), run.t_s
    window = slice(pulse.start + n // 2, pulse.stop + 1)
    slope, intercept = np.polyfit(t[window], y[window], 1)
    if slope == 0.0:
        raise LabInputError("y_deg", "the angle does not move during the pulse")
    return float((y[pulse.start] - intercept) / slope - t[pulse.start])


def analytic_estimate(run: LabRun, *, truncated_encoder: bool = True) -> AnalyticEstimate:
    """k (and d) by the area method, then ωn = 2/lag with ζ = 1 from the longest pulse."""
    area = area_estimate(run, truncated_encoder=truncated_encoder)
    longest = max(pulse_segments(run), key=lambda p: p.stop - p.start)
    lag = ramp_lag(run, longest, truncated_encoder=truncated_encoder)
    if lag <= 0.0:
        raise LabInputError("y_deg", "the angle does not lag the input: no second-order part")
    wn = 2.0 / lag
    warnings = list(area.warnings)
    settle_s = 10.0 / wn
    if (longest.stop - longest.start) * run.ts_s / 2 < settle_s:
        warnings.append(
            LabWarning(
                "pulse_too_short",
                f"The longest pulse is too short for the ramp asymptote: its second half "
                f"should start {settle_s:.3g} s after the pulse does.",
            )
        )
    warnings.extend(formula_advice(1.0, wn))
    return AnalyticEstimate(area.k, 1.0, wn, area.deadzone, lag, tuple(warnings))
