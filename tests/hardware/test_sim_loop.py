"""The fast closed-loop helper runs the runtime exactly as the simulated station does."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from hardware.control.references import Pulse, Step
from hardware.control.runtime import ControllerRuntime, samples_to_columns
from hardware.control.spec import Limits, LtiController, RunSpec
from hardware.sim.loop import simulate
from hardware.sim.plant import NxtPlant, PlantParams

LAB1 = RunSpec(ts_ms=10, duration_s=10.0, reference=Pulse(20.0, 2.5, 5.0))


def _p_controller(kp: float) -> LtiController:
    empty = np.zeros((0, 0))
    d = np.array([[kp, -kp]])
    return LtiController(
        empty, np.zeros((0, 2)), np.zeros((1, 0)), d, np.zeros((0, 1)), np.zeros(0)
    )


def _station_columns(spec: RunSpec, plant: NxtPlant) -> np.ndarray:
    """The loop of SimDevice._advance: sample, then Ts calls of step_ms."""
    runtime = ControllerRuntime(spec)
    plant.reset()
    while not runtime.done:
        u = runtime.step(runtime.time_of(len(runtime.samples)), float(plant.angle_deg)).u
        if runtime.done:
            break
        for _ in range(spec.ts_ms):
            plant.step_ms(u)
    return samples_to_columns(runtime.samples)


def test_open_loop_pulse_has_station_semantics() -> None:
    """Lab 1: 1000 samples at t = k·Ts, u = r, y the integer encoder, area k·A·width."""
    result = simulate(LAB1, NxtPlant(PlantParams.linear()))
    t, r, y, u = result.columns
    assert result.outcome == "completed"
    assert result.n_samples == 1000
    assert_array_equal(t, np.arange(1000) * 10 / 1000)
    assert_array_equal(u, r)
    assert set(np.unique(r)) == {0.0, 20.0}
    assert_array_equal(y, np.floor(y))
    assert y[-1] == pytest.approx(2 * 8.34 * 20 * 2.5, abs=1.0)  # 834°, floored


@pytest.mark.parametrize("spec", [LAB1, RunSpec(10, 5.0, Step(200.0), _p_controller(0.5))])
def test_simulate_equals_the_station_loop(spec: RunSpec) -> None:
    """Same samples as stepping the plant 1 ms at a time like SimDevice, friction included."""
    fast = simulate(spec, NxtPlant.from_seed(3))
    assert_array_equal(fast.columns, _station_columns(spec, NxtPlant.from_seed(3)))


def test_p_loop_settles_short_of_the_step_because_of_friction() -> None:
    """kp = 0.5 on a 200° step: the motor sticks once |u| falls under the breakaway."""
    result = simulate(RunSpec(10, 5.0, Step(200.0), _p_controller(0.5)), NxtPlant())
    error = 200.0 - result.columns[2, -1]
    assert 0.0 < error < 25.0
    assert np.all(result.columns[2, -100:] == result.columns[2, -1])


def test_angle_limit_stops_the_run_early() -> None:
    """Past max_angle_deg the runtime stops the run; the plant is left at power 0."""
    spec = RunSpec(10, 10.0, Step(100.0), limits=Limits(max_angle_deg=300.0))
    plant = NxtPlant()
    result = simulate(spec, plant)
    assert result.outcome == "stopped"
    assert result.reason is not None and "limit" in result.reason
    assert result.n_samples < 1000
    assert plant.power == 0
