"""Lab 1, grey box with Coulomb friction: k, ζ, ωn, the friction levels and the gear ripple.

The model is :mod:`app.labs.friction_sim` (eq. 1's linear core as two lags, Coulomb friction and
a breakaway level between them) with the gears' friction ripple of
:mod:`app.labs.friction_ripple` taken to first order. The gain k, the angle offset and the
ripple's sine and cosine amplitudes enter linearly once ζ, ωn and the friction levels are given
(the instants of breakaway and stop do not depend on k), so they are projected out (variable
projection); least squares searches β = 2·acosh ζ ≥ 0 (ζ ≥ 1: two real lags), ωn, the Coulomb
level c and the breakaway excess s − c ≥ 0.

Why the ripple: without it, on the paper's pulse run, a free ζ trades against ωn (ζ from 1.0 to
3.0 on the simulated demo stations, ωn up to 3× too high, even from noise-free angles: the
profile of the cost over ζ is flat); with it the same run determines ζ within 0.13 of the
stations' 1 and the residual falls to the encoder's quantization. ζ can still be fixed (≥ 1).

The covariance is the block one of :mod:`app.labs.fit_uncertainty` over (k, ζ, ωn, c, s) with
the offset and ripple amplitudes as nuisance parameters, differentiated in ζ itself (the
response is smooth in ζ at 1, where it is flat in β), so ωn's σ includes its trade with ζ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from app.labs.errors import LabInputError
from app.labs.fit_uncertainty import block_covariance, block_samples
from app.labs.friction_ripple import ripple_forces, ripple_regressors
from app.labs.friction_sim import beta_of, friction_response, poles, zeta_of
from app.labs.run_data import LabRun
from app.labs.validate import FloatArray

START_COULOMB = 2.5  # power units: the simulator's and a typical NXT's levels
START_BREAKAWAY = (7.0, 14.0)  # the breakaway level has local optima: two starts
FALLBACK_WN = 40.0  # rad/s, without an analytic estimate
BETA_MAX = 6.0  # ζ ≤ cosh 3 ≈ 10


@dataclass(frozen=True)
class FrictionFit:
    """k [°/(s·unit)], ζ, ωn [rad/s], Coulomb and breakaway levels and the ripple's amplitude
    [power units], the angle offset [deg], the residuals and the fitted angle [deg], and the
    covariance over (k, ζ, ωn, c, s) (ζ's row and column 0 when ζ was fixed)."""

    k: float
    zeta: float
    wn_rad_s: float
    coulomb: float
    breakaway: float
    ripple: float
    offset_deg: float
    residuals: FloatArray
    fitted_deg: FloatArray
    cov: FloatArray
    zeta_free: bool


@dataclass(frozen=True)
class _Problem:
    run: LabRun
    y: FloatArray  # corrected angle
    beta: float | None  # fixed β, None: searched
    forces: FloatArray  # the ripple's sine and cosine at the measured angle
    cache: dict[bytes, FloatArray] = field(default_factory=dict)  # the last columns, by x

    def split(self, x: FloatArray) -> tuple[float, float, float, float]:
        """(β, ωn, c, s) from the searched values."""
        if self.beta is None:
            beta, wn, c, excess = (float(v) for v in x)
        else:
            beta = self.beta
            wn, c, excess = (float(v) for v in x)
        return beta, wn, c, c + excess

    def columns(self, x: FloatArray) -> FloatArray:
        """The linear parameters' columns: the response for k = 1, 1, the ripple's two (the
        last point's kept: the search evaluates its start and its end twice)."""
        key = np.asarray(x, dtype=np.float64).tobytes()
        found = self.cache.get(key)
        if found is not None:
            return found
        beta, wn, c, s = self.split(x)
        run = self.run
        shape = friction_response(run.u, run.ts_s, 1.0, beta, wn, c, s)
        columns = np.empty((len(shape), 4))
        columns[:, 0] = shape
        columns[:, 1] = 1.0
        columns[:, 2:] = ripple_regressors(shape, self.forces, run.ts_s, poles(beta, wn)[1])
        self.cache.clear()
        self.cache[key] = columns
        return columns

    def linear(self, columns: FloatArray) -> FloatArray:
        """(k, offset, −k·A, −k·B) by least squares."""
        gram = columns.T @ columns
        scale = np.sqrt(np.diag(gram))
        scale[scale == 0.0] = 1.0
        try:  # the normal equations, equilibrated: 4 columns, far from collinear
            coef = np.linalg.solve(gram / np.outer(scale, scale), columns.T @ self.y / scale)
            return np.asarray(coef / scale, dtype=np.float64)
        except np.linalg.LinAlgError:
            found, *_ = np.linalg.lstsq(columns, self.y, rcond=None)
            return np.asarray(found, dtype=np.float64)

    def residual(self, x: FloatArray) -> FloatArray:
        columns = self.columns(x)
        return columns @ self.linear(columns) - self.y


def fit_friction(
    run: LabRun, y: FloatArray, *, zeta: float | None, wn0: float | None
) -> FrictionFit:
    """Fit the friction model to the corrected angle ``y`` [deg]; ``zeta`` None: ζ ≥ 1 is
    fitted, else fixed (≥ 1); ``wn0`` [rad/s] starts the search (None: 40). Raises
    ``LabInputError`` (field ``zeta`` for ζ < 1, ``y_deg`` when the fit fails)."""
    fixed_beta = None
    if zeta is not None:
        try:
            fixed_beta = beta_of(zeta)
        except ValueError as err:
            raise LabInputError(
                "zeta", "the friction model has two real lags: ζ must be ≥ 1"
            ) from err
    problem = _Problem(run, y, fixed_beta, ripple_forces(y))
    height = float(np.max(np.abs(run.u)))
    lower = [1e-2, 0.0, 0.0]
    upper = [20.0 / run.ts_s, 0.5 * height, 0.45 * height]
    head: list[float] = []
    if fixed_beta is None:
        lower, upper, head = [0.0, *lower], [BETA_MAX, *upper], [0.0]
    ceiling = np.multiply(upper, 0.999)
    starts = [
        np.clip([*head, wn0 or FALLBACK_WN, START_COULOMB, s - START_COULOMB], lower, ceiling)
        for s in START_BREAKAWAY
    ]
    # The better start by its cost alone (one evaluation each), then one search from it.
    x0 = min(starts, key=lambda x: float(np.sum(problem.residual(x) ** 2)))
    try:
        best = least_squares(
            problem.residual, x0, bounds=(lower, upper), x_scale="jac", ftol=1e-3, xtol=1e-3
        )
    except (ValueError, np.linalg.LinAlgError) as err:
        raise LabInputError("y_deg", f"the fit did not converge: {err}") from err
    return _result(problem, np.asarray(best.x, dtype=np.float64))


def _result(problem: _Problem, x: FloatArray) -> FrictionFit:
    columns = problem.columns(x)
    coef = problem.linear(columns)
    k = float(coef[0])
    if k <= 0.0:
        raise LabInputError("y_deg", "the angle does not follow the input (gain ≤ 0)")
    beta, wn, c, s = problem.split(x)
    fitted = columns @ coef
    residuals = fitted - problem.y
    jac = _jacobian(problem, x, coef, fitted, columns)
    block = block_samples(problem.run.ts_s, len(residuals))
    cov = _physical(block_covariance(jac, residuals, block), problem)
    return FrictionFit(
        k=k,
        zeta=zeta_of(beta),
        wn_rad_s=wn,
        coulomb=c,
        breakaway=s,
        ripple=math.hypot(float(coef[2]), float(coef[3])) / k,
        offset_deg=float(coef[1]),
        residuals=residuals,
        fitted_deg=fitted,
        cov=cov,
        zeta_free=problem.beta is None,
    )


def _jacobian(
    problem: _Problem, x: FloatArray, coef: FloatArray, fitted: FloatArray, columns: FloatArray
) -> FloatArray:
    """∂(model)/∂(k, offset, ripple ×2, [ζ,] ωn, c, s) by forward differences for the last.

    ζ is stepped up (ζ ≥ 1): the response is even in β to first order, so at ζ = 1 a step in β
    would see no change, while the response is smooth in ζ itself."""
    beta, wn, c, s = problem.split(x)
    physical = [wn, c, s] if problem.beta is not None else [zeta_of(beta), wn, c, s]
    moved_columns = []
    for i, value in enumerate(physical):
        step = (1e-3 if i == 0 and problem.beta is None else 1e-4) * max(abs(value), 1e-2)
        moved = list(physical)
        moved[i] += step
        moved_columns.append((problem.columns(_searched(problem, moved)) @ coef - fitted) / step)
    return np.column_stack([columns, *moved_columns])


def _searched(problem: _Problem, physical: list[float]) -> FloatArray:
    """The searched values for ([ζ,] ωn, c, s)."""
    if problem.beta is not None:
        wn, c, s = physical
        return np.array([wn, c, s - c])
    zeta, wn, c, s = physical
    return np.array([beta_of(max(zeta, 1.0)), wn, c, s - c])


def _physical(cov: FloatArray, problem: _Problem) -> FloatArray:
    """The covariance of (k, ζ, ωn, c, s) from that of (k, offset, ripple ×2, [ζ,] ωn, c, s):
    the nuisance parameters dropped, ζ's row and column 0 when it was fixed."""
    keep = [0, 4, 5, 6, 7] if problem.beta is None else [0, 4, 5, 6]
    inner = cov[np.ix_(keep, keep)]
    if problem.beta is None:
        return np.asarray(inner, dtype=np.float64)
    out = np.zeros((5, 5))
    index = [0, 2, 3, 4]
    out[np.ix_(index, index)] = inner
    return out
