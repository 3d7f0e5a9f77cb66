"""Lab 1, grey box: least-squares fit of k, ζ, ωn and the dead zone to a measured run.

This is MATLAB's ``procest(data, 'P2IU')`` model (python-control has no ``procest``): paper
eq. 1 behind an input dead zone, simulated exactly for the zero-order hold with the split of
:mod:`app.labs.model_sim` (integrator + second-order part). The start values come from the
two-stage analytic estimate when the run has rest periods after its pulses. A constant angle
offset is estimated too, by projection (the residual's mean is removed), so that a start
reading off by a count does not bias everything else. Truncated encoder counts get +0.5° first
(:meth:`LabRun.corrected_angle`). The 1-σ uncertainties are residual-based
(:mod:`app.labs.fit_uncertainty`: a moving-block bootstrap of the linearized fit), so residuals
left by model error count, not only white noise. ``friction=True`` fits the grey box with
Coulomb friction and the gears' friction ripple instead (:mod:`app.labs.fit_friction`), the
model for motor data, with ζ ≥ 1 fitted; its σ adds the model error of the unmodelled battery
sag (:data:`app.labs.fit_uncertainty.MODEL_ERROR`).

The three ways to ωn are compared (the fit, the fit with ζ = 1, and 2/lag of the ramp
asymptote) and a warning says by how much they disagree; another says when ζ and ωn trade off.

Quantization caveat: a noise-free encoder's error is deterministic, not white. ζ and ωn are
then well determined only through the lag 2ζ/ωn; separately they can be off by several percent
(more than σ says). The result warns when the residual is at the quantization level, and
``zeta`` can be fixed (the paper's ζ = 1) to get ωn from the lag alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from app.labs import validate
from app.labs.errors import LabInputError, LabWarning
from app.labs.fit_advice import WnMethods, friction_advice, identifiability
from app.labs.fit_friction import FrictionFit, fit_friction
from app.labs.fit_uncertainty import (
    MODEL_ERROR,
    MODEL_ERROR_ZETA,
    block_covariance,
    block_samples,
    correlation,
    with_model_error,
)
from app.labs.identify import AnalyticEstimate, analytic_estimate, single_height_warning
from app.labs.model_sim import held_integral, response
from app.labs.plant import PlantModel
from app.labs.response_metrics import formula_advice
from app.labs.run_data import LabRun, lab_run
from app.labs.validate import FloatArray

ZETA_BOUNDS = (0.05, 20.0)
FALLBACK_WN = (10.0, 40.0, 160.0)  # rad/s, start values tried without an analytic estimate
QUANTIZATION_RMS = 0.35  # deg; uniform 1° quantization alone gives 1/√12 = 0.29


@dataclass(frozen=True)
class FitUncertainty:
    """1-σ uncertainties of the parameters (same units); None for a fixed parameter.
    ``lag_s`` is that of 2ζ/ωn [s], the combination a quantized run determines best."""

    k: float
    zeta: float | None
    wn_rad_s: float
    deadzone: float | None
    lag_s: float
    breakaway: float | None = None
    zeta_wn_correlation: float | None = None


@dataclass(frozen=True)
class FitResult:
    """The fitted model, its uncertainties, the angle offset and RMS residual [deg], advice.

    With ``friction`` the model's dead zone is the Coulomb level, ``breakaway`` [power
    units] the level a stuck motor must exceed, ``ripple`` [power units] the amplitude of the
    gears' friction ripple and ``fitted_deg`` the model's angle (offset included) at every
    sample; ``wn_methods`` compares the ways to ωn."""

    model: PlantModel
    sigma: FitUncertainty
    offset_deg: float
    residual_rms_deg: float
    deadzone_fitted: bool
    n_samples: int
    warnings: tuple[LabWarning, ...]
    friction: bool = False
    breakaway: float | None = None
    wn_methods: WnMethods | None = None
    fitted_deg: FloatArray | None = None
    ripple: float | None = None


@dataclass(frozen=True)
class _Problem:
    run: LabRun
    y: FloatArray
    free: tuple[bool, bool, bool, bool]  # k, ζ, ωn, d
    fixed: FloatArray  # values of the fixed parameters (and start values of the free ones)

    def full(self, free_values: FloatArray) -> FloatArray:
        params = self.fixed.copy()
        params[list(self.free)] = free_values
        return params

    def raw_residual(self, params: FloatArray) -> FloatArray:
        k, zeta, wn, d = (float(v) for v in params)
        return response(self.run.u, self.run.ts_s, k, zeta, wn, d) - self.y


def fit_model(
    *,
    u: object,
    y_deg: object,
    ts_ms: object | None = None,
    t_s: object | None = None,
    fit_deadzone: bool = True,
    zeta: float | None = None,
    truncated_encoder: bool = True,
    friction: bool = False,
) -> FitResult:
    """Check the arrays (:func:`app.labs.run_data.lab_run`) and :func:`fit_run` them."""
    run = lab_run(u=u, y_deg=y_deg, ts_ms=ts_ms, t_s=t_s)
    return fit_run(
        run,
        fit_deadzone=fit_deadzone,
        zeta=zeta,
        truncated_encoder=truncated_encoder,
        friction=friction,
    )


def fit_run(
    run: LabRun,
    *,
    fit_deadzone: bool = True,
    zeta: float | None = None,
    truncated_encoder: bool = True,
    friction: bool = False,
) -> FitResult:
    """Fit (k, ζ, ωn, d) to ``run``; ``zeta`` given fixes ζ [-] > 0.

    The dead zone is fixed at 0, with a warning, when the input has a single non-zero
    magnitude (it cannot be told from k). ``friction``: the grey box with Coulomb friction
    and gear ripple, ζ ≥ 1 fitted unless ``zeta`` (≥ 1) is given; ``fit_deadzone`` is then
    moot (the Coulomb level is the dead zone). Raises ``LabInputError`` when the fit fails.
    """
    fixed_zeta = None if zeta is None else validate.positive("zeta", zeta)
    if friction:
        return _fit_friction(run, fixed_zeta, truncated_encoder)
    warnings: list[LabWarning] = []
    single_height = len(np.unique(np.abs(run.u[run.u != 0.0]))) < 2
    with_dz = fit_deadzone and not single_height
    if fit_deadzone and single_height:
        warnings.append(single_height_warning())
    y = run.corrected_angle(truncated_encoder)
    free = (True, fixed_zeta is None, True, with_dz)
    fits = [
        _solve(_Problem(run, y, free, start))
        for start in _starts(run, y, truncated_encoder, fixed_zeta)
    ]
    problem, params, jac = min(fits, key=lambda fit: _cost(fit[0], fit[1]))
    raw = problem.raw_residual(params)
    residuals = raw - float(np.mean(raw))
    model = PlantModel(*(float(v) for v in params))
    warnings.extend(_advice(model, free, residuals))
    sigma = _uncertainty(problem, params, jac, residuals)
    methods = _wn_methods(run, y, truncated_encoder, model, fixed_zeta, with_dz)
    warnings.extend(identifiability(methods, sigma.zeta_wn_correlation, model))
    return FitResult(
        model,
        sigma,
        -float(np.mean(raw)),
        float(np.sqrt(np.mean(residuals**2))),
        with_dz,
        len(y),
        tuple(warnings),
        wn_methods=methods,
    )


def _lag_estimate(run: LabRun, truncated_encoder: bool) -> AnalyticEstimate | None:
    try:
        return analytic_estimate(run, truncated_encoder=truncated_encoder)
    except LabInputError:
        return None


def _wn_methods(
    run: LabRun,
    y: FloatArray,
    truncated_encoder: bool,
    model: PlantModel,
    fixed_zeta: float | None,
    with_dz: bool,
) -> WnMethods:
    """ωn of this fit, of the fit with ζ = 1 (this one if ζ was fixed at 1), and 2/lag."""
    est = _lag_estimate(run, truncated_encoder)
    lag_wn = None if est is None else est.wn_rad_s
    if fixed_zeta == 1.0:
        return WnMethods(None, model.wn_rad_s, lag_wn)
    free = (True, False, True, with_dz)
    start = np.array([model.k, 1.0, 2.0 / (2.0 * model.zeta / model.wn_rad_s), model.deadzone])
    _, params, _ = _solve(_Problem(run, y, free, start))
    zeta_one = float(params[2])
    return WnMethods(model.wn_rad_s if fixed_zeta is None else None, zeta_one, lag_wn)


def _fit_friction(run: LabRun, zeta: float | None, truncated_encoder: bool) -> FitResult:
    """The grey box with Coulomb friction and the gear ripple, ζ fitted unless given."""
    y = run.corrected_angle(truncated_encoder)
    est = _lag_estimate(run, truncated_encoder)
    wn0 = None if est is None else est.wn_rad_s
    fit = fit_friction(run, y, zeta=zeta, wn0=wn0)
    model = PlantModel(fit.k, fit.zeta, fit.wn_rad_s, fit.coulomb)
    cov = fit.cov
    sd = [math.sqrt(max(float(v), 0.0)) for v in np.diag(cov)]
    grad = np.array([0.0, 2.0 / fit.wn_rad_s, -2.0 * fit.zeta / fit.wn_rad_s**2, 0.0, 0.0])
    lag_sd = math.sqrt(max(float(grad @ cov @ grad), 0.0))
    at_bound = fit.breakaway - fit.coulomb < 1e-6 * max(fit.breakaway, 1.0)
    rho = correlation(cov, 1, 2) if fit.zeta_free and sd[1] > 0.0 else None
    sigma = FitUncertainty(
        with_model_error(sd[0], fit.k, MODEL_ERROR["k"]),
        float(np.hypot(sd[1], MODEL_ERROR_ZETA)) if fit.zeta_free else None,
        with_model_error(sd[2], fit.wn_rad_s, MODEL_ERROR["wn_rad_s"]),
        sd[3],
        lag_sd,
        None if at_bound else sd[4],
        zeta_wn_correlation=rho,
    )
    methods = WnMethods(
        fit.wn_rad_s if fit.zeta_free else None,
        _wn_at_zeta_one(fit),
        None if est is None else est.wn_rad_s,
    )
    warnings = friction_advice(fit, run, at_bound)
    warnings.extend(identifiability(methods, rho, model))
    rms = float(np.sqrt(np.mean(fit.residuals**2)))
    return FitResult(
        model,
        sigma,
        fit.offset_deg,
        rms,
        True,
        len(y),
        tuple(warnings),
        friction=True,
        breakaway=fit.breakaway,
        wn_methods=methods,
        fitted_deg=fit.fitted_deg,
        ripple=fit.ripple,
    )


def _wn_at_zeta_one(fit: FrictionFit) -> float | None:
    """ωn of the friction fit with ζ = 1: the fit's own where ζ came out 1 or was fixed there,
    else the linearized fit's ωn given ζ = 1 (the conditional mean, ωn + ρ·σ_ωn/σ_ζ·(1 − ζ))."""
    if fit.zeta == 1.0 or abs(fit.zeta - 1.0) < 1e-6:
        return fit.wn_rad_s
    if not fit.zeta_free or fit.cov[1, 1] <= 0.0:
        return None
    return fit.wn_rad_s + float(fit.cov[1, 2] / fit.cov[1, 1]) * (1.0 - fit.zeta)


