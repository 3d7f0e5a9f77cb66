"""Lab 1 on the demo stations: the friction fit recovers each simulated motor's linear core.

The paper's pulse run (20 units, 2.5 s on / 2.5 s off, 10 s at Ts = 10 ms) is simulated
directly on each demo station's motor (``NxtPlant.from_seed``, the plant the virtual bricks
use; seeds 1–15 are S01–S15) and fitted as the API fits a stored run by default.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from app.demo import N_STATIONS
from app.labs.fit import FitResult, fit_model
from app.labs.fit_uncertainty import Z_95
from app.labs.friction_sim import friction_response
from hardware.control.references import Pulse
from hardware.control.spec import RunSpec
from hardware.sim.battery import BatteryParams
from hardware.sim.loop import simulate
from hardware.sim.plant import NxtPlant, PlantParams, spread_params

PAPER_RUN = RunSpec(ts_ms=10, duration_s=10.0, reference=Pulse(20.0, 2.5, 5.0))
SEEDS = range(1, N_STATIONS + 1)


def _station_fit(seed: int, *, friction: bool = True) -> FitResult:
    """The default fit of the paper's pulse run on station ``seed``."""
    _, _, y, u = simulate(PAPER_RUN, NxtPlant.from_seed(seed)).columns
    return fit_model(u=u, y_deg=y, ts_ms=PAPER_RUN.ts_ms, friction=friction)


def _true_model_rms(seed: int) -> float:
    """The residual RMS [deg] the station's own motor leaves on its readings (the true angle
    against the +0.5°-corrected encoder): what quantization alone costs, 0.22–0.40° on the
    demo stations, since each rest stretch repeats one reading's error for 2.5 s."""
    _, _, y, u = simulate(PAPER_RUN, NxtPlant.from_seed(seed)).columns
    plant, angles = NxtPlant.from_seed(seed), []
    for value in u:
        angles.append(plant.true_angle_deg)
        plant.advance(int(value), PAPER_RUN.ts_ms)
    corrected = y - y[0]
    corrected[1:] += 0.5
    return float(np.sqrt(np.mean((corrected - (np.array(angles) - angles[0])) ** 2)))


@pytest.mark.parametrize("seed", SEEDS)
def test_the_friction_fit_recovers_each_stations_linear_core(seed: int) -> None:
    """ζ, fitted (not held), within 0.1 of the core's 1 and ωn within 10 %; the residual is
    the quantization's (within 0.05° of what the station's own motor leaves, where the linear
    fit leaves 0.4–0.7°): the fit does not bend its transients to the rest readings' errors."""
    truth = spread_params(seed)
    fit = _station_fit(seed)
    assert fit.friction and fit.sigma.zeta is not None
    assert abs(fit.model.zeta - 1.0) <= 0.1
    assert_allclose(fit.model.wn_rad_s, truth.wn_rad_s, rtol=0.10)
    assert 0.5 * truth.friction.coulomb < fit.model.deadzone < 1.5 * truth.friction.coulomb
    assert fit.residual_rms_deg < _true_model_rms(seed) + 0.05


def test_the_friction_fit_recovers_the_nominal_stations_linear_core() -> None:
    """The nominal station (no spread), where fitting every reading alike gave ζ 1.11 and ωn
    +10 %: ζ within 0.1 of 1, ωn within 10 % of 40 rad/s."""
    _, _, y, u = simulate(PAPER_RUN, NxtPlant()).columns
    fit = fit_model(u=u, y_deg=y, ts_ms=PAPER_RUN.ts_ms, friction=True)
    assert abs(fit.model.zeta - 1.0) <= 0.1
    assert_allclose(fit.model.wn_rad_s, PlantParams().wn_rad_s, rtol=0.10)


