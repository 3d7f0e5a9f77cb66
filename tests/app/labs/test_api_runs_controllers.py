"""POST /api/v1/runs with ``pid`` and ``state_space`` controllers: compiled like the designs."""

from __future__ import annotations

from typing import Any

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from numpy.testing import assert_allclose

from app.runs.models import Run
from app.services import services_of
from tests.app.labs.api import error_fields, strict_json
from tests.conftest import api_token

RUNS = "/api/v1/runs"
POLES = {"zeta_cl": 0.5, "wn_cl_rad_s": 40.0, "p": 60.0}
STEP_RUN: dict[str, Any] = {
    "ts_ms": 10,
    "duration_s": 5.0,
    "reference": {"kind": "step", "amplitude": 90.0},
}


def _matrices(controller: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in controller.items() if k != "kind"}


def _submit(
    client: TestClient, headers: dict[str, str], controller: dict[str, Any], **run: Any
) -> Any:
    reply = client.post(RUNS, json={**STEP_RUN, **run, "controller": controller}, headers=headers)
    assert reply.status_code == 201, reply.text
    return reply.json()


def _stored_spec(app: FastAPI, run_id: int) -> dict[str, Any]:
    with services_of(app).sessions() as db:
        run = db.get(Run, run_id)
        assert run is not None
        return dict(run.spec["controller"])


@pytest.mark.parametrize("ts_ms", [10, 5, 50])
def test_a_pid_run_executes_the_designs_controller(
    client: TestClient, app: FastAPI, ts_ms: int
) -> None:
    """The run keeps the design as asked and runs the matrices /designs/pid returned."""
    alice = api_token(client, "alice", "pw-alice")
    gains = {"kp": 0.5, "ki": 5.0, "kd": 0.01, "filter_rad_s": 50.0}
    design = strict_json(
        client.post("/api/v1/designs/pid", json={**gains, "ts_ms": ts_ms}, headers=alice)
    )
    run = _submit(client, alice, {"kind": "pid", **gains}, ts_ms=ts_ms)
    assert run["controller"] == {"kind": "pid", **gains}
    assert run["compiled_controller"] == _matrices(design["controller"])
    assert _stored_spec(app, run["id"]) == _matrices(design["controller"])
    assert len(run["compiled_controller"]["A"]) == 2  # integrator and filtered derivative
    read = strict_json(client.get(f"{RUNS}/{run['id']}", headers=alice))
    assert (
        read["controller"]["kind"] == "pid"
        and read["compiled_controller"] == run["compiled_controller"]
    )


@pytest.mark.parametrize(
    "choice",
    [
        {"gamma": 10.0},
        {"gamma": 0.84, "estimator": "current"},
        {"output_feedback_only": True},
    ],
    ids=["gamma10", "current", "k0"],
)
def test_a_state_space_run_executes_the_designs_controller(
    client: TestClient, app: FastAPI, choice: dict[str, Any]
) -> None:
    """γ = 10, the current estimator and K = 0 compile to exactly the design's matrices."""
    alice = api_token(client, "alice", "pw-alice")
    design = strict_json(
        client.post("/api/v1/designs/state-space", json={**POLES, **choice}, headers=alice)
    )
    run = _submit(client, alice, {"kind": "state_space", **POLES, **choice})
    assert run["compiled_controller"] == _matrices(design["controller"])
    assert _stored_spec(app, run["id"]) == _matrices(design["controller"])
    recorded = run["controller"]
    assert recorded["kind"] == "state_space" and recorded["zeta_cl"] == 0.5
    assert recorded["plant"] == {"k": 8.34, "zeta": 1.0, "wn_rad_s": 40.0, "deadzone": 0.0}


