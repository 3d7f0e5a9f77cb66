"""POST /api/v1/fits (stored runs, JSON samples, CSV) and the team model it saves."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from numpy.testing import assert_allclose

from app.labs.identify import analytic_estimate
from app.labs.linear_plant import LinearPlant
from app.labs.plant import PlantModel
from app.labs.run_data import lab_run
from hardware.control.spec import LtiController, spec_from_dict
from hardware.sim.loop import simulate
from hardware.sim.plant import NxtPlant, spread_params
from tests.app.labs.api import complete_run, error_fields, strict_json
from tests.app.labs.conftest import LabsApi
from tests.app.labs.runs import encoder, pulse_train, true_angles
from tests.conftest import api_token
from tests.support.factories import PULSE_RUN, Lab, station_spec

FITS = "/api/v1/fits"
TRUTH = PlantModel(8.0, 1.0, 35.0, 4.0)


def _samples() -> tuple[np.ndarray, np.ndarray]:
    """20 s of two pulse heights (20 and 40) through TRUTH, read by a noisy truncating encoder."""
    u = pulse_train((20.0, 40.0), width_s=2.5, duration_s=20.0, ts_ms=10)
    return u, encoder(true_angles(TRUTH, u, 10), noise_deg=0.3, seed=4)


def _stored_pulse_run(client: TestClient, app: FastAPI, lab: Lab, headers: dict[str, str]) -> int:
    """Alice's paper pulse run, completed on S01 with the paper model's encoder readings."""
    run = client.post("/api/v1/runs", json=PULSE_RUN, headers=headers)
    assert run.status_code == 201, run.text
    result = simulate(station_spec(PULSE_RUN), LinearPlant(PlantModel.paper()))
    run_id = int(run.json()["id"])
    complete_run(app, run_id=run_id, station_id=lab.station_ids["S01"], columns=result.columns)
    return run_id


def test_fit_recovers_known_parameters_from_uploaded_samples(labs_api: LabsApi) -> None:
    """Two heights identify k, ζ, ωn and the dead zone; the hand estimates come alongside."""
    alice = labs_api.alice
    u, y = _samples()
    fit = strict_json(
        labs_api.client.post(
            FITS, json={"ts_ms": 10, "u": u.tolist(), "y_deg": y.tolist()}, headers=alice
        )
    )
    assert_allclose([fit["k"], fit["deadzone"]], [8.0, 4.0], rtol=5e-3)
    assert_allclose([fit["zeta"], fit["wn_rad_s"]], [1.0, 35.0], rtol=0.05)
    assert fit["plant"] == {k: fit[k] for k in ("k", "zeta", "wn_rad_s", "deadzone")}
    assert all(0 < fit["sigma"][k] < 0.05 * fit[k] for k in ("k", "zeta", "wn_rad_s"))
    assert fit["deadzone_fitted"] is True and fit["zeta_fixed"] is False
    assert 0.2 < fit["residual_rms_deg"] < 0.6
    assert_allclose(fit["area"]["k"], 8.0, rtol=5e-3)
    assert_allclose(fit["area"]["deadzone"], 4.0, atol=0.05)
    hand = analytic_estimate(lab_run(u=u, y_deg=y, ts_ms=10))
    assert (fit["analytic"]["zeta"], fit["analytic"]["wn_rad_s"]) == (1.0, hand.wn_rad_s)
    assert fit["analytic"]["lag_s"] == hand.lag_s
    assert fit["saved_model"] is None
    assert "settling_formula_not_applicable" in [w["code"] for w in fit["warnings"]]


def test_fit_series_overlay_the_two_models_on_the_measurement(labs_api: LabsApi) -> None:
    """Fig. 3: the measured angle, k/s with the area method's k and the fitted model."""
    alice = labs_api.alice
    u, y = _samples()
    fit = strict_json(
        labs_api.client.post(
            FITS, json={"ts_ms": 10, "u": u.tolist(), "y_deg": y.tolist()}, headers=alice
        )
    )
    series = fit["series"]
    assert (series["n_samples"], series["stride"], len(series["t_s"])) == (2000, 1, 2000)
    assert series["integrator_k"] == fit["area"]["k"]
    measured, model = np.array(series["y_deg"]), np.array(series["y_model_deg"])
    assert_allclose(measured, y - y[0])
    assert np.sqrt(np.mean((model - measured) ** 2)) < 1.0
    k_over_s = np.array(series["y_integrator_deg"])
    assert_allclose(k_over_s[1:], fit["area"]["k"] * np.cumsum(u[:-1]) * 0.01, rtol=1e-12)
    assert np.max(np.abs(k_over_s - measured)) > 5  # k/s ignores the dead zone and the lag


