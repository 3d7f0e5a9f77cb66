"""Lab 1 by hand: the area method, speed-response constants, ramp lag and their advice."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from app.labs.errors import LabInputError
from app.labs.identify import analytic_estimate, area_estimate, area_gain, ramp_lag
from app.labs.model_sim import simulate_integrator, simulate_model
from app.labs.plant import PlantModel
from app.labs.response_metrics import formula_advice, speed_metrics, unit_step
from app.labs.run_data import lab_run
from tests.app.labs.runs import encoder, pulse_train, true_angles

PAPER = PlantModel.paper()
LAB1_U = pulse_train((20.0,), width_s=2.5, duration_s=10.0, ts_ms=10)


def test_area_method_gives_the_papers_gain() -> None:
    """k = 417 / (2.5 · 20) = 8.34."""
    assert_allclose(area_gain(417.0, 20.0, 2.5), 8.34, rtol=1e-12)


@pytest.mark.parametrize("model", [PAPER, PlantModel(8.34, 0.4, 15.0), PlantModel(8.34, 2.0, 90.0)])
def test_angle_per_pulse_is_k_times_area_for_any_zeta_and_wn(model: PlantModel) -> None:
    """The rest angle after each pulse is k·A·width = 417°, whatever ζ and ωn."""
    y = true_angles(model, LAB1_U, 10)
    assert_allclose(y[[499, 999]], [417.0, 834.0], rtol=1e-6)
    estimate = area_estimate(lab_run(u=LAB1_U, y_deg=y, ts_ms=10), truncated_encoder=False)
    assert_allclose(estimate.k, 8.34, rtol=1e-6)


def test_critically_damped_speed_constants() -> None:
    """1 − (1 + ωn t)e^(−ωn t): 10–90 % rise 3.358/ωn, 1 % settling 6.638/ωn, no overshoot."""
    metrics = speed_metrics(1.0, 40.0)
    assert_allclose(metrics.rise_s * 40.0, 3.358, atol=5e-4)
    assert_allclose(metrics.settling_s * 40.0, 6.638, atol=5e-4)
    assert metrics.overshoot_pct == 0.0
    assert_allclose(unit_step(1.0, 40.0, 0.05), 1 - 3 * np.exp(-2.0), rtol=1e-12)


def test_underdamped_metrics_use_the_textbook_overshoot() -> None:
    """Mp = exp(−πζ/√(1−ζ²)): 16.3 % at ζ = 0.5; the 1 % band is left for good at ts."""
    metrics = speed_metrics(0.5, 40.0)
    assert_allclose(metrics.overshoot_pct, 16.303, atol=1e-3)
    t = np.linspace(metrics.settling_s * 1.0001, 1.0, 2000)
    assert all(abs(unit_step(0.5, 40.0, ti) - 1.0) <= 0.01 for ti in t)
    assert abs(unit_step(0.5, 40.0, metrics.settling_s * 0.999) - 1.0) > 0.0099


def test_settling_formula_advice_gives_the_wrong_wn() -> None:
    """At ζ = 1 the textbook ts = 4.6/(ζωn) would give ωn ≈ 27.7 instead of 40: say so."""
    (advice,) = formula_advice(1.0, 40.0)
    assert advice.code == "settling_formula_not_applicable"
    assert "27.7" in advice.message
    assert_allclose(4.6 / speed_metrics(1.0, 40.0).settling_s, 27.72, atol=0.01)
    assert formula_advice(0.5, 40.0) == []


@pytest.mark.parametrize("zeta", [2.0, 20.0, 100.0])
def test_heavily_overdamped_speed_is_first_order(zeta: float) -> None:
    """Far past ζ = 1 (a fit may stop at its bound ζ = 20) the slow pole dominates: the speed
    rises 10–90 % in ln 9·τ and settles to 1 % in ln 100·τ, τ = 1/(ωn(ζ − √(ζ² − 1)));
    the advice is still given (it once failed to find the 90 % crossing)."""
    wn = 40.0
    tau = 1.0 / (wn * (zeta - math.sqrt(zeta**2 - 1.0)))
    metrics = speed_metrics(zeta, wn)
    assert_allclose(metrics.rise_s, math.log(9.0) * tau, rtol=0.02 if zeta < 10 else 1e-3)
    assert_allclose(metrics.settling_s, math.log(100.0) * tau, rtol=0.06 if zeta < 10 else 2e-3)
    assert len(formula_advice(zeta, wn)) == 1


def test_ramp_asymptote_lags_by_2_zeta_over_wn() -> None:
    """The angle's asymptote during a pulse lags the input by 2ζ/ωn = 0.050 s."""
    run = lab_run(u=LAB1_U, y_deg=true_angles(PAPER, LAB1_U, 10), ts_ms=10)
    pulse = area_estimate(run, truncated_encoder=False).pulses[0]
    assert_allclose(ramp_lag(run, pulse, truncated_encoder=False), 0.050, rtol=1e-6)
    other = PlantModel(8.34, 0.7, 25.0)
    run = lab_run(u=LAB1_U, y_deg=true_angles(other, LAB1_U, 10), ts_ms=10)
    assert_allclose(ramp_lag(run, pulse, truncated_encoder=False), 2 * 0.7 / 25.0, rtol=1e-6)


