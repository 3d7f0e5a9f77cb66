"""The faithful plant: the linear core against closed forms, then friction, backlash, faults."""

from __future__ import annotations

import itertools
import math
import random

import control
import numpy as np
import pytest
import scipy.linalg
from numpy.testing import assert_allclose

from hardware.sim.battery import LOW_V, BatteryParams, gain_factor
from hardware.sim.friction import FrictionMap, FrictionParams
from hardware.sim.plant import Fault, NxtPlant, PlantParams, spread_params

K, WN = 8.34, 40.0


def _speeds(plant: NxtPlant, u: int, ms: int) -> list[float]:
    speeds = []
    for _ in range(ms):
        plant.step_ms(u)
        speeds.append(plant.speed_deg_s)
    return speeds


def _zoh_angles(inputs: list[int]) -> np.ndarray:
    """The paper's model, state [θ, ω, ω'], exact zoh at 1 ms by scipy's matrix exponential."""
    augmented = np.zeros((4, 4))
    augmented[:3, :3] = np.array([[0, 1, 0], [0, 0, 1], [0, -(WN**2), -2 * WN]])
    augmented[2, 3] = K * WN**2
    block = scipy.linalg.expm(augmented * 0.001)
    x, angles = np.zeros(3), []
    for u in inputs:
        x = block[:3, :3] @ x + block[:3, 3] * u
        angles.append(x[0])
    return np.array(angles)


def test_linear_speed_step_is_critically_damped() -> None:
    """ω(t) = k·v·(1 − (1 + ωn t)e^(−ωn t)), also as python-control computes it."""
    speeds = np.array(_speeds(NxtPlant(PlantParams.linear()), 50, 300))
    t = np.arange(1, 301) / 1000
    assert_allclose(speeds, K * 50 * (1 - (1 + WN * t) * np.exp(-WN * t)), rtol=1e-9, atol=1e-9)
    g = control.tf([WN**2], [1, 2 * WN, WN**2])
    reference = np.asarray(control.step_response(g, T=np.concatenate([[0.0], t])).outputs)
    assert_allclose(speeds, K * 50 * reference[1:], rtol=1e-6, atol=1e-6)


def test_linear_angle_equals_scipy_zoh_for_any_input() -> None:
    """Random integer inputs held 1 ms: the angle equals the expm-discretized paper model."""
    rng = random.Random(1)
    inputs = [rng.randint(-100, 100) for _ in range(2000)]
    plant = NxtPlant(PlantParams.linear())
    angles = []
    for u in inputs:
        plant.step_ms(u)
        angles.append(plant.true_angle_deg)
    assert_allclose(angles, _zoh_angles(inputs), rtol=1e-9, atol=1e-8)


def test_linear_pulse_gains_k_times_amplitude_times_width() -> None:
    """Two 20-unit, 2.5 s pulses gain 2·k·A·width = 834° once the motor has stopped."""
    plant = NxtPlant(PlantParams.linear())
    for _ in range(2):
        plant.advance(20, 2500)
        plant.advance(0, 2500)
    assert plant.true_angle_deg == pytest.approx(2 * K * 20 * 2.5, abs=1e-6)
    assert plant.angle_deg == math.floor(plant.true_angle_deg)


@pytest.mark.parametrize(
    "params", [PlantParams.linear(), PlantParams()], ids=["linear", "faithful"]
)
def test_advance_equals_repeated_step_ms(params: PlantParams) -> None:
    """advance(u, n) integrates exactly what n calls of step_ms(u) do."""
    rng = random.Random(2)
    whole, stepped = NxtPlant(params), NxtPlant(params)
    for _ in range(300):
        u, n = rng.randint(-30, 30), rng.choice([1, 3, 10, 25])
        whole.advance(u, n)
        for _ in range(n):
            stepped.step_ms(u)
        assert whole.true_angle_deg == pytest.approx(stepped.true_angle_deg, abs=1e-9)
        assert whole.speed_deg_s == pytest.approx(stepped.speed_deg_s, abs=1e-9)


