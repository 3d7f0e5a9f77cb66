"""Continuous-time responses of a linear loop to a run's reference, for comparison with the
sampled loop (the effect of Ts) and for designs without a sample period.

The loop is linear: no sampling, saturation or encoder quantization. The grid has at most
``MAX_POINTS`` + 1 points (a step of at least 1 ms); python-control interpolates the reference
linearly between them. A diverging response stops, like a station, once |y| exceeds the
limits' ``max_angle_deg``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from app.labs.validate import FloatArray
from hardware.control.references import Reference
from hardware.control.spec import Limits

MAX_POINTS = 1000


@dataclass(frozen=True)
class ContinuousResponse:
    """``t_s``, ``r``, ``y_deg`` and ``u`` (None when r → u is improper), how it ended."""

    t_s: FloatArray
    r: FloatArray
    y_deg: FloatArray
    u: FloatArray | None
    outcome: str
    reason: str | None


def time_grid(duration_s: float) -> FloatArray:
    """Instants 0..``duration_s`` [s], a step of ⌈duration/MAX_POINTS⌉ ms (at least 1 ms)."""
    step_ms = max(1, math.ceil(duration_s * 1000.0 / MAX_POINTS))
    n = math.floor(duration_s * 1000.0 / step_ms + 1e-9) + 1
    return np.arange(n, dtype=np.float64) * (step_ms / 1000.0)


def is_proper(system: control.TransferFunction) -> bool:
    """True when the SISO ``system`` has no more zeros than poles."""
    num = np.trim_zeros(np.asarray(system.num[0][0], dtype=np.float64), "f")
    den = np.trim_zeros(np.asarray(system.den[0][0], dtype=np.float64), "f")
    return len(num) <= len(den)


def respond(
    to_y: control.LTI,
    to_u: control.LTI | None,
    *,
    reference: Reference,
    duration_s: float,
    limits: Limits,
) -> ContinuousResponse:
    """The responses r → y and (when given) r → u on :func:`time_grid`."""
    t = time_grid(duration_s)
    r = np.array([reference.value(float(v)) for v in t])
    with np.errstate(all="ignore"):
        y = np.asarray(control.forced_response(to_y, t, r).outputs, dtype=np.float64)
        u = None
        if to_u is not None:
            u = np.asarray(control.forced_response(to_u, t, r).outputs, dtype=np.float64)
    bad = ~np.isfinite(y) | (np.abs(y) > limits.max_angle_deg)
    if u is not None:
        bad |= ~np.isfinite(u)
    if not np.any(bad):
        return ContinuousResponse(t, r, y, u, "completed", None)
    stop = int(np.argmax(bad))
    reason = f"|y| exceeded max_angle_deg = {limits.max_angle_deg:g}: the loop diverges"
    u_kept = None if u is None else u[:stop]
    return ContinuousResponse(t[:stop], r[:stop], y[:stop], u_kept, "stopped", reason)
