"""Lab 1 grey-box fit: known parameters come back from simulated, quantized runs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from app.labs.errors import LabInputError
from app.labs.fit import fit_model
from app.labs.plant import PlantModel
from tests.app.labs.runs import encoder, pulse_train, true_angles

TRUTH = PlantModel(8.34, 1.0, 40.0, deadzone=3.0)
NOISE_DEG = 0.3


def _two_height_run(model: PlantModel, ts_ms: int) -> tuple[np.ndarray, np.ndarray]:
    u = pulse_train((20.0, 40.0), width_s=2.5, duration_s=10.0, ts_ms=ts_ms)
    return u, true_angles(model, u, ts_ms)


@pytest.mark.parametrize(("ts_ms", "wn_rtol"), [(10, 0.06), (1, 0.02)])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fit_recovers_gain_frequency_and_dead_zone(ts_ms: int, wn_rtol: float, seed: int) -> None:
    """Noisy (σ = 0.3°), 1°-truncated counts, pulses of 20 and 40, d = 3: k to 0.1 %,
    ωn to a few %, d to 1 %; the estimates lie within 4σ of the truth."""
    u, angles = _two_height_run(TRUTH, ts_ms)
    fit = fit_model(u=u, y_deg=encoder(angles, noise_deg=NOISE_DEG, seed=seed), ts_ms=ts_ms)
    m, s = fit.model, fit.sigma
    assert_allclose(m.k, TRUTH.k, rtol=1e-3)
    assert_allclose(m.wn_rad_s, TRUTH.wn_rad_s, rtol=wn_rtol)
    assert_allclose(m.zeta, TRUTH.zeta, atol=0.06)
    assert_allclose(m.deadzone, TRUTH.deadzone, atol=0.03)
    assert s.deadzone is not None and s.zeta is not None
    for value, sigma, true in [(m.k, s.k, 8.34), (m.wn_rad_s, s.wn_rad_s, 40.0)]:
        assert abs(value - true) < 4 * sigma
    assert_allclose(2 * m.zeta / m.wn_rad_s, 0.05, atol=4 * s.lag_s + 2e-4)
    # the residual is the noise plus uniform quantization: √(0.3² + 1/12)
    assert_allclose(fit.residual_rms_deg, math.hypot(NOISE_DEG, math.sqrt(1 / 12)), rtol=0.1)
    assert fit.deadzone_fitted
    assert fit.n_samples == len(u)


def test_fit_recovers_an_underdamped_motor() -> None:
    """ζ = 0.6, ωn = 25, k = 6, d = 2 at 100 Hz."""
    truth = PlantModel(6.0, 0.6, 25.0, deadzone=2.0)
    u, angles = _two_height_run(truth, 10)
    fit = fit_model(u=u, y_deg=encoder(angles, noise_deg=NOISE_DEG, seed=3), ts_ms=10)
    assert_allclose(
        [fit.model.k, fit.model.zeta, fit.model.wn_rad_s, fit.model.deadzone],
        [6.0, 0.6, 25.0, 2.0],
        rtol=0.03,
    )
    assert "settling_formula_not_applicable" not in [w.code for w in fit.warnings]


def test_single_pulse_height_fixes_the_dead_zone_and_warns() -> None:
    """One height: the dead zone is not fitted, k absorbs it as k·(A − d)/A."""
    u = pulse_train((20.0,), width_s=2.5, duration_s=10.0, ts_ms=10)
    angles = true_angles(TRUTH, u, 10)
    fit = fit_model(u=u, y_deg=encoder(angles, noise_deg=NOISE_DEG), ts_ms=10)
    assert not fit.deadzone_fitted
    assert fit.model.deadzone == 0.0 and fit.sigma.deadzone is None
    assert_allclose(fit.model.k, 8.34 * 17 / 20, rtol=2e-3)
    codes = [w.code for w in fit.warnings]
    assert codes[0] == "deadzone_not_identifiable"
    assert "settling_formula_not_applicable" in codes


def test_noise_free_counts_warn_and_a_fixed_zeta_recovers_wn() -> None:
    """Pure quantization: a warning that ζ, ωn are tied by the lag; ζ = 1 fixed gives ωn."""
    u, angles = _two_height_run(TRUTH, 10)
    free = fit_model(u=u, y_deg=encoder(angles), ts_ms=10)
    assert "quantization_limited" in [w.code for w in free.warnings]
    assert_allclose(2 * free.model.zeta / free.model.wn_rad_s, 0.05, rtol=2e-2)
    fixed = fit_model(u=u, y_deg=encoder(angles), ts_ms=10, zeta=1.0)
    assert fixed.model.zeta == 1.0 and fixed.sigma.zeta is None
    assert_allclose(fixed.model.wn_rad_s, 40.0, rtol=0.02)
    assert_allclose(fixed.model.k, 8.34, rtol=2e-3)


def test_fit_without_rest_periods_starts_from_the_integrator() -> None:
    """Random held steps of several heights (no rest for the area method) still fit."""
    rng = np.random.default_rng(5)
    u = np.repeat(rng.choice([-60.0, -35.0, 25.0, 50.0], size=40), 25)
    angles = true_angles(TRUTH, u, 10)
    fit = fit_model(u=u, y_deg=encoder(angles, noise_deg=NOISE_DEG, seed=6), ts_ms=10)
    assert_allclose([fit.model.k, fit.model.deadzone], [8.34, 3.0], rtol=0.01)
    assert_allclose(fit.model.wn_rad_s, 40.0, rtol=0.08)


def test_time_base_given_as_instants() -> None:
    """``t_s`` gives the same fit as ``ts_ms``."""
    u, angles = _two_height_run(TRUTH, 10)
    y = encoder(angles, noise_deg=NOISE_DEG)
    by_period = fit_model(u=u, y_deg=y, ts_ms=10)
    by_time = fit_model(u=u, y_deg=y, t_s=np.arange(len(u)) * 0.01)
    assert_allclose(by_time.model.k, by_period.model.k, rtol=1e-9)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"u": np.ones(5), "y_deg": np.arange(5.0)}, "u"),
        ({"u": np.zeros(1000)}, "u"),
        ({"y_deg": np.zeros(1000)}, "y_deg"),
        ({"zeta": 0.0}, "zeta"),
        ({"zeta": float("nan")}, "zeta"),
        ({"ts_ms": -1}, "ts_ms"),
    ],
)
def test_bad_fit_input_names_the_field(kwargs: dict[str, object], field: str) -> None:
    """Too few samples, no excitation, a bad fixed ζ or sample period: LabInputError."""
    u, angles = _two_height_run(TRUTH, 10)
    data: dict[str, object] = {"u": u, "y_deg": np.floor(angles), "ts_ms": 10, **kwargs}
    with pytest.raises(LabInputError) as caught:
        fit_model(**data)  # type: ignore[arg-type]
    assert caught.value.field == field
