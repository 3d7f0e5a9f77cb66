"""LinearPlant.sampling, the model plant's fused responder, is bit-identical to ``advance``.

simulate() answers the runtime through ``LinearPlant.sampling``; the reference here is the plain
loop of ``ControllerRuntime.step`` and ``LinearPlant.advance``. Logs, readings and the final
plant state are compared by their bytes (so -0.0 ≠ 0.0 and NaN payloads count).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from app.labs.compile import compile_design, compile_open_loop, compile_pid
from app.labs.estimator import design_estimator
from app.labs.linear_plant import MAX_CACHED_POWERS, LinearPlant
from app.labs.pid import PidGains
from app.labs.plant import PlantModel
from app.labs.predict import predict
from app.labs.statespace import PoleSpec, design_discrete
from hardware.control.references import Chirp, Pulse, Ramp, Reference, Sine, Step
from hardware.control.runtime import ControllerRuntime, samples_to_columns
from hardware.control.spec import Limits, LtiController, RunSpec
from hardware.sim.loop import Plant, simulate
from hardware.sim.plant import NxtPlant, params_for_model

PAPER = PlantModel.paper()
MODELS = {
    "paper": (PAPER, 100),
    "deadzone": (PlantModel(8.34, 1.0, 40.0, deadzone=3.0), 100),
    "underdamped-dz": (PlantModel(6.0, 0.3, 25.0, deadzone=0.7), 100),
    "undamped": (PlantModel(9.0, 0.0, 35.0), 100),
    "unsaturated": (PAPER, None),
}
DIVERGING = LtiController(  # x doubles every sample: u_cmd overflows to inf
    np.array([[2.0]]),
    np.array([[1.0, 0.0]]),
    np.array([[1.0]]),
    np.zeros((1, 2)),
    np.zeros((1, 1)),
    np.zeros(1),
)


def _state_space(ts_ms: int, gamma: float = 10.0) -> LtiController:
    design = design_discrete(PAPER, PoleSpec(0.5, 40.0, 60.0), ts_ms)
    return compile_design(design, design_estimator(design, gamma=gamma))


def _specs() -> dict[str, RunSpec]:
    specs = {}
    for ts in (1, 5, 10):
        specs[f"open-{ts}"] = RunSpec(ts, 3.0, Pulse(20.0, 0.5, 1.0), compile_open_loop())
        specs[f"p-sat-{ts}"] = RunSpec(ts, 2.0, Step(500.0), compile_pid(PidGains(2.0), ts))
        specs[f"p-dz-{ts}"] = RunSpec(ts, 2.0, Step(3.0), compile_pid(PidGains(0.5), ts))
        specs[f"pi-ramp-{ts}"] = RunSpec(ts, 3.0, Ramp(100.0), compile_pid(PidGains(0.5, 5.0), ts))
        pid = compile_pid(PidGains(0.5, 2.0, 0.01), ts)
        specs[f"pid-sine-{ts}"] = RunSpec(ts, 2.0, Sine(30.0, 1.5), pid)
        specs[f"sf-{ts}"] = RunSpec(ts, 3.0, Pulse(20.0, 0.5, 1.0), _state_space(ts))
        specs[f"sf-slow-{ts}"] = RunSpec(ts, 2.0, Step(-45.0, 0.1), _state_space(ts, 0.84))
        specs[f"p-unstable-{ts}"] = RunSpec(ts, 2.0, Step(10.0), compile_pid(PidGains(10.0), ts))
        pi = compile_pid(PidGains(0.5, 10.0), ts)
        specs[f"pi-unstable-{ts}"] = RunSpec(ts, 4.0, Ramp(40.0), pi, Limits(60))
        limit = Limits(max_angle_deg=200.0)
        specs[f"limit-{ts}"] = RunSpec(ts, 3.0, Step(300.0), compile_pid(PidGains(1.0), ts), limit)
        specs[f"chirp-{ts}"] = RunSpec(ts, 2.0, Chirp(40.0, 0.5, 8.0, 2.0), compile_open_loop())
        orders = [
            specs[f"{name}-{ts}"].controller.order
            for name in ("p-sat", "pi-ramp", "pid-sine", "sf")
        ]
        assert orders == [0, 1, 2, 3]
    specs["nonfinite-1"] = RunSpec(1, 1.5, Step(1.0), DIVERGING)
    specs["too-short"] = RunSpec(10, 0.004, Step(10.0))
    return specs


SPECS = _specs()


def _reference_simulate(spec: RunSpec, plant: Plant) -> tuple[Any, ...]:
    """simulate() as the plain loop of step() and advance(); outcome, reason, log."""
    runtime = ControllerRuntime(spec)
    plant.reset()
    for k in range(runtime.n_samples if not runtime.done else 0):
        u = runtime.step(runtime.time_of(k), float(plant.angle_deg)).u
        if runtime.done:
            break
        plant.advance(u, spec.ts_ms)
    plant.stop()
    return runtime.outcome, runtime.reason, samples_to_columns(runtime.samples)


def _state(plant: LinearPlant) -> tuple[bytes, int]:
    """The whole plant state: θ, ω, α as bytes, and the applied power."""
    return np.array([plant._th, plant._w, plant._acc], dtype=np.float64).tobytes(), plant.power


def _plant(model_name: str) -> LinearPlant:
    model, power_max = MODELS[model_name]
    return LinearPlant(model, power_max)


@pytest.mark.parametrize("model_name", list(MODELS))
@pytest.mark.parametrize("spec", list(SPECS.values()), ids=list(SPECS))
def test_simulate_is_bit_identical_to_the_plain_loop(spec: RunSpec, model_name: str) -> None:
    """Same outcome, reason, log bytes and final plant state as step() + advance()."""
    fast_plant, plain_plant = _plant(model_name), _plant(model_name)
    fast = simulate(spec, fast_plant)
    outcome, reason, columns = _reference_simulate(spec, plain_plant)
    assert (fast.outcome, fast.reason) == (outcome, reason)
    assert fast.columns.tobytes() == columns.tobytes() and fast.columns.shape == columns.shape
    assert _state(fast_plant) == _state(plain_plant)


def test_simulate_takes_the_fused_path(monkeypatch: pytest.MonkeyPatch) -> None:
    """simulate() answers the runtime through LinearPlant.sampling, never through advance."""
    plant = LinearPlant(PAPER)

    def refuse(u_power: int, n_ms: int) -> None:
        raise AssertionError("advance called")

    monkeypatch.setattr(plant, "advance", refuse)
    assert simulate(SPECS["sf-10"], plant).outcome == "completed"


def test_the_specs_reach_the_cases_they_name() -> None:
    """Saturation, the dead zone, the angle limit, a non-finite command and a limit cycle
    (kp = 10 is unstable, the saturation bounds it) really happen."""
    assert np.abs(simulate(SPECS["p-sat-10"], _plant("paper")).columns[3]).max() == 100
    stuck = simulate(SPECS["p-dz-1"], _plant("deadzone")).columns  # u = 2 < dead zone 3
    assert stuck[3].max() == 2 and not stuck[2].any()
    assert "exceeded the limit" in (simulate(SPECS["limit-5"], _plant("paper")).reason or "")
    assert "not finite" in (simulate(SPECS["nonfinite-1"], _plant("paper")).reason or "")
    unstable = simulate(SPECS["p-unstable-10"], _plant("paper")).columns[2]
    assert np.ptp(unstable[-100:]) > 20.0  # around a 10° step


@pytest.mark.parametrize("model_name", list(MODELS))
@pytest.mark.parametrize("ts_ms", [1, 5, 10, 37])
def test_sampling_equals_advance(model_name: str, ts_ms: int) -> None:
    """respond(u) is advance(u, Ts) then the reading, across several sampling contexts."""
    gen = np.random.default_rng(ts_ms)
    powers: list[Any] = gen.integers(-400, 401, size=1200).tolist()
    powers[300:600] = np.repeat(gen.integers(-5, 6, size=30), 10).tolist()  # the dead zone
    powers[700:720] = [np.int64(-7), True, 2.9, -0.0, 1e3, *range(100, 115)]
    fast, plain = _plant(model_name), _plant(model_name)
    fast_y, plain_y = [], []
    for part in np.split(np.arange(len(powers)), [100, 101, 650]):
        with fast.sampling(ts_ms) as respond:
            fast_y += [respond(powers[i]) for i in part]
        for i in part:
            plain.advance(powers[i], ts_ms)
            plain_y.append(float(plain.angle_deg))
        assert _state(fast) == _state(plain)
    assert np.array(fast_y).tobytes() == np.array(plain_y).tobytes()
    assert all(type(y) is float for y in fast_y)


def test_more_powers_than_the_cache_holds() -> None:
    """Without saturation every power is new: past the cache size the results still agree."""
    powers = np.random.default_rng(3).integers(-(10**6), 10**6, size=3 * MAX_CACHED_POWERS)
    fast, plain = LinearPlant(PAPER, None), LinearPlant(PAPER, None)
    with fast.sampling(2) as respond:
        fast_y = [respond(int(u)) for u in powers]
    plain_y = []
    for u in powers:
        plain.advance(int(u), 2)
        plain_y.append(float(plain.angle_deg))
    assert np.array(fast_y).tobytes() == np.array(plain_y).tobytes()
    assert _state(fast) == _state(plain)


def _failure(plant: LinearPlant, powers: list[Any], ts_ms: int, fused: bool) -> str:
    """Feed ``powers`` until one raises; the exception's type."""
    try:
        if fused:
            with plant.sampling(ts_ms) as respond:
                for u in powers:
                    respond(u)
        else:
            for u in powers:
                plant.advance(u, ts_ms)
                float(plant.angle_deg)
    except (ArithmeticError, ValueError, TypeError) as err:
        return type(err).__name__
    return "none"


