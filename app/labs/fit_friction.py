"""Lab 1, grey box with Coulomb friction: k, ζ, ωn, the friction levels and the gear ripple.

The model is :mod:`app.labs.friction_sim` (eq. 1's linear core as two lags, Coulomb friction and
a breakaway level between them) with the gears' friction ripple of
:mod:`app.labs.friction_ripple` taken to first order. The gain k, the angle offset and the
ripple's sine and cosine amplitudes enter linearly once ζ, ωn and the friction levels are given
(the instants of breakaway and stop do not depend on k), so they are projected out (variable
projection); least squares searches ζ ≥ 1 (two real lags), ωn, the Coulomb level c and the
breakaway excess s − c ≥ 0, with Kaufman's Jacobian (the model's forward differences at fixed
linear parameters, projected off their columns), whose unprojected form at the solution gives
the covariance without further simulations.

Why the ripple: without it, on the paper's pulse run, a free ζ trades against ωn (ζ from 1.0 to
3.0 on the simulated demo stations, ωn up to 3× too high, even from noise-free angles: the
profile of the cost over ζ is flat); with it the same run determines ζ within 0.13 of the
stations' 1 and the residual falls to the encoder's quantization. ζ can still be fixed (≥ 1).

Weights: a 1° encoder at rest repeats one reading, and its quantization error, for the whole
rest (2.5 s on the paper's run); fitted sample by sample, those few errors outweigh the
transients, and ζ and ωn bend to them (ζ 1.11 and ωn +10 % on the nominal station and S05,
where the station's own motor leaves a residual of 0.34°). Each stretch of L equal readings is
therefore weighted 1/√L (:func:`reading_weights`): it counts as one observation, as does each
sample in motion. The residuals returned are unweighted.

The covariance is the block one of :mod:`app.labs.fit_uncertainty` over (k, ζ, ωn, c, s) with
the offset and ripple amplitudes as nuisance parameters, differentiated in ζ itself (the
response is smooth in ζ at 1, where it is flat in β = 2·acosh ζ), so ωn's σ includes its trade
with ζ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from app.labs.errors import LabInputError
from app.labs.fit_uncertainty import block_covariance, block_samples
from app.labs.friction_ripple import ripple_forces, ripple_regressors
from app.labs.friction_sim import beta_of, friction_response, poles
from app.labs.run_data import LabRun
from app.labs.validate import FloatArray

START_COULOMB = 2.5  # power units: the simulator's and a typical NXT's levels
START_BREAKAWAY = (7.0, 14.0)  # the breakaway level has local optima: two starts
FALLBACK_WN = 40.0  # rad/s, without an analytic estimate
ZETA_MAX = 10.0
START_ZETA = 1.0 + 1e-9  # strictly inside the bound (the search would move a start on it)
ZETA_STEP = 1e-3  # relative forward-difference steps: ζ (stepped up, ζ ≥ 1), the others
STEP = 1e-4
CACHED = 8  # columns kept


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
    y: FloatArray  # corrected angle, weighted
    zeta: float | None  # fixed ζ, None: searched
    forces: FloatArray  # the ripple's sine and cosine at the measured angle
    weights: FloatArray  # each sample's (reading_weights); columns and y carry them
    cache: dict[bytes, FloatArray] = field(default_factory=dict)  # recent columns, by x
    jacobians: dict[bytes, FloatArray] = field(default_factory=dict)  # unprojected, by x

    def split(self, x: FloatArray) -> tuple[float, float, float, float]:
        """(ζ, ωn, c, s) from the searched values."""
        if self.zeta is None:
            zeta, wn, c, excess = (float(v) for v in x)
        else:
            zeta = self.zeta
            wn, c, excess = (float(v) for v in x)
        return zeta, wn, c, c + excess

    def columns(self, x: FloatArray) -> FloatArray:
        """The linear parameters' columns: the response for k = 1, 1, the ripple's two (the
        last few kept: the start chosen and the solution are evaluated again)."""
        key = np.asarray(x, dtype=np.float64).tobytes()
        found = self.cache.get(key)
        if found is not None:
            return found
        zeta, wn, c, s = self.split(x)
        beta = beta_of(max(zeta, 1.0))
        run = self.run
        shape = friction_response(run.u, run.ts_s, 1.0, beta, wn, c, s)
        columns = np.empty((len(shape), 4))
        columns[:, 0] = shape
        columns[:, 1] = 1.0
        columns[:, 2:] = ripple_regressors(shape, self.forces, run.ts_s, poles(beta, wn)[1])
        columns *= self.weights[:, None]
        _remember(self.cache, key, columns)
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

    def unprojected(self, x: FloatArray) -> FloatArray:
        """∂(model)/∂(searched values) at fixed linear parameters, by forward differences."""
        key = np.asarray(x, dtype=np.float64).tobytes()
        found = self.jacobians.get(key)
        if found is not None:
            return found
        columns = self.columns(x)
        coef = self.linear(columns)
        fitted = columns @ coef
        out = np.empty((len(fitted), len(x)))
        for i in range(len(x)):
            relative = ZETA_STEP if i == 0 and self.zeta is None else STEP
            step = relative * max(abs(float(x[i])), 1e-2)
            moved = np.array(x, dtype=np.float64)
            moved[i] += step
            out[:, i] = (self.columns(moved) @ coef - fitted) / step
        _remember(self.jacobians, key, out)
        return out

    def kaufman(self, x: FloatArray) -> FloatArray:
        """The residual's Jacobian as Kaufman's variable projection takes it: the unprojected
        one with its part in the linear parameters' columns removed."""
        columns = self.columns(x)
        jac = self.unprojected(x)
        coef, *_ = np.linalg.lstsq(columns, jac, rcond=None)
        return np.asarray(jac - columns @ coef, dtype=np.float64)