def test_the_friction_fit_finds_a_zeta_other_than_one() -> None:
    """The fit does not stick at ζ = 1: a friction motor with unequal lags (ζ = 1.5, ωn = 40),
    0.3° of noise and a truncating encoder gives ζ well above 1 (1.35: the 20-unit pulses'
    short transients tie ζ to ωn), with the 95 % intervals of ζ and ωn around the truth."""
    u = np.where(np.arange(1000) % 500 < 250, 20.0, 0.0)
    angles = friction_response(u, 0.01, 9.5, 2.0 * np.arccosh(1.5), 40.0, 2.5, 7.0)
    noise = np.random.default_rng(1).normal(0.0, 0.3, len(u))
    fit = fit_model(u=u, y_deg=np.floor(angles + noise), ts_ms=10, friction=True)
    assert fit.sigma.zeta is not None
    assert fit.model.zeta > 1.25
    assert abs(fit.model.zeta - 1.5) <= Z_95 * fit.sigma.zeta
    assert abs(fit.model.wn_rad_s - 40.0) <= Z_95 * fit.sigma.wn_rad_s


def test_the_95_percent_intervals_cover_the_truth_on_every_station() -> None:
    """ωn ± 1.96 σ and ζ ± 1.96 σ (residual-based, with the battery sag's model error) contain
    the station's ωn and ζ = 1 on all 15 stations; ωn's is no wider than ±40 % anywhere (±17 % at
    most, on S12)."""
    missed = []
    for seed in SEEDS:
        fit = _station_fit(seed)
        assert fit.sigma.zeta is not None
        error = abs(fit.model.wn_rad_s - spread_params(seed).wn_rad_s)
        if error > Z_95 * fit.sigma.wn_rad_s or fit.model.zeta - 1.0 > Z_95 * fit.sigma.zeta:
            missed.append(seed)
        assert Z_95 * fit.sigma.wn_rad_s < 0.40 * fit.model.wn_rad_s
    assert missed == []


def test_the_linear_fit_on_a_station_warns_that_the_wn_methods_disagree() -> None:
    """On S01 the linear fit's ζ comes out near 0.64 and the three ways to ωn disagree by over
    10 %: the warning says so with the figures; ζ and ωn also trade off."""
    fit = _station_fit(1, friction=False)
    assert fit.model.zeta < 0.8
    assert fit.wn_methods is not None
    spread = fit.wn_methods.spread()
    assert spread is not None and spread > 0.10
    (warning,) = [w for w in fit.warnings if w.code == "wn_methods_disagree"]
    assert f"{spread * 100:.0f} %" in warning.message
    assert f"{fit.model.wn_rad_s:.1f}" in warning.message


def test_no_disagreement_warning_on_a_motor_without_friction() -> None:
    """The paper's linear motor (no friction, no backlash) with ζ = 1 fixed, as the worksheet
    does it: the fit and 2/lag agree within 10 %, no warning (ζ free, the 1° quantization alone
    spreads them by 11 %, and the warning is right to fire)."""
    plant = NxtPlant(PlantParams.linear())
    _, _, y, u = simulate(PAPER_RUN, plant).columns
    fit = fit_model(u=u, y_deg=y, ts_ms=10, zeta=1.0)
    assert fit.wn_methods is not None
    spread = fit.wn_methods.spread()
    assert spread is not None and spread < 0.10
    assert "wn_methods_disagree" not in [w.code for w in fit.warnings]


@pytest.mark.parametrize("ts_ms", [10, 1])
def test_the_friction_model_is_the_simulators_motor_without_ripple_backlash_and_sag(
    ts_ms: int,
) -> None:
    """With uniform friction, no play and a stiff battery the simulated motor's true angle is
    the model's to 1e−9°, through breakaways, stops and a reversal."""
    seed = spread_params(2)
    params = replace(
        seed,
        backlash_deg=0.0,
        friction=replace(seed.friction, ripple=0.0),
        battery=BatteryParams(internal_ohm=0.0),
    )
    n = 6000 // ts_ms
    t_ms = np.arange(n) * ts_ms
    u = np.select([t_ms < 1500, (t_ms >= 3000) & (t_ms < 4500)], [25.0, -40.0], 0.0)
    plant, angles = NxtPlant(params), []
    for value in u:
        angles.append(plant.true_angle_deg)
        plant.advance(int(value), ts_ms)
    fr = params.friction
    model = friction_response(
        u, ts_ms / 1000.0, params.k_deg_s, 0.0, params.wn_rad_s, fr.coulomb, fr.breakaway
    )
    assert_allclose(model, angles, atol=1e-9)
