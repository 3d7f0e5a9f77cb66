"""The fast paths of simulate() are bit-identical to the plain loop of step() and advance().

``ControllerRuntime.run_loop`` (kernels per controller order, tabulated references) and
``plant_fast.sampling`` (NxtPlant in local variables) must not change a single bit of a log:
the virtual brick and the simulated station run the plain per-sample path and their logs are
compared with simulate()'s for equality. Floats are compared by their bytes (so -0.0 ≠ 0.0).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from hardware.control.reference_tables import tabulate
from hardware.control.references import Chirp, Pulse, Ramp, Reference, Sine, Step
from hardware.control.runtime import ControllerRuntime, dot, samples_to_columns
from hardware.control.spec import Limits, LtiController, RunSpec
from hardware.sim.battery import BatteryParams
from hardware.sim.friction import FrictionParams
from hardware.sim.loop import simulate
from hardware.sim.plant import Fault, NxtPlant, PlantParams
from hardware.sim.plant_fast import sampling

rng = np.random.default_rng(20240611)


def _lti(a: Any, b: Any, c: Any, d: Any, e: Any, x0: Any = None) -> LtiController:
    n = len(a)
    return LtiController(
        np.array(a, dtype=float).reshape(n, n),
        np.array(b, dtype=float).reshape(n, 2),
        np.array(c, dtype=float).reshape(1, n),
        np.array(d, dtype=float).reshape(1, 2),
        np.array(e, dtype=float).reshape(n, 1),
        np.array([0.0] * n if x0 is None else x0, dtype=float),
    )


def _random_lti(order: int, seed: int, radius: float = 0.95) -> LtiController:
    """A random controller of ``order`` states with spectral radius ``radius``."""
    gen = np.random.default_rng(seed)
    a = gen.normal(size=(order, order))
    a *= radius / max(abs(np.linalg.eigvals(a)))
    b = gen.normal(size=(order, 2)) * 0.05
    c, e = gen.normal(size=(1, order)), gen.normal(size=(order, 1)) * 0.01
    return _lti(a, b, c, [[0.3, -0.3]], e, gen.normal(size=order) * 0.1)


def _p(kp: float) -> LtiController:
    return _lti([], [], [], [[kp, -kp]], [])


def _pi(kp: float, ki: float, ts_s: float) -> LtiController:
    return _lti([[1.0]], [[ts_s, -ts_s]], [[ki]], [[kp, -kp]], [[0.0]])


UNSTABLE = _lti([[2.0]], [[1.0, 0.0]], [[1.0]], [[0.0, 0.0]], [[0.0]])  # overflows to inf


def _specs() -> dict[str, RunSpec]:
    specs = {}
    for ts in (1, 5, 10):
        specs[f"pulse-{ts}"] = RunSpec(ts, 6.0, Pulse(20.0, 2.5, 5.0))
        specs[f"p-{ts}"] = RunSpec(ts, 3.0, Step(200.0), _p(0.5))
        specs[f"pi-{ts}"] = RunSpec(ts, 3.0, Step(90.0, 0.5), _pi(0.4, 0.8, ts / 1000))
        specs[f"lti3-{ts}"] = RunSpec(ts, 3.0, Sine(60.0, 0.5, 0.3, 10.0), _random_lti(3, ts))
        specs[f"limit-{ts}"] = RunSpec(ts, 6.0, Step(100.0), limits=Limits(max_angle_deg=300.0))
        specs[f"pi-ramp-{ts}"] = RunSpec(ts, 4.0, Ramp(100.0), _pi(0.5, 5.0, ts / 1000))
    specs["nonfinite-1"] = RunSpec(1, 2.0, Step(1.0), UNSTABLE)
    specs["lti2-umax-7"] = RunSpec(7, 3.0, Ramp(40.0, 0.2, -5.0), _random_lti(2, 7), Limits(30))
    specs["pulse-neg-3"] = RunSpec(3, 3.0, Pulse(-35.0, 0.7, 1.3, 0.25, 3.0))
    specs["lti4-2"] = RunSpec(2, 1.0, Step(50.0), _random_lti(4, 2))
    specs["too-short"] = RunSpec(10, 0.004, Step(10.0))
    specs["chirp-1"] = RunSpec(1, 4.0, Chirp(40.0, 0.2, 6.0, 3.0, 0.5, 2.0))
    specs["chirp-pi-5"] = RunSpec(5, 4.0, Chirp(90.0, 0.1, 3.0, 3.5, 0.25), _pi(0.4, 0.8, 0.005))
    specs["pulse2-10"] = RunSpec(10, 6.0, Pulse(20.0, 0.5, 1.0, 0.1, 0.0, 8.0))
    specs["slow-ramp-neg-7"] = RunSpec(7, 6.0, Ramp(-20.0, 0.3), _pi(0.8, 2.0, 0.007))
    return specs


def _plant(name: str) -> NxtPlant:
    if name == "linear":
        return NxtPlant(PlantParams.linear())
    if name == "stiff-battery-friction":
        return NxtPlant(PlantParams(battery=PlantParams.linear().battery))
    if name == "no-ripple-load":
        return NxtPlant(PlantParams(friction=FrictionParams(ripple=0.0), load=2.0))
    if name == "backlash-only":
        return NxtPlant(PlantParams(friction=FrictionParams.off()))
    if name == "sag-only":
        return NxtPlant(PlantParams(friction=FrictionParams.off(), backlash_deg=0.0))
    if name == "collapsing-battery":  # the terminal voltage and the gain hit their floor of 0
        return NxtPlant(PlantParams(battery=BatteryParams(internal_ohm=40.0)))
    plant = NxtPlant.from_seed(int(name[-1]))
    if name.startswith("low"):
        plant.set_battery(6.2)
    if name.startswith("stall"):
        plant.set_fault(Fault.STALL)
    return plant


PLANTS = [
    "linear",
    "seed0",
    "seed1",
    "seed2",
    "seed3",
    "low-battery1",
    "stall2",
    "stiff-battery-friction",
    "no-ripple-load",
    "backlash-only",
    "sag-only",
    "collapsing-battery",
]


def _reference_simulate(spec: RunSpec, plant: NxtPlant) -> tuple[Any, ...]:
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


def _plant_trace(plant: NxtPlant) -> bytes:
    """Public state of ``plant``, then its readings over a fixed continuation (hidden state)."""
    values = [plant.true_angle_deg, plant.speed_deg_s, plant.output_angle_deg, plant.battery_v]
    for u in (0, 37, -80, 100, 6, -3, 0):
        for _ in range(7):
            plant.advance(u, 3)
            values += [plant.true_angle_deg, plant.speed_deg_s, plant.output_angle_deg]
            values += [plant.battery_v, float(plant.angle_deg), float(plant.stuck)]
    return np.array(values, dtype=np.float64).tobytes()


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("plant_name", PLANTS)
@pytest.mark.parametrize(("name", "spec"), list(_specs().items()), ids=list(_specs()))
def test_simulate_is_bit_identical_to_the_plain_loop(
    name: str, spec: RunSpec, plant_name: str
) -> None:
    """Same outcome, reason, log bytes and final plant state as step() + advance()."""
    fast_plant, plain_plant = _plant(plant_name), _plant(plant_name)
    fast = simulate(spec, fast_plant)
    outcome, reason, columns = _reference_simulate(spec, plain_plant)
    assert (fast.outcome, fast.reason) == (outcome, reason)
    assert _same(fast.columns, columns)
    assert fast_plant.power == plain_plant.power == 0
    assert _plant_trace(fast_plant) == _plant_trace(plain_plant)


def test_the_bench_experiments_at_1_ms_are_bit_identical() -> None:
    """The 10 s, 1 kHz runs of bench/sim_speed.py on the faithful and the linear plant."""
    for spec in (RunSpec(1, 10.0, Step(200.0), _p(0.5)), RunSpec(1, 10.0, Pulse(20, 2.5, 5.0))):
        for params in (PlantParams(), PlantParams.linear()):
            fast = simulate(spec, NxtPlant(params))
            assert _same(fast.columns, _reference_simulate(spec, NxtPlant(params))[2])


class _Respond:
    """A deterministic stand-in plant: y follows u through a pseudo-random walk."""

    def __init__(self, seed: int, scale: float = 1.0) -> None:
        self.y, self.scale = 0.0, scale
        self.noise = np.random.default_rng(seed).integers(-3, 4, size=100_000).tolist()
        self.calls = 0

    def __call__(self, u: int) -> float:
        self.y = float(math.floor(self.y + 0.05 * u * self.scale + self.noise[self.calls]))
        self.calls += 1
        return self.y


def _plain_run_loop(runtime: ControllerRuntime, y: float, respond: Callable[[int], float]) -> None:
    while not runtime.done:
        u = runtime.step(runtime.time_of(len(runtime.samples)), y).u
        if not runtime.done:
            y = respond(u)


def _runtime_record(runtime: ControllerRuntime) -> tuple[Any, ...]:
    state = np.array(runtime.state, dtype=np.float64).tobytes()
    return runtime.outcome, runtime.reason, runtime.columns().tobytes(), state


CONTROLLERS = {
    "open": LtiController.open_loop(),
    "p": _p(0.7),
    "p-and-r-zero": _lti([], [], [], [[0.0, -1.2]], []),
    "pi": _pi(0.4, 0.8, 0.001),
    "o2": _random_lti(2, 1),
    "o3": _random_lti(3, 2),
    "o4": _random_lti(4, 3),
    "o3-unstable": _random_lti(3, 4, radius=1.3),
    "nonfinite": UNSTABLE,
}
REFERENCES: dict[str, Reference] = {
    "step": Step(120.0, 0.4, -0.0),
    "pulse": Pulse(-25.0, 0.03, 0.1, 0.005),
    "pulse2": Pulse(-25.0, 0.03, 0.1, 0.005, 1.0, 40.0),
    "ramp": Ramp(-150.0, 0.2, 3.0),
    "sine": Sine(300.0, 1.7, -0.2, 0.5),
    "chirp": Chirp(300.0, 0.3, 8.0, 7.0, 0.6, 0.5),
}


@pytest.mark.parametrize("reference", list(REFERENCES.values()), ids=list(REFERENCES))
@pytest.mark.parametrize("controller", list(CONTROLLERS.values()), ids=list(CONTROLLERS))
@pytest.mark.parametrize("limits", [Limits(), Limits(17, 250.0)], ids=["default", "tight"])
def test_run_loop_equals_the_step_loop(
    reference: Reference, controller: LtiController, limits: Limits
) -> None:
    """Kernels of every order: same log bytes, state, outcome and reason as step()."""
    spec = RunSpec(1, 9.0, reference, controller, limits)
    fast, plain = ControllerRuntime(spec), ControllerRuntime(spec)
    fast.run_loop(0.0, _Respond(1))
    _plain_run_loop(plain, 0.0, _Respond(1))
    assert _runtime_record(fast) == _runtime_record(plain)
    assert fast.samples == plain.samples


def test_respond_may_stop_the_run() -> None:
    """stop() from within respond ends the loop after that sample, as in the step loop."""
    spec = RunSpec(1, 10.0, Step(50.0), _p(1.0))
    records = []
    for run in (ControllerRuntime.run_loop, _plain_run_loop):
        runtime = ControllerRuntime(spec)
        respond = _Respond(2)

        def stopping(u: int, runtime: ControllerRuntime = runtime, r: _Respond = respond) -> float:
            if r.calls == 5000:
                runtime.stop("cancelled")
            return r(u)

        run(runtime, 0.0, stopping)
        records.append(_runtime_record(runtime))
    assert records[0] == records[1]
    assert records[0][:2] == ("stopped", "cancelled")


def test_an_exception_in_respond_leaves_a_consistent_log() -> None:
    """The sample whose power was being applied is logged; the state is the updated one."""
    spec = RunSpec(1, 10.0, Step(50.0), _random_lti(3, 9))
    records = []
    for run in (ControllerRuntime.run_loop, _plain_run_loop):
        runtime, respond = ControllerRuntime(spec), _Respond(3)

        def failing(u: int, r: _Respond = respond) -> float:
            if r.calls == 4500:
                raise ConnectionError("lost")
            return r(u)

        with pytest.raises(ConnectionError):
            run(runtime, 0.0, failing)
        assert len(runtime.samples) == 4501
        records.append(_runtime_record(runtime))
    assert records[0] == records[1]


def test_step_and_run_loop_mix() -> None:
    """A few step() calls, then run_loop(): one log, and samples is one growing list."""
    spec = RunSpec(10, 2.0, Pulse(20.0, 0.5, 1.0), _pi(0.5, 0.3, 0.01))
    fast, plain = ControllerRuntime(spec), ControllerRuntime(spec)
    samples = fast.samples
    for k in range(3):
        fast.step(fast.time_of(k), float(k))
        plain.step(plain.time_of(k), float(k))
    fast.run_loop(3.0, _Respond(4))
    _plain_run_loop(plain, 3.0, _Respond(4))
    assert _runtime_record(fast) == _runtime_record(plain)
    assert fast.samples is samples and samples == plain.samples
    assert _same(fast.columns(), samples_to_columns(plain.samples))


@pytest.mark.parametrize(
    "reference",
    [
        Step(3.0),
        Step(-7.5, 0.25, -0.0),
        Pulse(20.0, 2.5, 5.0),
        Pulse(-4.0, 0.007, 0.013, 0.021, -0.0),
        Pulse(1.0, 0.1, 0.1),
        Pulse(2.0, 0.0, 0.3, 1e6),
        Ramp(0.5),
        Ramp(-3.0, 0.5, -0.0),
        Sine(5.0, 0.5),
        Sine(-1.0, 13.1, 2.0, 0.25),
        Pulse(20.0, 2.5, 5.0, amplitude2=8.0),
        Pulse(-4.0, 0.007, 0.013, 0.021, -0.0, 3.0),
        Pulse(1.0, 0.05, 0.1, amplitude2=2.0),
        Pulse(1.0, 0.1, 0.1, amplitude2=-1.0),
        Pulse(1.0, 5e-324, 5e-324, amplitude2=2.0),  # period counts past 2**53
        Chirp(5.0, 0.5, 3.0, 10.0),
        Chirp(-2.0, 0.0, 40.0, 7.3, 1.234, -0.0),
        Chirp(1.0, 12.0, 0.1, 0.05, 0.0095),  # falling, a few samples long
        Chirp(3.0, 0.2, 1e6, 29.0, 0.0, 1.0),  # far past Nyquist: large phases
    ],
    ids=repr,
)
@pytest.mark.parametrize("ts_ms", [1, 3, 10, 70])
def test_tabulated_references_are_bit_identical(reference: Reference, ts_ms: int) -> None:
    """tabulate() gives value(k·Ts) bit for bit, including the sign of zeros."""
    times = np.arange(0, 30_000 // ts_ms) * ts_ms / 1000.0
    expected = np.array([reference.value(k * ts_ms / 1000.0) for k in range(times.size)])
    assert _same(tabulate(reference, times), expected)


def test_dot_accumulates_left_to_right() -> None:
    """No compensated summation (sum() compensates since Python 3.12): every path agrees."""
    assert dot([1.0, 1.0, 1.0], [1e16, 1.0, -1e16]) == 0.0
    assert math.copysign(1.0, dot([1.0], [-0.0])) == 1.0  # 0.0 + -0.0, as sum() from 0


@pytest.mark.parametrize("plant_name", PLANTS)
@pytest.mark.parametrize("ts_ms", [1, 3, 10, 25])
def test_sampling_equals_advance(plant_name: str, ts_ms: int) -> None:
    """respond(u) is advance(u, Ts) then the reading, across several sampling contexts."""
    powers = rng.integers(-130, 131, size=900)
    powers[300:600] = np.repeat(rng.integers(-15, 16, size=30), 10)  # slow, stick-slip
    fast, plain = _plant(plant_name), _plant(plant_name)
    fast_y, plain_y = [], []
    for part in np.split(powers, [100, 101, 450]):
        with sampling(fast, ts_ms) as respond:
            fast_y += [respond(int(u)) for u in part]
        for u in part:
            plain.advance(int(u), ts_ms)
            plain_y.append(float(plain.angle_deg))
    assert np.array(fast_y).tobytes() == np.array(plain_y).tobytes()
    assert fast.power == plain.power
    assert _plant_trace(fast) == _plant_trace(plain)


def test_a_subclass_keeps_its_own_advance() -> None:
    """simulate() takes the fast path only for NxtPlant itself, not for a subclass."""

    class Braked(NxtPlant):
        def advance(self, u_power: int, n_ms: int) -> None:
            super().advance(u_power // 2, n_ms)

    spec = RunSpec(10, 2.0, Step(60.0))
    halved = simulate(spec, Braked(PlantParams.linear()))
    assert _same(halved.columns, _reference_simulate(spec, Braked(PlantParams.linear()))[2])
    assert halved.columns[2, -1] < simulate(spec, NxtPlant(PlantParams.linear())).columns[2, -1]


def _at_a_boundary_after(plant: NxtPlant, u: int, ts_ms: int) -> NxtPlant:
    """``plant``, moving forward, shifted (θ, output angle and sector: a white-box edit) so that
    ``advance(u, ts_ms)`` ends within a few ulps past a friction-sector boundary."""
    probe = copy.deepcopy(plant)
    probe.advance(u, ts_ms)
    boundary = (math.floor(probe.true_angle_deg / 3.0) + 1) * 3.0
    th = plant._th + (boundary - probe.true_angle_deg)
    for _ in range(1000):
        shifted = copy.deepcopy(plant)
        shifted._th, shifted._out = th, plant._out + (th - plant._th)
        shifted._sector = shifted._fr.sector(th, 1)
        probe = copy.deepcopy(shifted)
        probe.advance(u, ts_ms)
        gap = boundary - probe.true_angle_deg
        if gap <= 0.0:
            assert gap > -1e-12 and boundary - th < 3.0
            return shifted
        th = th + gap if gap > 1e-12 else math.nextafter(th, math.inf)
    raise AssertionError("no state found")


def _public_state(plant: NxtPlant) -> bytes:
    values = [plant.true_angle_deg, plant.speed_deg_s, plant.output_angle_deg, plant.battery_v]
    return np.array([*values, plant.angle_deg, plant.stuck, plant.power], np.float64).tobytes()


def _each_sample_alike(fast: NxtPlant, plain: NxtPlant, powers: list[int], ts_ms: int) -> None:
    """One sampling context per sample: the whole public state agrees after every one."""
    for u in powers:
        with sampling(fast, ts_ms) as respond:
            y = respond(u)
        plain.advance(u, ts_ms)
        assert y == float(plain.angle_deg)
        assert _public_state(fast) == _public_state(plain)


@pytest.mark.parametrize("ts_ms", [2, 5])
def test_a_sector_crossing_at_the_end_of_a_period(ts_ms: int) -> None:
    """θ reaches a sector boundary within 1e-13 s of the end of a period: no segment after it."""
    moving = NxtPlant(PlantParams(battery=BatteryParams(internal_ohm=0.0)))  # one chunk per Ts
    moving.advance(30, 400)
    assert moving.speed_deg_s > 100.0
    fast, plain = _at_a_boundary_after(moving, 30, ts_ms), _at_a_boundary_after(moving, 30, ts_ms)
    _each_sample_alike(fast, plain, [30, 30, -20], ts_ms)
    assert _plant_trace(fast) == _plant_trace(plain)


@pytest.mark.parametrize("plant_name", ["collapsing-battery", "low-battery1", "seed2"])
@pytest.mark.parametrize("ts_ms", [1, 4, 10])
def test_the_state_after_every_sample(plant_name: str, ts_ms: int) -> None:
    """Battery voltage (down to its floor of 0 V), output angle, speed: equal at every sample."""
    powers = np.random.default_rng(ts_ms).integers(-100, 101, size=400)
    powers[100:300] = np.repeat([100, 0, -100, 12, -12], 40)  # stall currents, stick-slip
    _each_sample_alike(_plant(plant_name), _plant(plant_name), powers.tolist(), ts_ms)