def test_a_state_space_run_defaults_to_the_teams_model_and_records_it(
    client: TestClient, app: FastAPI
) -> None:
    """Without a plant the design uses the team's saved model; the run records which."""
    alice = api_token(client, "alice", "pw-alice")
    plant = {"k": 7.0, "zeta": 0.9, "wn_rad_s": 36.0, "deadzone": 1.5}
    assert (
        client.put("/api/v1/models/team", json={"plant": plant}, headers=alice).status_code == 200
    )
    design = strict_json(
        client.post("/api/v1/designs/state-space", json={**POLES, "gamma": 10.0}, headers=alice)
    )
    assert design["plant"]["source"] == "team"
    run = _submit(client, alice, {"kind": "state_space", **POLES, "gamma": 10.0})
    assert run["controller"]["plant"] == plant
    assert run["compiled_controller"] == _matrices(design["controller"])
    paper = strict_json(
        client.post(
            "/api/v1/designs/state-space",
            json={**POLES, "gamma": 10.0, "plant": {"k": 8.34, "zeta": 1.0, "wn_rad_s": 40.0}},
            headers=alice,
        )
    )
    assert paper["controller"]["C"] != design["controller"]["C"]
    # Resubmitting the recorded design reproduces the run even if the team's model changes.
    client.put("/api/v1/models/team", json={"plant": {**plant, "k": 9.0}}, headers=alice)
    again = _submit(client, alice, run["controller"])
    assert again["compiled_controller"] == run["compiled_controller"]


def test_a_design_run_uses_the_runs_sample_period(client: TestClient) -> None:
    """The same state-space design at 5 ms and 10 ms gives different matrices (eq. 6 per Ts)."""
    alice = api_token(client, "alice", "pw-alice")
    controller = {"kind": "state_space", **POLES, "gamma": 2.0}
    at10 = _submit(client, alice, controller)["compiled_controller"]
    at5 = _submit(client, alice, controller, ts_ms=5)["compiled_controller"]
    design5 = strict_json(
        client.post(
            "/api/v1/designs/state-space", json={**POLES, "gamma": 2.0, "ts_ms": 5}, headers=alice
        )
    )
    assert at5 == _matrices(design5["controller"])
    assert at5["A"] != at10["A"]
    assert_allclose(at5["D"][0][0], design5["kp"], rtol=1e-15)


BAD = [
    ("controller.pid.kp", {"kind": "pid", "kp": "big"}),
    ("controller.pid.filter_rad_s", {"kind": "pid", "kp": 1.0, "filter_rad_s": -1.0}),
    (
        "controller.state_space.zeta_cl",
        {"kind": "state_space", **POLES, "zeta_cl": 2.0, "gamma": 1.0},
    ),
    ("controller.gamma", {"kind": "state_space", **POLES}),
    (
        "controller.state_space.plant.k",
        {
            "kind": "state_space",
            **POLES,
            "gamma": 1.0,
            "plant": {"k": -1, "zeta": 1, "wn_rad_s": 40},
        },
    ),
    ("controller.state_space.colour", {"kind": "state_space", **POLES, "gamma": 1.0, "colour": 1}),
]


@pytest.mark.parametrize(("field", "controller"), BAD, ids=[f for f, _ in BAD])
def test_bad_design_controllers_are_422(
    client: TestClient, field: str, controller: dict[str, Any]
) -> None:
    """A design that cannot compile is refused before it is queued, naming the field."""
    alice = api_token(client, "alice", "pw-alice")
    reply = client.post(RUNS, json={**STEP_RUN, "controller": controller}, headers=alice)
    assert field in error_fields(reply)
    assert client.get(RUNS, headers=alice).json() == []


def test_acker_singular_design_run_is_422(client: TestClient) -> None:
    """At 500 ms the estimator cannot be placed (unobservable numerically): 422, nothing queued."""
    alice = api_token(client, "alice", "pw-alice")
    controller = {"kind": "state_space", **POLES, "gamma": 10.0}
    reply = client.post(
        RUNS, json={**STEP_RUN, "ts_ms": 500, "controller": controller}, headers=alice
    )
    assert error_fields(reply) == ["controller.gamma"]
    assert "singular" in reply.json()["detail"][0]["msg"]
    assert client.get(RUNS, headers=alice).json() == []
