"""The simulated motor against the paper's model and closed-form responses."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from hardware.sim.motor import MotorParams, SimMotor, spread_params

K, WN = 8.34, 40.0


def _hold(motor: SimMotor, u: int, ms: int) -> list[float]:
    speeds = []
    for _ in range(ms):
        motor.step_ms(u)
        speeds.append(motor.speed_deg_s)
    return speeds


def test_pulse_area_is_k_times_effective_amplitude_times_width() -> None:
    """A 20-unit, 2.5 s pulse gains k·(20 − d)·2.5 = 396.15° once the motor has stopped."""
    motor = SimMotor()
    for _ in range(2):
        _hold(motor, 20, 2500)
        _hold(motor, 0, 2500)
    assert motor.true_angle_deg == pytest.approx(2 * K * 19 * 2.5, abs=0.01)
    assert motor.angle_deg == 792


def test_speed_step_response_is_critically_damped_second_order() -> None:
    """ω(t) = k·v·(1 − (1 + ωn t)e^(−ωn t)), also as python-control computes it."""
    motor = SimMotor(MotorParams(dead_zone=0.0))
    speeds = np.array(_hold(motor, 50, 300))
    t = np.arange(1, 301) / 1000
    closed_form = K * 50 * (1 - (1 + WN * t) * np.exp(-WN * t))
    assert_allclose(speeds, closed_form, rtol=1e-9, atol=1e-9)
    g = control.tf([WN**2], [1, 2 * WN, WN**2])
    reference = np.asarray(control.step_response(g, T=np.concatenate([[0.0], t])).outputs)
    assert_allclose(speeds, K * 50 * reference[1:], rtol=1e-6, atol=1e-6)


def test_angle_of_a_step_lags_the_ideal_integrator_by_2_over_wn() -> None:
    """θ(t) = k·v·(t − (2 − (2 + ωn t)e^(−ωn t))/ωn): the asymptote lags by 2ζ/ωn = 50 ms."""
    motor = SimMotor()
    _hold(motor, 31, 1000)
    v, t = 30.0, 1.0
    expected = K * v * (t - (2 - (2 + WN * t) * math.exp(-WN * t)) / WN)
    assert motor.true_angle_deg == pytest.approx(expected, rel=1e-9)
    assert motor.true_angle_deg == pytest.approx(K * v * (t - 0.05), rel=1e-9)


def test_power_saturates_at_100() -> None:
    """Power beyond ±100 acts as ±100: steady speed k·(100 − d)."""
    motor = SimMotor()
    assert _hold(motor, 250, 1000)[-1] == pytest.approx(K * 99, rel=1e-9)
    assert motor.power == 100
    motor.reset()
    assert _hold(motor, -250, 1000)[-1] == pytest.approx(-K * 99, rel=1e-9)


def test_dead_zone_swallows_small_inputs_symmetrically() -> None:
    """|u| ≤ d does not move the motor; ±u move it by mirror-image angles."""
    motor = SimMotor()
    for u in (1, -1, 0):
        _hold(motor, u, 500)
    assert motor.true_angle_deg == 0.0
    _hold(motor, 12, 400)
    forward = motor.true_angle_deg
    motor.reset()
    _hold(motor, -12, 400)
    assert motor.true_angle_deg == pytest.approx(-forward, rel=1e-12)
    assert forward == pytest.approx(K * 11 * (0.4 - (2 - (2 + 16) * math.exp(-16)) / WN))


def test_encoder_floors_the_true_angle() -> None:
    """The encoder counts whole degrees, truncated toward −∞."""
    motor = SimMotor()
    _hold(motor, -3, 25)
    true = motor.true_angle_deg
    assert -1.0 < true < 0.0
    assert motor.angle_deg == -1
    assert isinstance(motor.angle_deg, int)
    _hold(motor, 0, 200)
    _hold(motor, 40, 50)
    assert motor.angle_deg == math.floor(motor.true_angle_deg)


def test_reset_returns_to_rest_and_runs_are_deterministic() -> None:
    """Two motors fed the same inputs agree exactly; reset restores rest at 0°."""
    a, b = SimMotor(), SimMotor()
    for motor in (a, b):
        for u in (30, -70, 5, 100):
            _hold(motor, u, 137)
    assert a.true_angle_deg == b.true_angle_deg
    a.reset()
    assert (a.true_angle_deg, a.speed_deg_s, a.angle_deg, a.power) == (0.0, 0.0, 0, 0)


def test_stop_sets_power_zero_without_advancing_time() -> None:
    """stop() zeroes the applied power and leaves the angle alone."""
    motor = SimMotor()
    _hold(motor, 60, 10)
    angle = motor.true_angle_deg
    motor.stop()
    assert (motor.power, motor.true_angle_deg) == (0, angle)


def test_spread_params_are_seeded_and_bounded() -> None:
    """Per-station spread is reproducible and within k ±10 %, ωn ±15 %."""
    assert spread_params(3) == spread_params(3)
    assert spread_params(3) != spread_params(4)
    for seed in range(50):
        params = spread_params(seed)
        assert 0.9 * K <= params.k_deg_s <= 1.1 * K
        assert 0.85 * WN <= params.wn_rad_s <= 1.15 * WN
        assert (params.zeta, params.dead_zone) == (1.0, 1.0)
