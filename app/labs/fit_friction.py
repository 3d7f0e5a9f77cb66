"""Lab 1, grey box with Coulomb friction: k, ωn and the friction levels fitted to a motor run.

The model is :mod:`app.labs.friction_sim` (eq. 1's linear core as two lags, Coulomb friction and
a breakaway level between them). The gain k enters linearly once the friction levels and ωn are
given (the instants of breakaway and stop do not depend on k), so it is projected out with the
angle offset (variable projection); least squares searches ωn, the Coulomb level c and the
breakaway excess s − c ≥ 0.

ζ is not searched: it is 1 (two equal lags, the paper's motor) unless the caller fixes another
ζ ≥ 1. On the paper's pulse run a motor's friction varies with the angle (gear ripple), and a
free ζ then trades against ωn by far more than the noise suggests: on the simulated demo
stations ζ free comes out between 1.0 and 2.6 with ωn up to 2.6× too high, even from noise-free
angles, while ζ = 1 recovers ωn within 10 % on all of them. The covariance is the block one of
:mod:`app.labs.fit_uncertainty` over (k, ωn, c, s).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from app.labs.errors import LabInputError
from app.labs.fit_uncertainty import block_covariance, block_samples
from app.labs.friction_sim import beta_of, friction_response
from app.labs.run_data import LabRun
from app.labs.validate import FloatArray

START_COULOMB = 2.5  # power units: the simulator's and a typical NXT's levels
START_BREAKAWAY = (7.0, 14.0)  # the breakaway level has local optima: two starts
FALLBACK_WN = 40.0  # rad/s, without an analytic estimate


@dataclass(frozen=True)
class FrictionFit:
    """k [°/(s·unit)], ζ (fixed), ωn [rad/s], Coulomb and breakaway levels [power units],
    the angle offset [deg], the residuals [deg] and the covariance over (k, ωn, c, s)."""

    k: float
    zeta: float
    wn_rad_s: float
    coulomb: float
    breakaway: float
    offset_deg: float
    residuals: FloatArray
    cov: FloatArray


@dataclass(frozen=True)
class _Problem:
    run: LabRun
    y: FloatArray  # corrected angle, centred
    beta: float

    def shape(self, x: FloatArray) -> FloatArray:
        """The centred response for k = 1 at x = (ωn, c, s − c)."""
        wn, c, excess = (float(v) for v in x)
        theta = friction_response(self.run.u, self.run.ts_s, 1.0, self.beta, wn, c, c + excess)
        return theta - float(np.mean(theta))

    def gain(self, shape: FloatArray) -> float:
        denom = float(shape @ shape)
        return float(shape @ self.y) / denom if denom > 0.0 else 0.0

    def residual(self, x: FloatArray) -> FloatArray:
        shape = self.shape(x)
        return self.gain(shape) * shape - self.y


def fit_friction(run: LabRun, y: FloatArray, *, zeta: float, wn0: float | None) -> FrictionFit:
    """Fit the friction model to the corrected angle ``y`` [deg] with ζ ≥ 1 fixed; ``wn0``
    [rad/s] starts the search (None: 40). Raises ``LabInputError`` (field ``zeta`` for ζ < 1,
    ``y_deg`` when the fit fails)."""
    try:
        beta = beta_of(zeta)
    except ValueError as err:
        raise LabInputError("zeta", "the friction model has two real lags: ζ must be ≥ 1") from err
    problem = _Problem(run, y - float(np.mean(y)), beta)
    height = float(np.max(np.abs(run.u)))
    lower = np.array([1e-2, 0.0, 0.0])
    upper = np.array([20.0 / run.ts_s, 0.5 * height, 0.45 * height])
    best = None
    for breakaway in START_BREAKAWAY:
        start = [wn0 or FALLBACK_WN, START_COULOMB, breakaway - START_COULOMB]
        x0 = np.clip(start, lower, upper * 0.999)
        try:
            found = least_squares(problem.residual, x0, bounds=(lower, upper), x_scale="jac")
        except (ValueError, np.linalg.LinAlgError) as err:
            raise LabInputError("y_deg", f"the fit did not converge: {err}") from err
        if best is None or found.cost < best.cost:
            best = found
    assert best is not None
    return _result(problem, best.x, y)


def _result(problem: _Problem, x: FloatArray, y: FloatArray) -> FrictionFit:
    shape = problem.shape(x)
    k = problem.gain(shape)
    if k <= 0.0:
        raise LabInputError("y_deg", "the angle does not follow the input (gain ≤ 0)")
    wn, c, excess = (float(v) for v in x)
    residuals = k * shape - problem.y
    jac = _jacobian(problem, x, k, shape)
    block = block_samples(problem.run.ts_s, len(y))
    cov = block_covariance(jac, residuals, block)
    offset = float(np.mean(y)) - k * _mean_response(problem, x)
    return FrictionFit(k, np.cosh(0.5 * problem.beta), wn, c, c + excess, offset, residuals, cov)


def _mean_response(problem: _Problem, x: FloatArray) -> float:
    wn, c, excess = (float(v) for v in x)
    run = problem.run
    return float(np.mean(friction_response(run.u, run.ts_s, 1.0, problem.beta, wn, c, c + excess)))


def _jacobian(problem: _Problem, x: FloatArray, k: float, shape: FloatArray) -> FloatArray:
    """∂(model)/∂(k, ωn, c, s) of the centred model k·shape, by forward differences."""
    columns = [shape]
    for i in range(3):
        step = 1e-4 * max(abs(float(x[i])), 1e-2)
        moved = x.copy()
        moved[i] += step
        columns.append(k * (problem.shape(moved) - shape) / step)
    d_wn, d_c, d_excess = columns[1:]
    # (ωn, c, s − c) → (ωn, c, s): ∂/∂c at fixed s = ∂/∂c − ∂/∂(s − c)
    return np.column_stack([shape, d_wn, d_c - d_excess, d_excess])