@pytest.mark.parametrize(
    ("powers", "ts_ms"),
    [
        ([5, 10**400], 10),  # float(u) overflows after the power is set
        ([5, 10**308, 10**308, 3], 10),  # the state overflows: floor(inf)
        ([5, math.nan], 10),  # int(nan)
        ([5, "7"], 10),  # not a number: int() accepts it, the dead zone does not
        ([5, 6], -1),  # a negative period
    ],
)
def test_errors_leave_the_same_state(powers: list[Any], ts_ms: int) -> None:
    """An exception surfaces at the same call with the same plant state as ``advance``."""
    for model_name in ("unsaturated", "deadzone"):
        fast, plain = _plant(model_name), _plant(model_name)
        assert _failure(fast, powers, ts_ms, True) == _failure(plain, powers, ts_ms, False)
        assert _state(fast) == _state(plain)


def test_zero_period_only_sets_the_power() -> None:
    """``sampling(0)``: as ``advance(u, 0)``, the power changes and nothing moves."""
    plant = LinearPlant(PAPER)
    plant.advance(50, 100)
    before = _state(plant)[0]
    with plant.sampling(0) as respond:
        assert respond(-30) == float(plant.angle_deg)
    assert _state(plant) == (before, -30)


def test_a_subclass_keeps_its_own_advance() -> None:
    """A subclass that overrides ``advance`` is answered through it, not the fused path."""

    class Braked(LinearPlant):
        def advance(self, u_power: int, n_ms: int) -> None:
            super().advance(u_power // 2, n_ms)

    spec = SPECS["pi-ramp-10"]
    halved = simulate(spec, Braked(PAPER))
    assert halved.columns.tobytes() == _reference_simulate(spec, Braked(PAPER))[2].tobytes()
    assert halved.columns.tobytes() != simulate(spec, LinearPlant(PAPER)).columns.tobytes()


@pytest.mark.parametrize("ts_ms", [10, 1])
def test_the_bench_predictions_are_bit_identical(ts_ms: int) -> None:
    """bench/labs_speed.py's experiments, through predict(), on the model and faithful plants."""
    design = design_discrete(PAPER, PoleSpec(0.5, 40.0, 60.0), ts_ms)
    estimator = design_estimator(design, gamma=10.0)
    experiments: list[tuple[LtiController, Reference]] = [
        (compile_pid(PidGains(0.5, ki=5.0), ts_ms), Ramp(100.0)),
        (compile_design(design, estimator), Pulse(20.0, 2.5, 5.0)),
    ]
    for controller, reference in experiments:
        spec = RunSpec(ts_ms, 10.0, reference, controller)
        model = predict(spec, PAPER, faithful=False).result
        assert model.columns.tobytes() == _reference_simulate(spec, LinearPlant(PAPER))[2].tobytes()
        faithful = predict(spec, PAPER, faithful=True).result
        plant = NxtPlant(params_for_model(PAPER.k, PAPER.wn_rad_s))
        assert faithful.columns.tobytes() == _reference_simulate(spec, plant)[2].tobytes()