def test_fit_a_stored_run_save_it_and_read_the_team_model(
    client: TestClient, app: FastAPI, lab: Lab
) -> None:
    """Fitting a team run by id with save: true makes it the team's model, with its run id."""
    alice, bob = api_token(client, "alice", "pw-alice"), api_token(client, "bob", "pw-bob")
    assert client.get("/api/v1/models/team", headers=alice).status_code == 404
    run_id = _stored_pulse_run(client, app, lab, alice)
    body = {"run_id": run_id, "model": "linear", "fixed_zeta": 1.0, "save": True}
    fit = strict_json(client.post(FITS, json=body, headers=bob))
    assert fit["model"] == "linear"
    assert_allclose(fit["k"], 8.34, rtol=2e-3)
    assert_allclose(fit["wn_rad_s"], 40.0, rtol=0.03)
    assert fit["zeta"] == 1.0 and fit["sigma"]["zeta"] is None and fit["zeta_fixed"] is True
    assert fit["deadzone_fitted"] is False  # one pulse height cannot tell d from k
    assert "deadzone_not_identifiable" in [w["code"] for w in fit["warnings"]]
    saved = fit["saved_model"]
    assert (saved["source"], saved["source_run_id"], saved["plant"]) == (
        "fit",
        run_id,
        fit["plant"],
    )
    current = strict_json(client.get("/api/v1/models/team", headers=alice))
    assert current == saved
    design = strict_json(
        client.post("/api/v1/designs/pid", json={"kp": 1.0, "ts_ms": None}, headers=alice)
    )
    assert design["plant"]["source"] == "team"
    assert_allclose(design["plant"]["k"], fit["k"], rtol=1e-12)


def test_team_model_history_and_manual_save(client: TestClient) -> None:
    """PUT saves a hand-tuned model as current; the history keeps the older ones, newest first."""
    alice = api_token(client, "alice", "pw-alice")
    u, y = _samples()
    first = strict_json(
        client.post(
            FITS,
            json={"ts_ms": 10, "u": u.tolist(), "y_deg": y.tolist(), "save": True},
            headers=alice,
        )
    )
    plant = {"k": 8.34, "zeta": 0.9, "wn_rad_s": 42.0}
    put = client.put(
        "/api/v1/models/team", json={"plant": plant, "note": "trial and error"}, headers=alice
    )
    assert put.status_code == 200, put.text
    assert put.json()["plant"] == {**plant, "deadzone": 0.0} and put.json()["source"] == "manual"
    history = strict_json(client.get("/api/v1/models/team/history", headers=alice))
    assert [h["id"] for h in history] == [put.json()["id"], first["saved_model"]["id"]]
    assert (
        strict_json(client.get("/api/v1/models/team", headers=alice))["note"] == "trial and error"
    )


def test_other_teams_runs_and_models_are_private(
    client: TestClient, app: FastAPI, lab: Lab
) -> None:
    """Carol (team B) gets 404 for team A's run and 403 for its model; instructors fit any run."""
    alice = api_token(client, "alice", "pw-alice")
    run_id = _stored_pulse_run(client, app, lab, alice)
    carol = api_token(client, "carol", "pw-carol")
    assert client.post(FITS, json={"run_id": run_id}, headers=carol).status_code == 404
    assert client.post(FITS, json={"run_id": 424242}, headers=alice).status_code == 404
    team_a = strict_json(client.get(f"/api/v1/runs/{run_id}", headers=alice))["team_id"]
    assert client.get(f"/api/v1/models/team?team_id={team_a}", headers=carol).status_code == 403
    assert client.get("/api/v1/models/team", headers=carol).status_code == 404
    teacher = api_token(client, "instructor", "instructor")
    fit = client.post(FITS, json={"run_id": run_id, "save": True}, headers=teacher)
    assert fit.status_code == 200, fit.text
    assert fit.json()["saved_model"]["team_id"] == team_a  # the run's team
    assert (
        strict_json(client.get(f"/api/v1/models/team?team_id={team_a}", headers=teacher))[
            "source_run_id"
        ]
        == run_id
    )
    assert "team_id" in error_fields(client.get("/api/v1/models/team", headers=teacher))