def _starts(
    run: LabRun, y: FloatArray, truncated_encoder: bool, zeta: float | None
) -> list[FloatArray]:
    """Start values: the analytic estimate, or a gain from k/s and a few ωn without one."""
    z0 = 1.0 if zeta is None else zeta
    try:
        est = analytic_estimate(run, truncated_encoder=truncated_encoder)
    except LabInputError:
        integral = held_integral(run.u, run.ts_s)
        k0 = abs(float(integral @ y / (integral @ integral))) or 1.0
        return [np.array([k0, z0, wn, 0.0]) for wn in FALLBACK_WN]
    # The lag 2ζ/ωn is what the estimate measured: keep it for another fixed ζ.
    wn0 = est.wn_rad_s * z0
    return [np.array([est.k, z0, wn0, max(est.deadzone or 0.0, 0.0)])]


def _solve(problem: _Problem) -> tuple[_Problem, FloatArray, FloatArray]:
    run, mask = problem.run, list(problem.free)
    lower = np.array([1e-9, ZETA_BOUNDS[0], 1e-2, 0.0])[mask]
    upper = np.array([np.inf, ZETA_BOUNDS[1], 20.0 / run.ts_s, 0.95 * np.max(np.abs(run.u))])
    upper = upper[mask]
    x0 = np.clip(problem.fixed[mask], lower, np.minimum(upper, 1e12))

    def residual(free_values: FloatArray) -> FloatArray:
        raw = problem.raw_residual(problem.full(free_values))
        return raw - float(np.mean(raw))

    try:
        result = least_squares(residual, x0, bounds=(lower, upper), x_scale="jac")
    except (ValueError, np.linalg.LinAlgError) as err:
        raise LabInputError("y_deg", f"the fit did not converge: {err}") from err
    return problem, problem.full(result.x), validate.floats(result.jac)