def test_one_pulse_height_confuses_the_dead_zone_with_k() -> None:
    """With d = 3 and A = 20 the area method gives k·(A − d)/A, and warns."""
    model = PlantModel(8.34, 1.0, 40.0, deadzone=3.0)
    run = lab_run(u=LAB1_U, y_deg=true_angles(model, LAB1_U, 10), ts_ms=10)
    estimate = area_estimate(run, truncated_encoder=False)
    assert_allclose(estimate.k, 8.34 * 17 / 20, rtol=1e-6)
    assert estimate.deadzone is None
    assert [w.code for w in estimate.warnings] == ["deadzone_not_identifiable"]


def test_two_pulse_heights_separate_k_from_the_dead_zone() -> None:
    """Pulses of 20 and 40 give k and d exactly (noise-free angles)."""
    model = PlantModel(8.34, 1.0, 40.0, deadzone=3.0)
    u = pulse_train((20.0, 40.0), width_s=2.5, duration_s=10.0, ts_ms=10)
    run = lab_run(u=u, y_deg=true_angles(model, u, 10), ts_ms=10)
    estimate = area_estimate(run, truncated_encoder=False)
    assert estimate.deadzone is not None
    assert_allclose([estimate.k, estimate.deadzone], [8.34, 3.0], rtol=1e-6)
    assert estimate.warnings == ()


def test_analytic_estimate_on_encoder_counts() -> None:
    """Two-stage estimate on 1°-truncated counts: k within 0.5 %, ωn within 3 %, ζ = 1 advice."""
    y = encoder(true_angles(PAPER, LAB1_U, 10))
    estimate = analytic_estimate(lab_run(u=LAB1_U, y_deg=y, ts_ms=10))
    assert_allclose(estimate.k, 8.34, rtol=5e-3)
    assert_allclose(estimate.wn_rad_s, 40.0, rtol=3e-2)
    codes = [w.code for w in estimate.warnings]
    assert codes == ["deadzone_not_identifiable", "settling_formula_not_applicable"]


def test_truncated_counts_bias_the_lag_without_the_half_degree() -> None:
    """Without +0.5° the lag is 0.5°/(k·A) too long and ωn comes out several % low."""
    y = encoder(true_angles(PAPER, LAB1_U, 10))
    run = lab_run(u=LAB1_U, y_deg=y, ts_ms=10)
    biased = analytic_estimate(run, truncated_encoder=False).wn_rad_s
    assert -0.10 < biased / 40.0 - 1.0 < -0.03


def test_fig3_models_overlay() -> None:
    """Model 1 (k/s) overshoots the angle by k·A·2ζ/ωn during a pulse; model 2 matches it."""
    ts_s = 0.01
    measured = true_angles(PAPER, LAB1_U, 10)
    model1 = simulate_integrator(LAB1_U, ts_s, 8.34)
    model2 = simulate_model(LAB1_U, ts_s, PAPER)
    assert_allclose(model2, measured, atol=1e-9)
    assert_allclose(model1[200] - measured[200], 8.34 * 20 * 0.05, rtol=1e-6)
    assert_allclose(model1[[499, 999]], measured[[499, 999]], rtol=1e-6)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"u": [1.0] * 10, "y_deg": list(range(10))}, "u"),
        ({"y_deg": np.arange(99.0)}, "y_deg"),
        ({"u": np.zeros(100)}, "u"),
        ({"y_deg": np.full(100, 5.0)}, "y_deg"),
        ({"u": np.r_[np.ones(99), np.nan]}, "u"),
        ({"y_deg": np.r_[np.arange(99.0), np.inf]}, "y_deg"),
        ({"ts_ms": 0}, "ts_ms"),
        ({"ts_ms": 2.5}, "ts_ms"),
        ({"ts_ms": None}, "ts_ms"),
        ({"ts_ms": None, "t_s": np.r_[0.0, np.cumsum(np.full(99, 0.01))] ** 1.1}, "t_s"),
        ({"t_s": np.arange(100) * 0.01}, "t_s"),
        ({"u": [[1.0, 2.0]] * 50}, "u"),
        ({"u": ["a"] * 100}, "u"),
    ],
)
def test_bad_runs_are_refused_naming_the_field(kwargs: dict[str, object], field: str) -> None:
    """Too few samples, no excitation, non-finite data, lengths or time bases that disagree."""
    data: dict[str, object] = {"u": np.ones(100), "y_deg": np.arange(100.0), "ts_ms": 10}
    data.update(kwargs)
    with pytest.raises(LabInputError) as caught:
        lab_run(**data)
    assert caught.value.field == field


def test_uniform_time_base_gives_the_period() -> None:
    """``t_s`` instead of ``ts_ms``: the period is its (uniform) step."""
    run = lab_run(u=np.ones(100), y_deg=np.arange(100.0), t_s=5.0 + np.arange(100) * 0.004)
    assert_allclose(run.ts_s, 0.004, rtol=1e-9)


def test_area_method_needs_rest_after_a_pulse() -> None:
    """A run that never rests has no area estimate."""
    run = lab_run(u=np.ones(100), y_deg=np.arange(100.0), ts_ms=10)
    with pytest.raises(LabInputError) as caught:
        area_estimate(run)
    assert caught.value.field == "u"