def _csv(rows: list[list[float]], header: str | None) -> str:
    lines = [] if header is None else [header]
    lines.extend(",".join(f"{v:.10g}" for v in row) for row in rows)
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    ("layout", "query"),
    [("header", "?ts_ms=10"), ("export", ""), ("matrix2", "?ts_ms=10"), ("matrix3", "")],
)
def test_csv_upload(labs_api: LabsApi, layout: str, query: str) -> None:
    """A text/csv body: named columns (a run export too), or MATLAB writematrix's bare columns."""
    alice = labs_api.alice
    u, y = _samples()
    t = np.arange(len(u)) * 0.01
    text = {
        "header": _csv([[b, a] for a, b in zip(u, y, strict=True)], "y_deg,u"),
        "export": _csv([[c, a, b, a] for c, a, b in zip(t, u, y, strict=True)], "t_s,r,y_deg,u"),
        "matrix2": _csv([[a, b] for a, b in zip(u, y, strict=True)], None),
        "matrix3": _csv([[c, a, b] for c, a, b in zip(t, u, y, strict=True)], None),
    }[layout]
    csv_headers = {**alice, "Content-Type": "text/csv"}
    fit = strict_json(labs_api.client.post(f"{FITS}/csv{query}", content=text, headers=csv_headers))
    json_fit = strict_json(
        labs_api.client.post(
            FITS, json={"ts_ms": 10, "u": u.tolist(), "y_deg": y.tolist()}, headers=alice
        )
    )
    assert_allclose(fit["k"], json_fit["k"], rtol=1e-6)
    assert_allclose(fit["ts_s"], 0.01, rtol=1e-9)


CSV_BAD = [
    ("csv", "", ""),
    ("csv", "?ts_ms=10", "u,angle\n1,2\n"),
    ("csv", "?ts_ms=10", "1,2,3,4\n5,6,7,8\n"),
    ("csv", "?ts_ms=10", "u,y_deg\n1,2\n3,x\n"),
    ("csv", "?ts_ms=10", "u,y_deg\n1,nan\n"),
    ("ts_ms", "", "u,y_deg\n" + "20,1\n" * 30),
    ("ts_ms", "?ts_ms=2.5", "u,y_deg\n1,2\n"),
    ("fixed_zeta", "?fixed_zeta=-1", "u,y_deg\n1,2\n"),
    ("colour", "?colour=red", "u,y_deg\n1,2\n"),
]


@pytest.mark.parametrize(("field", "query", "text"), CSV_BAD)
def test_bad_csv_is_422_naming_the_problem(
    labs_api: LabsApi, field: str, query: str, text: str
) -> None:
    """An empty body, missing or extra columns, a word or NaN in a cell, no sample period."""
    alice = {**labs_api.alice, "Content-Type": "text/csv"}
    assert field in error_fields(
        labs_api.client.post(f"{FITS}/csv{query}", content=text, headers=alice)
    )


def _with(**changes: Any) -> dict[str, Any]:
    u, y = _samples()
    return {"ts_ms": 10, "u": u.tolist(), "y_deg": y.tolist(), **changes}


