"""A measured open-loop run (Lab 1) in the form the identification functions take.

Sampling convention: ``u[n]`` is held from ``t[n]`` to ``t[n+1]``; ``y_deg[n]`` is the encoder
reading at ``t[n]`` (whole degrees, truncated, as the NXT reports them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.labs import validate
from app.labs.errors import LabInputError
from app.labs.validate import FloatArray

MIN_SAMPLES = 20
UNIFORM_TOL = 1e-6  # relative deviation of a time step from Ts tolerated in ``t_s``


@dataclass(frozen=True)
class LabRun:
    """Sample period ``ts_s`` [s], held input ``u`` [power units], angle ``y_deg`` [deg]."""

    ts_s: float
    u: FloatArray
    y_deg: FloatArray

    @property
    def t_s(self) -> FloatArray:
        """Sample instants [s] relative to the first sample."""
        return validate.floats(np.arange(len(self.u)) * self.ts_s)

    @property
    def first_drive(self) -> int | None:
        """Index of the first non-zero input, or None."""
        nonzero = np.flatnonzero(self.u)
        return int(nonzero[0]) if nonzero.size else None

    def corrected_angle(self, truncated: bool = True) -> FloatArray:
        """Angle relative to the first sample [deg]; +0.5° once the motor may have moved.

        Encoders that truncate read on average 0.5° below the true angle of a motor that moved;
        without the correction the fitted ζ and ωn are biased by about −8 %. Samples up to the
        first non-zero input are the start angle exactly and are left alone.
        """
        y = self.y_deg - self.y_deg[0]
        start = self.first_drive
        if truncated and start is not None:
            y = y.copy()
            y[start + 1 :] += 0.5
        return validate.floats(y)


def lab_run(
    *,
    u: object,
    y_deg: object,
    ts_ms: object | None = None,
    t_s: object | None = None,
) -> LabRun:
    """Check and pack a run; give the sample period as ``ts_ms`` or the instants as ``t_s``.

    Raises ``LabInputError`` for non-finite data, mismatched lengths, fewer than
    ``MIN_SAMPLES`` samples, a non-uniform or missing time base, and a run without excitation.
    """
    inputs = validate.series("u", u)
    angles = validate.series("y_deg", y_deg)
    if len(angles) != len(inputs):
        raise LabInputError("y_deg", f"must have as many samples as u ({len(inputs)})")
    if len(inputs) < MIN_SAMPLES:
        raise LabInputError("u", f"needs at least {MIN_SAMPLES} samples, got {len(inputs)}")
    ts_s = _sample_period(ts_ms, t_s, len(inputs))
    if not np.any(inputs):
        raise LabInputError("u", "has no excitation: every sample is 0")
    if np.all(angles == angles[0]):
        raise LabInputError("y_deg", "never changes: the motor did not move")
    return LabRun(ts_s, inputs, angles)


def _sample_period(ts_ms: object | None, t_s: object | None, n: int) -> float:
    if ts_ms is not None and t_s is not None:
        raise LabInputError("t_s", "give either ts_ms or t_s, not both")
    if ts_ms is not None:
        return validate.ts_ms(ts_ms) / 1000.0
    if t_s is None:
        raise LabInputError("ts_ms", "give the sample period ts_ms or the sample times t_s")
    times = validate.series("t_s", t_s)
    if len(times) != n:
        raise LabInputError("t_s", f"must have as many samples as u ({n})")
    steps = np.diff(times)
    period = float(np.median(steps))
    if period <= 0.0 or np.max(np.abs(steps - period)) > UNIFORM_TOL * period:
        raise LabInputError("t_s", "must be increasing and uniformly spaced")
    return period
