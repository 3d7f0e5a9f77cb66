"""Open-loop responses of the Lab 1 models to a measured, sampled input (Fig. 3 overlays, fits).

Sampling convention (the station's log): ``u[n]`` is applied from ``t[n]`` until ``t[n+1]``
and ``y[n]`` is the angle at ``t[n]``, so ``y[0] = 0`` (the motor starts at rest) and ``y[n]``
depends on ``u[0..n−1]``. Both models are exact for that zero-order hold.

The third-order model is never discretized as one transfer function: at 1 kHz its coefficients
are ~1e−6 and a least-squares Jacobian built on it is noise. It is split with

    ωn² / (s·(s² + 2ζωn s + ωn²)) = 1/s − (s + 2ζωn) / (s² + 2ζωn s + ωn²)

into an integrator (a cumulative sum) and a well-conditioned second-order part.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.signal

from app.labs.plant import PlantModel
from app.labs.validate import FloatArray


def dead_zone(u: FloatArray, deadzone: float) -> FloatArray:
    """``sign(u)·max(|u| − deadzone, 0)`` element-wise [power units]."""
    if deadzone == 0.0:
        return np.asarray(u, dtype=np.float64)
    return np.sign(u) * np.maximum(np.abs(u) - deadzone, 0.0)


def held_integral(v: FloatArray, ts_s: float) -> FloatArray:
    """∫v dt at the sample instants for a held ``v``: ``Ts·Σ_{j<n} v[j]`` (starts at 0)."""
    out = np.empty(len(v))
    out[0] = 0.0
    np.cumsum(v[:-1], out=out[1:])
    return out * ts_s


def lag_filter(zeta: float, wn_rad_s: float, ts_s: float) -> tuple[FloatArray, FloatArray]:
    """Exact zoh (b, a) of Q(s) = (s + 2ζωn)/(s² + 2ζωn s + ωn²), one sample of delay in ``b``."""
    c = 2.0 * zeta * wn_rad_s
    block = np.array([[-c, -(wn_rad_s**2), 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]) * ts_s
    exact = scipy.linalg.expm(block)
    phi, gamma = exact[:2, :2], exact[:2, 2]
    out = np.array([1.0, c])
    trace, det = float(np.trace(phi)), float(np.linalg.det(phi))
    cg = float(out @ gamma)
    b = np.array([0.0, cg, float(out @ phi @ gamma) - trace * cg])
    return b, np.array([1.0, -trace, det])


def simulate_integrator(u: FloatArray, ts_s: float, k: float) -> FloatArray:
    """Model 1 of Fig. 3: k/s [deg] for the held input ``u`` [power units], every ``ts_s``."""
    return k * held_integral(np.asarray(u, dtype=np.float64), ts_s)


def simulate_model(u: FloatArray, ts_s: float, model: PlantModel) -> FloatArray:
    """Model 2 of Fig. 3: paper eq. 1 with the model's dead zone [deg], exact for the hold."""
    u_arr = np.asarray(u, dtype=np.float64)
    return response(u_arr, ts_s, model.k, model.zeta, model.wn_rad_s, model.deadzone)


def response(
    u: FloatArray, ts_s: float, k: float, zeta: float, wn_rad_s: float, deadzone: float
) -> FloatArray:
    """:func:`simulate_model` on raw, unchecked parameters (the fit's inner loop)."""
    v = dead_zone(u, deadzone)
    b, a = lag_filter(zeta, wn_rad_s, ts_s)
    lag = np.asarray(scipy.signal.lfilter(b, a, v), dtype=np.float64)
    return k * (held_integral(v, ts_s) - lag)