BAD_FITS = [
    ("u", lambda: _with(u=[20.0] * 10, y_deg=list(range(10)))),  # too few samples
    ("u", lambda: _with(u=[0.0] * 100, y_deg=list(range(100)))),  # no excitation
    ("y_deg", lambda: _with(u=[20.0] * 100, y_deg=[3.0] * 100)),  # the motor never moved
    ("y_deg", lambda: _with(y_deg=[1.0, 2.0, 3.0])),
    ("u", lambda: _with(u=[1.0] * 200_001)),
    ("ts_ms", lambda: _with(ts_ms=0)),
    ("ts_ms", lambda: _with(ts_ms=None)),
    ("t_s", lambda: _with(ts_ms=None, t_s=[0.0, 0.01, 0.05])),
    ("run_id", lambda: {"run_id": 1, "u": [1.0], "y_deg": [1.0]}),
    ("run_id", lambda: {}),
    ("fixed_zeta", lambda: _with(fixed_zeta=0)),
]


@pytest.mark.parametrize(("field", "body"), BAD_FITS, ids=[f for f, _ in BAD_FITS])
def test_bad_fit_input_is_422_naming_the_field(labs_api: LabsApi, field: str, body: Any) -> None:
    """Too few samples, no excitation, no motion, wrong lengths, too many samples: 422."""
    alice = labs_api.alice
    assert field in error_fields(labs_api.client.post(FITS, json=body(), headers=alice))


def test_non_finite_samples_are_refused(labs_api: LabsApi) -> None:
    """NaN in the uploaded angle never reaches the fit."""
    headers = {**labs_api.alice, "Content-Type": "application/json"}
    text = '{"ts_ms": 10, "u": [' + ", ".join(["20"] * 30) + '], "y_deg": [NaN' + ", 1" * 29 + "]}"
    assert "y_deg.0" in error_fields(labs_api.client.post(FITS, content=text, headers=headers))


def test_stored_runs_without_data_or_excitation_are_422(
    client: TestClient, app: FastAPI, lab: Lab
) -> None:
    """A queued run has no data yet; a run whose input was all zero cannot be fitted."""
    alice = api_token(client, "alice", "pw-alice")
    queued = client.post("/api/v1/runs", json=PULSE_RUN, headers=alice).json()["id"]
    assert "run_id" in error_fields(client.post(FITS, json={"run_id": queued}, headers=alice))
    flat = {**PULSE_RUN, "reference": {"kind": "step", "amplitude": 0.0}}
    run_id = client.post("/api/v1/runs", json=flat, headers=alice).json()["id"]
    result = simulate(station_spec(flat), LinearPlant(PlantModel.paper()))
    complete_run(app, run_id=run_id, station_id=lab.station_ids["S02"], columns=result.columns)
    reply = client.post(FITS, json={"run_id": run_id}, headers=alice)
    assert error_fields(reply) == ["run_id"]
    assert "excitation" in reply.json()["detail"][0]["msg"]


def test_a_two_height_pulse_run_identifies_the_dead_zone(
    client: TestClient, app: FastAPI, lab: Lab
) -> None:
    """A stored run of the two-height pulse train (20 and 40) separates d from k (the linear
    model asked for: the run is of a motor with a dead zone at its input, not friction)."""
    alice = api_token(client, "alice", "pw-alice")
    body = {
        **PULSE_RUN,
        "duration_s": 20.0,
        "reference": {**PULSE_RUN["reference"], "amplitude2": 40},
    }
    run = client.post("/api/v1/runs", json=body, headers=alice)
    assert run.status_code == 201, run.text
    assert run.json()["reference"]["amplitude2"] == 40
    spec = spec_from_dict({**body, "controller": LtiController.open_loop().to_dict()})
    result = simulate(spec, LinearPlant(TRUTH))
    assert set(result.columns[3]) == {0.0, 20.0, 40.0}
    run_id = int(run.json()["id"])
    complete_run(app, run_id=run_id, station_id=lab.station_ids["S01"], columns=result.columns)
    fit = strict_json(client.post(FITS, json={"run_id": run_id, "model": "linear"}, headers=alice))
    assert fit["deadzone_fitted"] is True
    assert_allclose([fit["k"], fit["deadzone"]], [8.0, 4.0], rtol=5e-3)
    assert_allclose(fit["area"]["deadzone"], 4.0, atol=0.1)


