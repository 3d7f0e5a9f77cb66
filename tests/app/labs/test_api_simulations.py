"""POST /api/v1/simulations: a run-like request predicted with the stations' semantics."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from numpy.testing import assert_allclose, assert_array_equal

from app.labs.compile import compile_pid
from app.labs.linear_plant import LinearPlant
from app.labs.pid import PidGains
from app.labs.plant import PlantModel
from app.labs.predict import predict
from hardware.control.spec import spec_from_dict
from hardware.sim.loop import simulate
from tests.app.labs.api import error_fields, strict_json
from tests.app.labs.conftest import LabsApi
from tests.conftest import api_token
from tests.support.factories import PULSE_RUN, Lab, station_spec

SIM = "/api/v1/simulations"


def _columns(sim: dict[str, Any]) -> np.ndarray:
    return np.array([sim["t_s"], sim["r"], sim["y_deg"], sim["u"]])


def _faithful(model: PlantModel, seed: int | None = None) -> np.ndarray:
    """The labs' prediction on the faithful motor (hardware/sim NxtPlant) for PULSE_RUN."""
    return predict(station_spec(PULSE_RUN), model, faithful=True, seed=seed).result.columns


def test_faithful_open_loop_runs_the_simulated_motor(labs_api: LabsApi) -> None:
    """The default model is the simulated NXT motor with the plant's k and ωn, bit for bit."""
    alice = labs_api.alice
    sim = strict_json(labs_api.client.post(SIM, json=PULSE_RUN, headers=alice))
    assert (sim["model"], sim["outcome"], sim["seed"], sim["stride"]) == (
        "faithful",
        "completed",
        None,
        1,
    )
    assert sim["plant"]["source"] == "paper"
    assert sim["controller"] == {"kind": "lti", **station_spec(PULSE_RUN).controller.to_dict()}
    assert_array_equal(_columns(sim), _faithful(PlantModel.paper()))


def test_a_station_twin_uses_that_stations_seed(client: TestClient, lab: Lab) -> None:
    """station_id S02 is the demo fleet's seed 2; an explicit seed wins."""
    alice = api_token(client, "alice", "pw-alice")
    twin = strict_json(
        client.post(SIM, json={**PULSE_RUN, "station_id": lab.station_ids["S02"]}, headers=alice)
    )
    assert twin["seed"] == 2
    assert_array_equal(_columns(twin), _faithful(PlantModel.paper(), seed=2))
    seeded = strict_json(client.post(SIM, json={**PULSE_RUN, "seed": 7}, headers=alice))
    assert seeded["seed"] == 7
    assert_array_equal(_columns(seeded), _faithful(PlantModel.paper(), seed=7))
    assert not np.array_equal(_columns(seeded), _columns(twin))


def test_linear_model_with_a_given_plant(labs_api: LabsApi) -> None:
    """model linear runs the model plant (dead zone included) that the request gives."""
    alice = labs_api.alice
    plant = {"k": 7.5, "zeta": 0.8, "wn_rad_s": 30.0, "deadzone": 3.0}
    sim = strict_json(
        labs_api.client.post(
            SIM, json={**PULSE_RUN, "model": "linear", "plant": plant}, headers=alice
        )
    )
    assert sim["plant"] == {**plant, "source": "request", "team_model_id": None}
    expected = simulate(
        station_spec(PULSE_RUN), LinearPlant(PlantModel(7.5, 0.8, 30.0, 3.0))
    ).columns
    assert_array_equal(_columns(sim), expected)
    assert sim["warnings"] == []


def test_faithful_model_says_what_it_ignores(labs_api: LabsApi) -> None:
    """The faithful motor is critically damped with friction: ζ ≠ 1 and a dead zone are unused."""
    alice = labs_api.alice
    plant = {"k": 7.5, "zeta": 0.8, "wn_rad_s": 30.0, "deadzone": 3.0}
    sim = strict_json(labs_api.client.post(SIM, json={**PULSE_RUN, "plant": plant}, headers=alice))
    codes = {w["code"] for w in sim["warnings"]}
    assert codes == {"faithful_plant_critically_damped", "faithful_plant_has_friction"}


def test_a_pid_design_is_simulated_as_compiled(labs_api: LabsApi) -> None:
    """A pid controller compiles at the run's Ts; an unstable one is predicted, contained."""
    alice = labs_api.alice
    body = {
        "ts_ms": 10,
        "duration_s": 5.0,
        "reference": {"kind": "ramp", "slope_per_s": 90.0},
        "controller": {"kind": "pid", "kp": 10.0},
        "model": "linear",
    }
    sim = strict_json(labs_api.client.post(SIM, json=body, headers=alice))
    controller = compile_pid(PidGains(10.0), 10)
    assert sim["controller"] == {"kind": "lti", **controller.to_dict()}
    spec = spec_from_dict({**body, "controller": controller.to_dict()})
    assert_array_equal(_columns(sim), simulate(spec, LinearPlant(PlantModel.paper())).columns)
    assert max(abs(u) for u in sim["u"]) == 100


def test_long_predictions_are_decimated(labs_api: LabsApi) -> None:
    """10 s at 1 ms is 10 000 samples: every 5th of them is returned, and it says so."""
    alice = labs_api.alice
    body = {**PULSE_RUN, "ts_ms": 1, "model": "linear"}
    sim = strict_json(labs_api.client.post(SIM, json=body, headers=alice))
    assert (sim["n_samples"], sim["stride"], len(sim["y_deg"])) == (10_000, 5, 2000)
    assert_allclose(sim["t_s"][:2], [0.0, 0.005])


BAD = [
    ("model", {"model": "exact"}),
    ("seed", {"seed": -1}),
    ("station_id", {"station_id": 999}),
    ("duration_s", {"duration_s": 1000}),
    ("ts_ms", {"ts_ms": 0}),
    ("controller.pid.kp", {"controller": {"kind": "pid", "kp": 1e300}}),
    (
        "controller.gamma",
        {"controller": {"kind": "state_space", "zeta_cl": 0.5, "wn_cl_rad_s": 40, "p": 60}},
    ),
    ("plant.zeta", {"plant": {"k": 8, "zeta": -1, "wn_rad_s": 40}}),
]


@pytest.mark.parametrize(("field", "changes"), BAD, ids=[f for f, _ in BAD])
def test_bad_simulation_input_is_422_naming_the_field(
    labs_api: LabsApi, field: str, changes: dict[str, Any]
) -> None:
    """The same checks as runs, plus the simulation's own fields."""
    alice = labs_api.alice
    assert field in error_fields(
        labs_api.client.post(SIM, json={**PULSE_RUN, **changes}, headers=alice)
    )


def test_a_chirp_reference_is_simulated(labs_api: LabsApi) -> None:
    """The chirp of the runs' references sweeps 0.5 → 5 Hz and returns to its offset."""
    body = {
        **PULSE_RUN,
        "duration_s": 3.0,
        "model": "linear",
        "reference": {"kind": "chirp", "amplitude": 30, "f0_hz": 0.5, "f1_hz": 5, "sweep_s": 2},
    }
    sim = strict_json(labs_api.client.post(SIM, json=body, headers=labs_api.alice))
    r = np.array(sim["r"])
    assert np.max(r) > 29 and np.min(r) < -29
    assert np.all(r[np.array(sim["t_s"]) > 2.0 + 1e-9] == 0.0)
