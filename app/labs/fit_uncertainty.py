"""Residual-based uncertainty of the Lab 1 fits: the variance a moving-block bootstrap gives.

The textbook σ²·(JᵀJ)⁻¹ assumes white residuals. A motor's residuals are not white: the model
error (friction that varies with the angle, a transient the model does not quite have) leaves
stretches of residual of one sign, and treating them as independent noise makes σ several times
too small. Here the residuals are resampled in blocks, as a moving-block bootstrap of the
linearized fit would do, in closed form: with ``g_t = J_t·r_t`` (row t of the Jacobian times
the residual) and block sums ``G_i = Σ_{t=i}^{i+L−1} g_t``, the estimating equations' covariance
is ``S = N/(N − L + 1) · Σ_i G_i G_iᵀ / L`` (Bartlett's kernel of bandwidth L), and the
parameters' is ``(JᵀJ)⁻¹ S (JᵀJ)⁻¹``. The block spans ``BLOCK_S`` of samples, long enough to hold
a transient and a period of the gears' friction ripple. The intervals are ±1.96 σ (95 %).

The friction model's residuals do not show all of its error: battery sag (the terminal voltage
drops with the current, so the drive is a little short during each start) is not modelled and
moves the fit by amounts the residuals barely change. On the 15 demo stations (0.75 Ω packs,
the paper's 20-unit pulses) removing the sag moves ωn by 3.3 % RMS (up to 9 %), k by 1.6 %
RMS (up to 3 %) and ζ by 0.02 RMS (up to 0.05) (part of it is the encoder: the sag also moves
where the shaft comes to rest within a count); :data:`MODEL_ERROR` adds these RMS shifts in
quadrature to the friction fit's σ (:func:`with_model_error`).
"""

from __future__ import annotations

import numpy as np

from app.labs import validate
from app.labs.validate import FloatArray

BLOCK_S = 1.0
Z_95 = 1.96
MODEL_ERROR = {"k": 0.016, "wn_rad_s": 0.033}  # relative 1-σ of the unmodelled battery sag
MODEL_ERROR_ZETA = 0.02  # absolute 1-σ of ζ, same origin


def block_covariance(jac: FloatArray, residuals: FloatArray, block: int) -> FloatArray:
    """The parameters' covariance (p × p) from the Jacobian (N × p) and residuals (N) with
    blocks of ``block`` samples (1: the white-noise sandwich); never smaller than the white
    σ²·(JᵀJ)⁻¹, so a block that happens to cancel cannot claim more than the noise allows."""
    n, p = jac.shape
    block = max(1, min(block, n))
    bread = np.linalg.pinv(jac.T @ jac)
    g = jac * residuals[:, None]
    sums = np.cumsum(np.vstack([np.zeros((1, p)), g]), axis=0)
    blocks = sums[block:] - sums[:-block]
    meat = blocks.T @ blocks * (n / (n - block + 1) / block)
    white = float(residuals @ residuals) / max(n - p - 1, 1) * bread
    return _at_least(bread @ meat @ bread, white)


def _at_least(cov: FloatArray, white: FloatArray) -> FloatArray:
    """``cov`` with every variance raised to at least the white one (correlations kept)."""
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    floor = np.sqrt(np.maximum(np.diag(white), 0.0))
    safe = np.where(sd > 0.0, sd, 1.0)
    scale = np.where(sd > 0.0, np.maximum(sd, floor) / safe, 0.0)
    raised = cov * np.outer(scale, scale)
    index = np.flatnonzero(sd == 0.0)
    raised[index, index] = floor[index] ** 2
    return validate.floats(raised)


def block_samples(ts_s: float, n: int) -> int:
    """Samples in a block of ``BLOCK_S`` at ``ts_s`` [s], at most a quarter of the run."""
    return max(1, min(round(BLOCK_S / ts_s), n // 4))


def correlation(cov: FloatArray, i: int, j: int) -> float:
    """The correlation of parameters i and j (0 when either variance is 0)."""
    denom = float(np.sqrt(cov[i, i] * cov[j, j]))
    return float(cov[i, j]) / denom if denom > 0.0 else 0.0


def with_model_error(sigma: float, value: float, relative: float) -> float:
    """``sigma`` with the model-error σ ``relative``·|value| added in quadrature."""
    return float(np.hypot(sigma, relative * abs(value)))