def test_power_saturates_and_the_encoder_is_an_integer() -> None:
    """Power beyond ±100 acts as ±100; the reading is the int floor of the angle."""
    plant = NxtPlant(PlantParams.linear())
    plant.advance(-250, 1000)
    assert plant.power == -100
    assert plant.speed_deg_s == pytest.approx(-K * 100, rel=1e-9)
    assert isinstance(plant.angle_deg, int)
    assert plant.angle_deg == math.floor(plant.true_angle_deg)


def test_power_below_breakaway_never_moves() -> None:
    """From rest, a power just under the local breakaway level moves nothing at all."""
    plant = NxtPlant()
    level = FrictionMap(plant.params.friction).static(0)
    for u in (math.ceil(level) - 1, 4, -4):
        plant.advance(u, 5000)
        assert plant.true_angle_deg == 0.0
        assert plant.speed_deg_s == 0.0
    plant.advance(math.ceil(level), 1000)
    assert plant.true_angle_deg > 10.0


def test_coasting_with_friction_stops_exactly_and_stays() -> None:
    """Power cut: the speed falls monotonically to exactly 0, never reverses, then stays put."""
    plant = NxtPlant()
    plant.advance(60, 1000)
    speeds = _speeds(plant, 0, 1000)
    assert speeds[-1] == 0.0
    assert all(b <= a for a, b in itertools.pairwise(speeds))
    assert min(speeds) == 0.0
    resting = plant.true_angle_deg
    plant.advance(0, 5000)
    assert plant.true_angle_deg == resting
    assert plant.stuck


def _fine_reference(plant: NxtPlant, inputs: list[int]) -> list[float]:
    """Brute force: 10 µs explicit steps of the same ODE with stick-slip, angle at each ms."""
    fr, k, p, dt = FrictionMap(plant.params.friction), plant.params.k_deg_s, 40.0, 1e-5
    th = w = a = 0.0
    angles = []
    for u in inputs:
        for _ in range(100):
            a += p * (u - a) * dt
            direction = (w > 0) - (w < 0) or fr.release(th, a)
            if direction == 0:
                continue
            w_new = w + p * (k * (a - direction * fr.coulomb(fr.sector(th, direction))) - w) * dt
            if w_new * direction < 0:  # speed through zero: the shaft stops
                w_new = 0.0
            th += 0.5 * (w + w_new) * dt
            w = w_new
        angles.append(th)
    return angles


def test_friction_events_match_a_brute_force_integration() -> None:
    """Stick, slip, reversals and sector changes agree with 10 µs steps of the same physics."""
    params = PlantParams(backlash_deg=0.0, battery=BatteryParams(internal_ohm=0.0))
    plant = NxtPlant(params)
    inputs = [u for u in (9, 6, 0, -12, 30, -4, 8) for _ in range(300)]
    angles = []
    for u in inputs:
        plant.step_ms(u)
        angles.append(plant.true_angle_deg)
    assert_allclose(angles, _fine_reference(plant, inputs), atol=0.01)


def test_without_ripple_a_ramp_breaks_away_once_and_never_stops() -> None:
    """Uniform levels: static > Coulomb gives one lurch at the breakaway, then smooth motion."""
    plant = NxtPlant(PlantParams(friction=FrictionParams(ripple=0.0)))
    speeds = np.array([s for u in range(12) for s in _speeds(plant, u, 1000)])
    first = int(np.argmax(speeds > 0))
    assert first // 1000 == 8  # the first integer power above 7
    assert np.all(speeds[first:] > 0)


def test_slow_power_ramp_breaks_away_then_shudders() -> None:
    """Open loop, +1 unit/s: stuck until the breakaway, then a speed that ripples with angle."""
    plant = NxtPlant()
    speeds = np.array([s for u in range(12) for s in _speeds(plant, u, 1000)])
    first = int(np.argmax(speeds > 0))
    level = FrictionMap(plant.params.friction).static(0)
    assert first // 1000 == math.ceil(level)
    second = speeds[first + 1000 : first + 2000]
    assert second.max() - second.min() > 0.25 * second.mean()