def reading_weights(y_deg: FloatArray) -> FloatArray:
    """Each sample's weight: 1/√L in a stretch of L equal encoder readings, so that a stretch
    counts as one observation (its squared weights sum to 1) and a moving sample as one."""
    change = np.flatnonzero(np.diff(y_deg) != 0.0) + 1
    lengths = np.diff(np.concatenate([[0], change, [len(y_deg)]]))
    return np.asarray(np.repeat(lengths.astype(np.float64) ** -0.5, lengths), dtype=np.float64)


def _remember(cache: dict[bytes, FloatArray], key: bytes, value: FloatArray) -> None:
    if len(cache) >= CACHED:
        del cache[next(iter(cache))]
    cache[key] = value


def fit_friction(
    run: LabRun, y: FloatArray, *, zeta: float | None, wn0: float | None
) -> FrictionFit:
    """Fit the friction model to the corrected angle ``y`` [deg]; ``zeta`` None: ζ ≥ 1 is
    fitted, else fixed (≥ 1); ``wn0`` [rad/s] starts the search (None: 40). Raises
    ``LabInputError`` (field ``zeta`` for ζ < 1, ``y_deg`` when the fit fails)."""
    if zeta is not None and zeta < 1.0:
        raise LabInputError("zeta", "the friction model has two real lags: ζ must be ≥ 1")
    weights = reading_weights(run.y_deg)
    problem = _Problem(run, y * weights, zeta, ripple_forces(y), weights)
    height = float(np.max(np.abs(run.u)))
    lower = [1e-2, 0.0, 0.0]
    upper = [20.0 / run.ts_s, 0.5 * height, 0.45 * height]
    head: list[float] = []
    if zeta is None:
        lower, upper, head = [1.0, *lower], [ZETA_MAX, *upper], [START_ZETA]
    ceiling = np.multiply(upper, 0.999)
    starts = [
        np.clip([*head, wn0 or FALLBACK_WN, START_COULOMB, s - START_COULOMB], lower, ceiling)
        for s in START_BREAKAWAY
    ]
    # The better start by its cost alone (one evaluation each), then one search from it.
    x0 = min(starts, key=lambda x: float(np.sum(problem.residual(x) ** 2)))
    try:
        best = least_squares(
            problem.residual,
            x0,
            jac=problem.kaufman,
            bounds=(lower, upper),
            x_scale="jac",
            ftol=1e-3,
            xtol=1e-3,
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
    zeta, wn, c, s = problem.split(x)
    weighted = columns @ coef - problem.y
    fitted = columns @ coef / problem.weights
    residuals = weighted / problem.weights
    jac = np.column_stack([columns, problem.unprojected(x)])
    block = block_samples(problem.run.ts_s, len(residuals))
    cov = _physical(block_covariance(jac, weighted, block), problem)
    return FrictionFit(
        k=k,
        zeta=zeta,
        wn_rad_s=wn,
        coulomb=c,
        breakaway=s,
        ripple=math.hypot(float(coef[2]), float(coef[3])) / k,
        offset_deg=float(coef[1]),
        residuals=residuals,
        fitted_deg=fitted,
        cov=cov,
        zeta_free=problem.zeta is None,
    )


def _physical(cov: FloatArray, problem: _Problem) -> FloatArray:
    """The covariance of (k, ζ, ωn, c, s) from that of (k, offset, ripple ×2, [ζ,] ωn, c,
    s − c): the nuisance parameters dropped, s = c + (s − c), ζ's row and column 0 when it
    was fixed."""
    n = cov.shape[0]
    t = np.zeros((5, n))
    t[0, 0] = 1.0
    if problem.zeta is None:
        t[1, n - 4] = 1.0
    t[2, n - 3] = 1.0
    t[3, n - 2] = 1.0
    t[4, n - 2] = t[4, n - 1] = 1.0
    return np.asarray(t @ cov @ t.T, dtype=np.float64)
