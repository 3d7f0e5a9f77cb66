"""Designs compiled into the universal controller, and predictions with station semantics."""

from __future__ import annotations

from dataclasses import replace

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from app.labs.compile import (
    compile_design,
    compile_open_loop,
    compile_output_feedback,
    compile_pid,
    feedback_path,
)
from app.labs.errors import LabInputError
from app.labs.estimator import design_estimator
from app.labs.linear_plant import LinearPlant
from app.labs.pid import PidGains, controller_tf
from app.labs.plant import PlantModel
from app.labs.predict import predict
from app.labs.statespace import PoleSpec, design_discrete
from hardware.control.references import Pulse, Ramp, Step
from hardware.control.runtime import ControllerRuntime
from hardware.control.spec import Limits, LtiController, RunSpec, controller_from_dict
from hardware.sim.loop import simulate
from hardware.sim.plant import NxtPlant, PlantParams

PAPER = PlantModel.paper()
DESIGN = design_discrete(PAPER, PoleSpec(0.5, 40.0, 60.0), 10)


def _valid(controller: LtiController) -> LtiController:
    """The controller as the station parses it from the wire."""
    return controller_from_dict(controller.to_dict())


def _r_path(controller: LtiController, ts_s: float) -> control.StateSpace:
    """From r to u with y = 0 (E = 0 for a PID)."""
    c = controller
    return control.ss(c.A, c.B[:, :1], c.C, c.D[:, :1], ts_s)


@pytest.mark.parametrize(
    ("gains", "order"),
    [(PidGains(0.5), 0), (PidGains(0.5, ki=5.0), 1), (PidGains(0.5, ki=5, kd=0.01), 2)],
)
def test_pid_compiles_to_the_tustin_controller(gains: PidGains, order: int) -> None:
    """States only for the parts in use; r → u and y → u are ±C(z), E = 0."""
    controller = _valid(compile_pid(gains, 10))
    assert controller.order == order
    assert not np.any(controller.E)
    points = np.exp(1j * np.array([0.05, 0.5, 1.5, 3.0]))
    expected = controller_tf(gains, 10)(points)
    if order:
        assert_allclose(_r_path(controller, 0.01)(points), expected, rtol=1e-10)
    assert_allclose(feedback_path(controller, 0.01)(points), -expected, rtol=1e-10)


def test_open_loop_and_output_feedback_are_stateless() -> None:
    """u = r, and u = kp·(r − y) (Lab 3 with K = 0)."""
    assert_array_equal(_valid(compile_open_loop()).D, [[1.0, 0.0]])
    controller = _valid(compile_design(DESIGN.output_feedback_only(), None))
    assert controller.order == 0
    assert_allclose(controller.D, [[DESIGN.kp, -DESIGN.kp]])
    with pytest.raises(LabInputError, match="kp"):
        compile_output_feedback(float("inf"))


def test_prediction_estimator_compiles_to_architecture_form() -> None:
    """A = Φ − Lp·H, B = [0, Lp], C = −K, D = [kp, −kp], E = Γ."""
    estimator = design_estimator(DESIGN, gamma=10.0)
    controller = _valid(compile_design(DESIGN, estimator))
    plant = DESIGN.plant
    assert_allclose(controller.A, plant.Phi - estimator.Lp @ plant.H)
    assert_allclose(controller.B, np.hstack([np.zeros((3, 1)), estimator.Lp]))
    assert_allclose(controller.C, -DESIGN.K)
    assert_allclose(controller.D, [[DESIGN.kp, -DESIGN.kp]])
    assert_allclose(controller.E, plant.Gamma)


def test_current_estimator_uses_the_current_measurement() -> None:
    """Current form: the same A, B, E; C = −K(I − Lc·H), D_y = −kp − K·Lc."""
    estimator = design_estimator(DESIGN, gamma=0.84, form="current")
    controller = _valid(compile_design(DESIGN, estimator))
    plant = DESIGN.plant
    assert_allclose(controller.A, plant.Phi - estimator.Lp @ plant.H)
    assert_allclose(controller.C, -DESIGN.K @ (np.eye(3) - estimator.Lc @ plant.H))
    assert_allclose(controller.D[0, 1], -DESIGN.kp - (DESIGN.K @ estimator.Lc)[0, 0])
    assert_allclose(controller.E, plant.Gamma)


def _canonical_states(plant_a: np.ndarray, u: list[int]) -> np.ndarray:
    """States of the controllable-canonical G(z) driven from rest by ``u``."""
    x = np.zeros(3)
    states = []
    for value in u:
        states.append(x.copy())
        x = np.array([-plant_a @ x + value, x[0], x[1]])
    return np.array(states)