def test_slow_ramp_tracked_by_a_p_loop_sticks_and_slips() -> None:
    """Proportional control along a 5°/s ramp: the power creeps up, and the speed stops again
    and again (the low-power shudder)."""
    plant, stops, moving, u = NxtPlant(), 0, False, 0
    for ms in range(20_000):
        if ms % 10 == 0:
            u = round(0.5 * (5.0 * ms / 1000 - plant.angle_deg))
        plant.step_ms(u)
        if plant.speed_deg_s != 0.0:
            moving = True
        elif moving:
            stops, moving = stops + 1, False
    assert stops >= 3
    assert 80 <= plant.angle_deg <= 100


def test_backlash_loses_twice_the_play_at_a_reversal() -> None:
    """Forward then back: the output shaft misses 2 × 2° of the motor-side travel."""
    plant = NxtPlant(PlantParams(friction=FrictionParams.off()))
    plant.advance(30, 1000)
    plant.advance(0, 1000)
    forward_motor, forward_out = plant.true_angle_deg, plant.output_angle_deg
    assert forward_motor - forward_out == pytest.approx(2.0, abs=1e-9)
    plant.advance(-30, 500)
    plant.advance(0, 1000)
    back_motor = forward_motor - plant.true_angle_deg
    back_out = forward_out - plant.output_angle_deg
    assert back_motor - back_out == pytest.approx(4.0, abs=1e-9)


def test_same_seed_same_trace_other_seeds_spread_within_bounds() -> None:
    """A seed fixes a station's character: k within ±10 %, ωn within ±15 %."""
    traces: list[list[float]] = [[], []]
    for trace in traces:
        plant = NxtPlant.from_seed(7)
        for u in range(-50, 50):
            plant.advance(u, 10)
            trace.append(plant.true_angle_deg)
    assert traces[0] == traces[1]
    params = [spread_params(seed) for seed in range(200)]
    ks = np.array([p.k_deg_s for p in params]) / PlantParams().k_deg_s
    wns = np.array([p.wn_rad_s for p in params]) / WN
    assert np.all((ks >= 0.9) & (ks <= 1.1)) and np.ptp(ks) > 0.15
    assert np.all((wns >= 0.85) & (wns <= 1.15)) and np.ptp(wns) > 0.25
    assert len({(p.k_deg_s, p.wn_rad_s) for p in params}) == 200


def test_battery_sag_lowers_the_speed_under_load() -> None:
    """With a 40-unit brake, a 1 Ω battery sags and the motor runs slower than on a stiff one."""
    speeds = []
    for ohm in (0.0, 1.0):
        params = PlantParams(load=40.0, battery=BatteryParams(internal_ohm=ohm))
        plant = NxtPlant(params)
        plant.advance(100, 2000)
        speeds.append(plant.speed_deg_s)
        assert plant.battery_v == pytest.approx(7.5 if ohm == 0.0 else 6.8, abs=0.1)
    assert speeds[1] < 0.9 * speeds[0]


def test_gain_follows_the_battery_law() -> None:
    """k ∝ 1.089·Vb − 0.625: 8.34 at 7.5 V, about 170 rpm at power 100 on a fresh 9 V."""
    assert gain_factor(7.5) == 1.0
    plant = NxtPlant(PlantParams.linear())
    plant.set_battery(9.0)
    plant.advance(100, 1000)
    assert plant.speed_deg_s / 6.0 == pytest.approx(169.1, abs=0.2)  # rpm


def test_unplugged_motor_keeps_its_count() -> None:
    """Unplugged: no torque and a frozen encoder; plugged back, counting resumes from there."""
    plant = NxtPlant()
    plant.advance(50, 500)
    plant.set_fault(Fault.UNPLUGGED)
    frozen = plant.angle_deg
    plant.advance(50, 3000)
    assert plant.angle_deg == frozen
    assert plant.speed_deg_s == 0.0
    plant.set_fault(Fault.NONE)
    plant.advance(50, 500)
    assert plant.angle_deg > frozen + 100


def test_stall_blocks_the_shaft_and_draws_current() -> None:
    """Stall: the angle stays, the drive still builds up and the battery sags."""
    plant = NxtPlant()
    plant.advance(100, 200)
    plant.set_fault(Fault.STALL)
    angle = plant.true_angle_deg
    plant.advance(100, 1000)
    assert plant.true_angle_deg == angle
    assert plant.battery_v < LOW_V
    plant.set_fault(Fault.NONE)
    plant.advance(100, 100)
    assert plant.true_angle_deg > angle