def _station_pulse_run(client: TestClient, app: FastAPI, lab: Lab, headers: dict[str, str]) -> int:
    """Alice's paper pulse run, completed with the log of demo station S01's simulated motor."""
    run = client.post("/api/v1/runs", json=PULSE_RUN, headers=headers)
    assert run.status_code == 201, run.text
    result = simulate(station_spec(PULSE_RUN), NxtPlant.from_seed(1))
    run_id = int(run.json()["id"])
    complete_run(app, run_id=run_id, station_id=lab.station_ids["S01"], columns=result.columns)
    return run_id


def test_a_stored_motor_run_is_fitted_with_friction_by_default(
    client: TestClient, app: FastAPI, lab: Lab
) -> None:
    """A station's run gets the friction model: ζ of the motor's core within 0.1 and ωn within
    10 %, a 95 % interval around each estimate (ζ's included, it is fitted), the model curve on
    the measurement; the linear model on request gives the biased ζ and says the ωn methods
    disagree."""
    alice = api_token(client, "alice", "pw-alice")
    run_id = _station_pulse_run(client, app, lab, alice)
    truth = spread_params(1)
    fit = strict_json(client.post(FITS, json={"run_id": run_id}, headers=alice))
    assert fit["model"] == "friction" and fit["zeta_fixed"] is False
    assert abs(fit["zeta"] - 1.0) <= 0.1
    assert_allclose(fit["wn_rad_s"], truth.wn_rad_s, rtol=0.10)
    assert 0.5 * truth.friction.coulomb < fit["deadzone"] < 2 * truth.friction.coulomb
    assert fit["breakaway"] >= fit["deadzone"]
    for name in ("k", "zeta", "wn_rad_s", "deadzone"):
        interval = fit["intervals"][name]
        assert interval["low"] < fit[name] < interval["high"]
    assert (
        fit["intervals"]["wn_rad_s"]["low"] < truth.wn_rad_s < fit["intervals"]["wn_rad_s"]["high"]
    )
    series = fit["series"]
    residual = np.array(series["y_model_deg"]) - np.array(series["y_deg"])
    assert np.sqrt(np.mean(residual**2)) < 0.6
    codes = [w["code"] for w in fit["warnings"]]
    assert "friction_model" in codes
    methods = fit["wn_methods"]  # ζ free, ζ = 1, 2/lag
    assert methods["free_fit"] == fit["wn_rad_s"] and methods["lag"] is not None
    assert methods["zeta_fixed"] is not None
    assert ("wn_methods_disagree" in codes) == (methods["spread"] > 0.10)
    linear = strict_json(
        client.post(FITS, json={"run_id": run_id, "model": "linear"}, headers=alice)
    )
    assert linear["model"] == "linear" and linear["zeta"] < 0.8
    methods = linear["wn_methods"]
    assert methods["free_fit"] == linear["wn_rad_s"] and methods["spread"] > 0.10
    assert "wn_methods_disagree" in [w["code"] for w in linear["warnings"]]


def test_uploaded_samples_get_the_linear_model_unless_asked(labs_api: LabsApi) -> None:
    """``auto`` fits uploaded samples with the linear model; ``friction`` on request, and a
    fixed ζ below 1 is refused for it, naming fixed_zeta."""
    u, y = _samples()
    body = {"ts_ms": 10, "u": u.tolist(), "y_deg": y.tolist()}
    client, alice = labs_api.client, labs_api.alice
    assert strict_json(client.post(FITS, json=body, headers=alice))["model"] == "linear"
    friction = strict_json(client.post(FITS, json={**body, "model": "friction"}, headers=alice))
    assert friction["model"] == "friction" and friction["breakaway"] is not None
    refused = client.post(
        FITS, json={**body, "model": "friction", "fixed_zeta": 0.7}, headers=alice
    )
    assert error_fields(refused) == ["fixed_zeta"]
    assert "ζ must be ≥ 1" in refused.json()["detail"][0]["msg"]
    unknown = client.post(FITS, json={**body, "model": "cubic"}, headers=alice)
    assert error_fields(unknown) == ["model"]