def _cost(problem: _Problem, params: FloatArray) -> float:
    raw = problem.raw_residual(params)
    return float(np.sum((raw - np.mean(raw)) ** 2))


def _uncertainty(
    problem: _Problem, params: FloatArray, jac: FloatArray, residuals: FloatArray
) -> FitUncertainty:
    cov = block_covariance(jac, residuals, block_samples(problem.run.ts_s, len(residuals)))
    full = np.zeros((4, 4))
    index = np.flatnonzero(problem.free)
    full[np.ix_(index, index)] = cov
    sd = [math.sqrt(max(float(v), 0.0)) for v in np.diag(full)]
    zeta, wn = float(params[1]), float(params[2])
    grad = np.array([0.0, 2.0 / wn, -2.0 * zeta / wn**2, 0.0])  # ∂(2ζ/ωn)
    lag_sd = math.sqrt(max(float(grad @ full @ grad), 0.0))
    free = problem.free
    rho = full[1, 2] / math.sqrt(full[1, 1] * full[2, 2]) if free[1] and sd[1] * sd[2] else None
    return FitUncertainty(
        sd[0],
        sd[1] if free[1] else None,
        sd[2],
        sd[3] if free[3] else None,
        lag_sd,
        zeta_wn_correlation=None if rho is None else float(rho),
    )


def _advice(
    model: PlantModel, free: tuple[bool, bool, bool, bool], residuals: FloatArray
) -> list[LabWarning]:
    warnings = []
    zeta = model.zeta
    if free[1] and (zeta <= ZETA_BOUNDS[0] * 1.001 or zeta >= ZETA_BOUNDS[1] * 0.999):
        warnings.append(LabWarning("zeta_at_bound", f"ζ stopped at its bound {zeta:.3g}."))
    rms = float(np.sqrt(np.mean(residuals**2)))
    if free[1] and rms < QUANTIZATION_RMS:
        lag = 2.0 * zeta / model.wn_rad_s
        warnings.append(
            LabWarning(
                "quantization_limited",
                f"The residual ({rms:.2f}° RMS) is at the level of the encoder's 1° steps, "
                f"whose error is not random: the lag 2ζ/ωn = {lag * 1000:.1f} ms is reliable, "
                "ζ and ωn separately less so than their σ says. Fix ζ (e.g. ζ = 1) to get ωn "
                "from the lag alone.",
            )
        )
    warnings.extend(formula_advice(zeta, model.wn_rad_s))
    return warnings
