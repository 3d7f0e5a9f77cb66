"""Saturation made visible (issue 15, item 4) and the γ experiment (item 5), over HTTP.

Every prediction reports the share of its samples at the power limit and the largest step that
stays linear; a ``saturation`` warning says when the limit hides the designed response. Lab 3's
default pulse (10°) stays linear, so a run on the nominal motor shows the design's overshoot;
a design for a model whose k is halved shows on the motor what the slow estimator's smaller gain
margin does.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import httpx
import numpy as np
import pytest
from numpy.testing import assert_allclose

from app.core.db import make_engine, make_sessionmaker
from app.labs.compile import loop_margins
from app.labs.controller_schemas import PoleChoiceIn
from app.labs.controllers import design_state_space
from app.labs.plant import PlantModel
from tests.app.labs.api import strict_json
from tests.app.labs.conftest import LabsApi
from tests.support.api import bearer, wait_for_run
from tests.support.factories import Lab, make_lab
from tests.support.live import LiveServer, serve, settings_for

SS = "/api/v1/designs/state-space"
PID = "/api/v1/designs/pid"
SIM = "/api/v1/simulations"
POLES = {"zeta_cl": 0.5, "wn_cl_rad_s": 40.0, "p": 60.0}
KP = 6.477037748
PAPER = {"k": 8.34, "zeta": 1.0, "wn_rad_s": 40.0, "deadzone": 0.0}
LINEAR_PULSE: dict[str, Any] = {"kind": "pulse", "amplitude": 10.0, "width_s": 1.5, "period_s": 3.0}
PAPER_PULSE: dict[str, Any] = {**LINEAR_PULSE, "amplitude": 90.0}
FACTOR = 0.5  # the page's default: the design's model says the motor is half as strong


def _post(api: LabsApi, path: str, **body: Any) -> Any:
    return strict_json(api.client.post(path, json=body, headers=api.alice))


def _codes(reply: dict[str, Any]) -> list[str]:
    return [w["code"] for w in reply["warnings"]]


def _overshoot_pct(t: list[float], y: list[float], pulse: dict[str, Any]) -> float:
    """A student's reading of the plot: the largest y while the first pulse is on, in % of its
    amplitude."""
    on = np.asarray(t) < pulse["width_s"]
    peak = float(np.max(np.asarray(y, dtype=float)[on]))
    amplitude = float(pulse["amplitude"])
    return 100.0 * (peak - amplitude) / amplitude


def test_the_papers_90_degree_pulse_saturates_and_the_design_says_so(labs_api: LabsApi) -> None:
    """90°: kp·90 ≈ 583 units at the edge, far beyond ±100; the largest linear step is
    100/kp = 15.44°, the warning names it. 10°: linear, no warning."""
    paper = _post(labs_api, SS, gamma=10.0, reference=PAPER_PULSE, duration_s=3.0, **POLES)
    found = paper["prediction"]["saturation"]
    assert_allclose(found["largest_linear_step"], 100.0 / KP, rtol=1e-6)
    assert (found["u_max"], found["reference_step"]) == (100.0, 90.0)
    assert found["samples_at_limit"] >= 4 and 0.01 < found["share_at_limit"] < 0.5
    (warning,) = [w for w in paper["warnings"] if w["code"] == "saturation"]
    assert "Saturation hides the designed response" in warning["message"]
    assert "15.4°" in warning["message"] and "90°" in warning["message"]

    linear = _post(labs_api, SS, gamma=10.0, reference=LINEAR_PULSE, duration_s=3.0, **POLES)
    found = linear["prediction"]["saturation"]
    assert found["reference_step"] == 10.0 and found["samples_at_limit"] == 0
    assert "saturation" not in _codes(linear)
    # Discrete designs carry the linear loop's step figures.
    assert_allclose(linear["overshoot_pct"], 12.144, atol=1e-3)
    assert linear["rise_s"] > 0 and linear["settling_s"] > linear["rise_s"]


def test_a_continuous_design_says_where_a_station_would_clip(labs_api: LabsApi) -> None:
    """Eq. 4 with the default 90° step: the linear u would be clipped (kp = 7.19 → 647 units);
    the largest linear step, by linearity, is 100/7.194 = 13.9°."""
    design = _post(labs_api, SS, ts_ms=None, gamma=10.0, duration_s=1.0, **POLES)
    found = design["prediction"]["saturation"]
    assert_allclose(found["largest_linear_step"], 100.0 / 7.194245, rtol=1e-3)
    assert found["samples_at_limit"] > 0
    assert "saturation" in _codes(design)


def test_lab2_predictions_report_saturation_too(labs_api: LabsApi) -> None:
    """A P loop on the 90 °/s ramp stays linear (largest step 100/kp); kp = 10 is unstable and
    its prediction is a saturated limit cycle: most samples at ±100, and the warning says so.
    Compared designs and simulations report it as well."""
    design = _post(
        labs_api, PID, kp=0.5, ki=0.0, kd=0.0, compare=[{"kp": 10.0}], omit=["root_locus", "bode"]
    )
    found = design["prediction"]["saturation"]
    assert found["samples_at_limit"] == 0
    assert_allclose(found["largest_linear_step"], 200.0, rtol=1e-9)
    unstable = design["compare"][0]["prediction"]["saturation"]
    assert unstable["largest_linear_step"] is None  # no linear step for an unstable loop
    assert unstable["share_at_limit"] > 0.3
    (warning,) = [w["message"] for w in design["warnings"] if w["code"] == "saturation"]
    assert warning.startswith("Compared design kp = 10, ki = 0, kd = 0: ")  # not kp = 0.5
    assert "of the predicted samples are at the power limit ±100" in warning
    run = {"ts_ms": 10, "duration_s": 3.0, "reference": PAPER_PULSE}
    sim = _post(labs_api, SIM, **run, controller={"kind": "state_space", "gamma": 10.0, **POLES})
    assert sim["saturation"]["reference_step"] == 90.0 and sim["saturation"]["share_at_limit"] > 0
    assert "saturation" in _codes(sim)


@pytest.fixture
def nominal(db_url: str) -> Iterator[tuple[LiveServer, Lab]]:
    """A live server whose twins run unpaced; no station has a calibration, so every twin is
    the nominal motor (the paper's model)."""
    engine = make_engine(db_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db)
    engine.dispose()
    with serve(settings_for(db_url, twin_realtime=False)) as server:
        yield server, lab


def _run(server: LiveServer, headers: dict[str, str], body: dict[str, Any]) -> dict[str, Any]:
    reply = httpx.post(f"{server.base_url}/api/v1/runs", json=body, headers=headers)
    assert reply.status_code == 201, reply.text
    run = wait_for_run(server.base_url, headers, reply.json()["id"], {"completed"}, 60)
    data = httpx.get(f"{server.base_url}/api/v1/runs/{run['id']}/data?format=json", headers=headers)
    assert data.status_code == 200, data.text
    columns: dict[str, Any] = data.json()["data"]
    return columns


def test_the_default_experiment_shows_the_design_on_the_nominal_motor(
    nominal: tuple[LiveServer, Lab],
) -> None:
    """The Lab 3 page's defaults (10° pulse, γ = 10) run on the nominal motor through the real
    run path (POST /runs → the station's twin): the measured overshoot is within 3 points of
    the linear design's 12.1 %, and γ = 0.84 measures the same (separation); the paper's 90°
    measures far less (saturation)."""
    server, lab = nominal
    alice = bearer(server.base_url, "alice", "pw-alice")
    design = httpx.post(
        f"{server.base_url}{SS}",
        json={**POLES, "gamma": 10.0, "reference": LINEAR_PULSE, "duration_s": 3.0},
        headers=alice,
    ).json()
    run = {"ts_ms": 10, "duration_s": 3.0, "station_id": lab.station_ids["S01"], "simulate": True}
    measured = {}
    for gamma, pulse in ((10.0, LINEAR_PULSE), (0.84, LINEAR_PULSE), (10.0, PAPER_PULSE)):
        controller = {"kind": "state_space", "gamma": gamma, **POLES}
        data = _run(server, alice, {**run, "reference": pulse, "controller": controller})
        measured[gamma, pulse["amplitude"]] = _overshoot_pct(data["t_s"], data["y_deg"], pulse)
    assert abs(measured[10.0, 10.0] - design["overshoot_pct"]) <= 3.0
    assert abs(measured[0.84, 10.0] - measured[10.0, 10.0]) <= 3.0
    assert measured[10.0, 90.0] < design["overshoot_pct"] - 5.0


def test_the_gain_margin_left_on_the_motor_is_the_designs_times_the_factor() -> None:
    """A design for k × f scales K, kp and L by 1/f: on the true motor the loop gain is 1/f
    times the design's, so the gain margin left is exactly the design's × f (what the page
    says): 2.966 × 0.5 = 1.48 for γ = 10, 2.30 × 0.5 = 1.15 for γ = 0.84."""
    paper = PlantModel.paper()
    wrong = PlantModel(paper.k * FACTOR, paper.zeta, paper.wn_rad_s, 0.0)
    for gamma, gm in ((10.0, 2.97), (0.84, 2.30)):
        choice = PoleChoiceIn(gamma=gamma, **POLES)
        on_model = loop_margins(
            design_state_space(choice, wrong, 10).controller, wrong.zoh(10)
        ).gain_margin
        on_motor = loop_margins(
            design_state_space(choice, wrong, 10).controller, paper.zoh(10)
        ).gain_margin
        assert_allclose(on_model, gm, atol=5e-3)
        assert_allclose(on_motor, on_model * FACTOR, rtol=1e-6)


@pytest.mark.parametrize("seed", [None, *range(1, 16)])
def test_the_slow_estimator_overshoots_more_on_a_mistuned_model(
    labs_api: LabsApi, seed: int | None
) -> None:
    """The page's γ experiment on every demo station's simulated motor: designed for k × 0.5,
    γ = 0.84 overshoots the 10° pulse at least 15 points more than γ = 10 (the designs' gain
    margins: 2.97 and 2.30)."""
    wrong = {**PAPER, "k": PAPER["k"] * FACTOR}
    overshoot = {}
    for gamma, gm in ((10.0, 2.97), (0.84, 2.30)):
        design = _post(
            labs_api, SS, plant=wrong, gamma=gamma, reference=LINEAR_PULSE, duration_s=3.0, **POLES
        )
        assert_allclose(design["gain_margin"], gm, atol=5e-3)
        sim = _post(
            labs_api,
            SIM,
            ts_ms=10,
            duration_s=3.0,
            reference=LINEAR_PULSE,
            controller={"kind": "state_space", "gamma": gamma, "plant": wrong, **POLES},
            plant=PAPER,
            model="faithful",
            seed=seed,
        )
        overshoot[gamma] = _overshoot_pct(sim["t_s"], sim["y_deg"], LINEAR_PULSE)
    assert overshoot[0.84] >= overshoot[10.0] + 15.0, overshoot