def test_estimator_is_fed_the_saturated_power() -> None:
    """With u_max = 30 saturating most of a 600° step, Hx̂ still tracks the true angle."""
    estimator = design_estimator(DESIGN, gamma=2.0)
    spec = RunSpec(10, 2.0, Step(600.0), compile_design(DESIGN, estimator), Limits(u_max=30))
    runtime, plant = ControllerRuntime(spec), LinearPlant(PAPER)
    estimates = []
    while not runtime.done:
        estimates.append(runtime.state)
        u = runtime.step(runtime.time_of(len(runtime.samples)), float(plant.angle_deg)).u
        plant.advance(u, spec.ts_ms)
    applied = [s.u for s in runtime.samples]
    assert sum(abs(u) == 30 for u in applied) > 40
    true = _canonical_states(DESIGN.plant.a, applied)
    h = DESIGN.plant.H[0]
    assert np.max(np.abs(np.array(estimates) @ h - true @ h)) < 2.0


def test_a_fast_estimator_makes_the_power_chatter() -> None:
    """On a 20°/s ramp, γ = 10 turns the 1° encoder steps into heavy chatter of u."""
    chatter = {}
    for gamma in (10.0, 0.84):
        controller = compile_design(DESIGN, design_estimator(DESIGN, gamma=gamma))
        spec = RunSpec(10, 3.0, Ramp(20.0), controller)
        _, _, _, u = predict(spec, PAPER, faithful=False).result.columns
        chatter[gamma] = float(np.sum(np.abs(np.diff(u[100:250]))))
    assert chatter[10.0] > 5 * chatter[0.84]


def test_predict_with_the_model_plant() -> None:
    """Lab 1 pulse on the model: 834° after two pulses (floored), u = r, no advice."""
    spec = RunSpec(10, 10.0, Pulse(20.0, 2.5, 5.0))
    prediction = predict(spec, PAPER, faithful=False)
    _, r, y, u = prediction.result.columns
    assert prediction.plant == "model" and prediction.warnings == ()
    assert prediction.result.outcome == "completed"
    assert_array_equal(u, r)
    assert y[-1] in (833.0, 834.0)


def test_predict_with_the_faithful_plant() -> None:
    """NxtPlant whose identified gain is the model's k, with its ωn (seeded spread when asked);
    ζ and d are not used; the paper's model is exactly the nominal station."""
    spec = RunSpec(10, 5.0, Step(200.0), compile_pid(PidGains(0.5), 10))
    model = PlantModel(8.0, 0.8, 35.0, deadzone=2.0)
    prediction = predict(spec, model, faithful=True)
    core = PlantParams().k_deg_s * 8.0 / 8.34
    direct = simulate(spec, NxtPlant(replace(PlantParams(), k_deg_s=core, wn_rad_s=35.0)))
    assert_array_equal(prediction.result.columns, direct.columns)
    codes = [w.code for w in prediction.warnings]
    assert codes == ["faithful_plant_critically_damped", "faithful_plant_has_friction"]
    seeded = predict(spec, model, faithful=True, seed=4)
    again = predict(spec, model, faithful=True, seed=4)
    assert_array_equal(seeded.result.columns, again.result.columns)
    assert not np.array_equal(seeded.result.columns, prediction.result.columns)
    station = predict(spec, PlantModel.paper(), faithful=True, seed=4).result.columns
    assert_array_equal(station, simulate(spec, NxtPlant.from_seed(4)).columns)


def test_predicted_unstable_design_limit_cycles_at_full_power() -> None:
    """kp = 10 (Fig. 5a) at 10 ms: saturation turns the divergence into a sustained
    oscillation at ±100; an angle limit stops such a run with a reason."""
    spec = RunSpec(10, 30.0, Step(100.0), compile_pid(PidGains(10.0), 10))
    result = predict(spec, PAPER, faithful=False).result
    _, _, y, u = result.columns[:, -500:]
    assert result.outcome == "completed"
    assert np.sum(np.abs(u) == 100) > 100
    assert np.max(y) - np.min(y) > 20.0
    limited = RunSpec(10, 30.0, Step(100.0), spec.controller, Limits(max_angle_deg=110.0))
    stopped = predict(limited, PAPER, faithful=False).result
    assert stopped.outcome == "stopped"
    assert stopped.reason is not None and "limit" in stopped.reason
