"""The gear ripple of a motor's friction, as linear regressors of the Lab 1 friction fit.

An NXT gear train's friction varies with the angle: one intermediate gear's turn (48° at the
output, :data:`RIPPLE_PERIOD_DEG`) carries a sinusoidal ripple of the Coulomb level,
``c(θ) = c + A·sin(2πθ/P) + B·cos(2πθ/P)`` (hardware/sim/friction.py; about ±40 % of c). Left
out of the model, the ripple's speed wobble at ≈ 20 rad/s is absorbed by ζ and ωn, which then
trade off by far more than the noise allows (ζ from 1.0 to 3.0 on the demo stations).

The wobble is small beside the motion, so it is taken to first order: along the model's own
motion, the extra friction ``dir·(A·sin + B·cos)`` of the measured angle drives the mechanical
lag ``p_m/(s + p_m)`` and the integrator, from zero speed at each breakaway, and the angle it
adds is frozen while the shaft is stuck. The two responses (for A = 1 and for B = 1, k = 1) are
linear in (A, B) once ωn, ζ and the friction levels are given, so the fit projects them out
with k and the angle offset; their coefficients are −k·A and −k·B.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal

from app.labs.validate import FloatArray

RIPPLE_PERIOD_DEG = 48.0


def ripple_forces(y: FloatArray) -> FloatArray:
    """(N × 2) sine and cosine of the ripple at the measured angle ``y`` [deg], each sample's
    middle (the last sample's end)."""
    mid = np.empty(len(y))
    mid[:-1] = 0.5 * (y[:-1] + y[1:])
    mid[-1] = y[-1]
    phase = (2.0 * math.pi / RIPPLE_PERIOD_DEG) * mid
    return np.column_stack([np.sin(phase), np.cos(phase)])


def ripple_regressors(shape: FloatArray, forces: FloatArray, ts_s: float, p_m: float) -> FloatArray:
    """(N × 2) angle responses [deg] to a unit sine and cosine ripple of the friction.

    ``shape``: the model's angle for k = 1 (where it moves, and in which direction);
    ``forces``: :func:`ripple_forces` of the measured angle (where the gears are); ``p_m``
    [rad/s]: the mechanical lag's pole.
    """
    n = len(shape)
    moving = np.zeros(n + 1, dtype=np.int8)
    moving[1:n] = shape[1:] != shape[:-1]
    edges = np.flatnonzero(moving[1:] != moving[:-1])
    em = math.exp(-p_m * ts_s)
    h = -math.expm1(-p_m * ts_s) / p_m
    out = np.empty((n, 2))
    added = np.zeros(2)
    last = 0
    for start, end in zip(edges[::2], edges[1::2], strict=True):
        out[last : start + 1] = added
        d = forces[start:end] if shape[end] >= shape[start] else -forces[start:end]
        speed = scipy.signal.lfilter([1.0 - em], [1.0, -em], d, axis=0)
        gains = d * (ts_s - h)
        gains[1:] += speed[:-1] * h
        np.cumsum(gains, axis=0, out=out[start + 1 : end + 1])
        out[start + 1 : end + 1] += added
        added = out[end]
        last = end + 1
    out[last:] = added
    return out
