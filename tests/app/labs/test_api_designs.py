"""POST /api/v1/designs/pid and /designs/state-space: control-reference.md values over HTTP."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from numpy.testing import assert_allclose

from tests.app.labs.api import error_fields, strict_json
from tests.app.labs.conftest import LabsApi
from tests.conftest import api_token
from tests.support.live import LiveServer

PID = "/api/v1/designs/pid"
SS = "/api/v1/designs/state-space"
PAPER_POLES = {"zeta_cl": 0.5, "wn_cl_rad_s": 40.0, "p": 60.0}
A_REF = [-2.3406400921, 1.7899690562, -0.4493289641]
B_REF = [1.828151e-3, 6.0110546e-3, 1.2254463e-3]
BETA_REF = [-2.0890040073, 1.5155955412, -0.3678794412]
K_REF = [0.2397950815, -0.3133073426, 0.0735122611]
KP_REF = 6.477037748
README = Path(__file__).resolve().parents[3] / "README.md"
MARGIN_FIELDS = [
    "gain_margin",
    "gain_margin_db",
    "gm_omega_rad_s",
    "phase_margin_deg",
    "pm_omega_rad_s",
]
PAPER = {"k": 8.34, "zeta": 1.0, "wn_rad_s": 40.0}


def _post(client: TestClient, path: str, headers: dict[str, str], **body: Any) -> Any:
    return strict_json(client.post(path, json=body, headers=headers))


def _complex(pairs: list[list[float]]) -> np.ndarray:
    return np.sort_complex(np.array([re + 1j * im for re, im in pairs]))


def test_continuous_pid_critical_gain_and_margins(labs_api: LabsApi) -> None:
    """kp_crit = 2ζωn/k = 9.5923 at 40 rad/s; at kp = 1 GM 9.5923, PM 67.33° at 8.018 rad/s."""
    design = _post(labs_api.client, PID, labs_api.alice, kp=1.0, ts_ms=None)
    assert design["plant"] == {
        "k": 8.34,
        "zeta": 1.0,
        "wn_rad_s": 40.0,
        "deadzone": 0.0,
        "source": "paper",
        "team_model_id": None,
    }
    assert design["stable"] is True and design["pole_plane"] == "s"
    assert_allclose(design["kp_critical"], 9.5923, atol=5e-5)
    assert_allclose(design["kp_critical_omega_rad_s"], 40.0, rtol=1e-6)
    assert_allclose(design["gain_margin"], 9.5923, atol=5e-5)
    assert_allclose(design["gm_omega_rad_s"], 40.0, rtol=1e-6)
    assert_allclose(design["phase_margin_deg"], 67.33, atol=5e-3)
    assert_allclose(design["pm_omega_rad_s"], 8.018, atol=5e-4)
    assert design["controller"] is None
    assert design["prediction"]["model"] == "continuous"


def test_discrete_pid_critical_gains_and_phase_margin(labs_api: LabsApi) -> None:
    """Zoh plant at 10 ms: kp_crit 6.9640, PM 65.04° at kp = 1; ki_crit at kp = 0.5: 8.5265."""
    design = _post(labs_api.client, PID, labs_api.alice, kp=1.0, ts_ms=10)
    assert_allclose(design["kp_critical"], 6.9640, atol=5e-5)
    assert_allclose(design["phase_margin_deg"], 65.04, atol=5e-3)
    pi = _post(labs_api.client, PID, labs_api.alice, kp=0.5, ki=5.0, ts_ms=10)
    assert_allclose(pi["ki_critical"], 8.5265, atol=5e-5)
    # With ki = 5 the loop needs a minimum kp too: the stable kp interval has both ends.
    assert 0.0 < pi["kp_stable_min"] < 0.5 < pi["kp_critical"] < 6.9640
    assert pi["kp_critical_reason"].startswith("stable only for kp in")
    assert design["kp_stable_min"] is None
    continuous = _post(labs_api.client, PID, labs_api.alice, kp=0.5, ki=5.0, ts_ms=None)
    assert_allclose(continuous["ki_critical"], 9.4788, atol=5e-5)
    assert_allclose(continuous["slowest_pole_s"][0], -1.0546, atol=5e-4)


@pytest.mark.parametrize(("kp", "expected"), [(0.1, 1.19904), (0.5, 0.23981)])
@pytest.mark.parametrize("ts_ms", [None, 10])
def test_ramp_error_per_slope(
    labs_api: LabsApi, kp: float, expected: float, ts_ms: int | None
) -> None:
    """P only: e_ss/R = 1/(k·kp), continuous and discrete; PI tracks a ramp exactly."""
    design = _post(labs_api.client, PID, labs_api.alice, kp=kp, ts_ms=ts_ms)
    assert_allclose(design["ramp_error_per_slope"], expected, atol=5e-6)
    assert (
        _post(labs_api.client, PID, labs_api.alice, kp=0.5, ki=5.0, ts_ms=ts_ms)[
            "ramp_error_per_slope"
        ]
        == 0.0
    )


def test_discrete_pi_compiles_to_the_tustin_integrator(labs_api: LabsApi) -> None:
    """kp = 0.5, ki = 5 at 10 ms: x⁺ = x + e, u = ki·Ts·x + (kp + ki·Ts/2)·e; stable."""
    design = _post(labs_api.client, PID, labs_api.alice, kp=0.5, ki=5.0, ts_ms=10)
    controller = design["controller"]
    assert controller["kind"] == "lti"
    assert_allclose(controller["A"], [[1.0]])
    assert_allclose(controller["B"], [[1.0, -1.0]])
    assert_allclose(controller["C"], [[0.05]], rtol=1e-12)
    assert_allclose(controller["D"], [[0.525, -0.525]], rtol=1e-12)
    assert design["stable"] is True and design["pole_plane"] == "z"
    assert max(abs(complex(re, im)) for re, im in design["closed_loop_poles"]) < 1.0


def test_the_ramp_prediction_runs_the_compiled_controller(labs_api: LabsApi) -> None:
    """Default ramp 90 °/s for 5 s at 10 ms: 500 samples lagging by R·e_ss/R = 21.6°."""
    design = _post(labs_api.client, PID, labs_api.alice, kp=0.5, ts_ms=10)
    prediction = design["prediction"]
    assert (prediction["model"], prediction["outcome"], prediction["stride"]) == (
        "linear",
        "completed",
        1,
    )
    assert prediction["n_samples"] == len(prediction["t_s"]) == 500
    assert_allclose(prediction["t_s"][:3], [0.0, 0.01, 0.02])
    assert_allclose(prediction["r"][-1], 90.0 * prediction["t_s"][-1], rtol=1e-12)
    lag = prediction["r"][-1] - prediction["y_deg"][-1]
    assert abs(lag - 90.0 * 0.23981) < 1.5  # the encoder's whole degrees
    assert_allclose(
        prediction["u"][-1], np.round(0.5 * (prediction["r"][-1] - prediction["y_deg"][-1]))
    )


def test_unstable_gains_are_predicted_with_the_verdict(labs_api: LabsApi) -> None:
    """Fig. 5a: kp = 10 is unstable; Fig. 5b: ki = 10 at kp = 0.5 too. Accepted and predicted."""
    for gains in ({"kp": 10.0}, {"kp": 0.5, "ki": 10.0}):
        design = _post(labs_api.client, PID, labs_api.alice, ts_ms=10, **gains)
        assert design["stable"] is False
        assert design["verdict"].startswith("unstable")
        assert "unstable" in [w["code"] for w in design["warnings"]]
        assert design["ramp_error_per_slope"] is None
        assert len(design["prediction"]["y_deg"]) == 500
    wild = _post(labs_api.client, PID, labs_api.alice, kp=10.0, ts_ms=10)["prediction"]
    assert max(abs(u) for u in wild["u"]) == 100  # saturated, contained by the limits


def test_an_unstable_loop_has_null_margins_and_says_why(labs_api: LabsApi) -> None:
    """kp = 0.1, ki = 5 is unstable at 10 ms and in continuous time: every margin field is null
    with "margins describe a stable loop" (not an infinite margin, not 4.5e-8)."""
    body = {"kp": 0.1, "ki": 5.0, "ts_ms": 10, "compare_continuous": True}
    design = _post(labs_api.client, PID, labs_api.alice, **body)
    for facts in (design, design["continuous"]):
        assert facts["stable"] is False
        assert [facts[f] for f in MARGIN_FIELDS] == [None] * len(MARGIN_FIELDS)
    messages = {w["code"]: w["message"] for w in design["warnings"]}
    assert (
        "margins describe a stable loop; this one is unstable"
        in messages["margins_unstable_loop"].lower()
    )
    assert "gain_margin_infinite" not in messages and "phase_margin_undefined" not in messages


def test_compare_returns_several_ramp_responses(labs_api: LabsApi) -> None:
    """Fig. 5a in one call: kp = 0.1, 0.5, 10, each predicted; the verdicts differ."""
    body = {"kp": 0.1, "compare": [{"kp": 0.5}, {"kp": 10.0}], "compare_continuous": True}
    design = _post(labs_api.client, PID, labs_api.alice, **body)
    assert [c["kp"] for c in design["compare"]] == [0.5, 10.0]
    assert [c["stable"] for c in design["compare"]] == [True, False]
    assert_allclose(design["compare"][0]["ramp_error_per_slope"], 0.23981, atol=5e-6)
    assert all(len(c["prediction"]["y_deg"]) == 500 for c in design["compare"])
    assert all(c["continuous"]["model"] == "continuous" for c in design["compare"])
    assert design["compare"][0]["prediction"]["y_deg"] != design["prediction"]["y_deg"]


def test_compare_continuous_shows_the_effect_of_sampling(labs_api: LabsApi) -> None:
    """kp = 8 is stable in continuous time (kp_crit 9.5923) but not at 10 ms (6.9640)."""
    design = _post(labs_api.client, PID, labs_api.alice, kp=8.0, ts_ms=10, compare_continuous=True)
    continuous = design["continuous"]
    assert (design["stable"], continuous["stable"]) == (False, True)
    assert_allclose(continuous["kp_critical"], 9.5923, atol=5e-5)
    assert_allclose(design["kp_critical"], 6.9640, atol=5e-5)
    assert continuous["prediction"]["model"] == "continuous"
    assert continuous["pole_plane"] == "s"
    assert len(continuous["prediction"]["t_s"]) <= 1001


def test_a_tustin_plant_hides_the_effect_of_sampling(labs_api: LabsApi) -> None:
    """plant_method 'tustin' keeps kp_crit = 9.5923 at 10 ms, and says why not to use it."""
    design = _post(labs_api.client, PID, labs_api.alice, kp=1.0, ts_ms=10, plant_method="tustin")
    assert_allclose(design["kp_critical"], 9.5923, atol=5e-4)
    assert "tustin_plant" in [w["code"] for w in design["warnings"]]


def test_root_locus_and_bode_data(labs_api: LabsApi) -> None:
    """The locus at the design's kp is its closed loop; Bode stops at Nyquist when discrete."""
    design = _post(labs_api.client, PID, labs_api.alice, kp=2.0, kd=0.02, ts_ms=10)
    locus = design["root_locus"]
    assert (locus["vary"], locus["plane"]) == ("kp", "z")
    at_kp = locus["loci"][locus["gains"].index(2.0)]
    assert_allclose(_complex(at_kp), _complex(design["closed_loop_poles"]), atol=1e-9)
    assert max(locus["gains"]) >= 2 * design["kp_critical"]
    bode = design["bode"]
    assert len(bode["omega_rad_s"]) == len(bode["magnitude"]) == len(bode["phase_deg"])
    assert max(bode["omega_rad_s"]) <= np.pi / 0.01 + 1e-6
    assert_allclose(bode["magnitude_db"], 20 * np.log10(bode["magnitude"]), rtol=1e-9)


def test_an_infinite_gain_margin_is_null_with_a_note(labs_api: LabsApi) -> None:
    """A continuous PD loop never reaches −180°: gain margin null, a warning, no Infinity."""
    design = _post(labs_api.client, PID, labs_api.alice, kp=1.0, kd=0.05, ts_ms=None)
    assert design["gain_margin"] is None and design["gm_omega_rad_s"] is None
    assert "gain_margin_infinite" in [w["code"] for w in design["warnings"]]
    assert design["prediction"]["u"] is None  # an ideal derivative: r → u is improper


def test_designs_default_to_the_teams_saved_model(client: TestClient) -> None:
    """Team A saves k = 5: its designs use it (kp_crit = 2ζωn/k = 16); team B keeps the paper's."""
    alice = api_token(client, "alice", "pw-alice")
    plant = {"k": 5.0, "zeta": 1.0, "wn_rad_s": 40.0}
    saved = client.put("/api/v1/models/team", json={"plant": plant}, headers=alice)
    assert saved.status_code == 200, saved.text
    bob = api_token(client, "bob", "pw-bob")
    design = _post(client, PID, bob, kp=1.0, ts_ms=None)
    assert design["plant"]["source"] == "team"
    assert design["plant"]["team_model_id"] == saved.json()["id"]
    assert_allclose(design["kp_critical"], 16.0, rtol=1e-9)
    carol = api_token(client, "carol", "pw-carol")
    assert _post(client, PID, carol, kp=1.0, ts_ms=None)["plant"]["source"] == "paper"
    given = _post(client, PID, bob, kp=1.0, ts_ms=None, plant={**plant, "k": 8.34})
    assert given["plant"]["source"] == "request"
    ss = _post(client, SS, bob, ts_ms=None, **PAPER_POLES)
    assert_allclose(ss["kp"], 96000 / (5.0 * 1600), rtol=1e-12)


PID_BAD = [
    ("kp", '{"kp": NaN}'),
    ("ki", '{"kp": 1, "ki": Infinity}'),
    ("kd", '{"kp": 1, "kd": -Infinity}'),
    ("ts_ms", '{"kp": 1, "ts_ms": 0}'),
    ("ts_ms", '{"kp": 1, "ts_ms": -10}'),
    ("ts_ms", '{"kp": 1, "ts_ms": 10.5}'),
    ("ts_ms", '{"kp": 1, "ts_ms": 5000}'),
    ("filter_rad_s", '{"kp": 1, "filter_rad_s": 0}'),
    ("plant.k", '{"kp": 1, "plant": {"k": 0, "zeta": 1, "wn_rad_s": 40}}'),
    ("plant.wn_rad_s", '{"kp": 1, "plant": {"k": 8, "zeta": 1, "wn_rad_s": NaN}}'),
    ("compare", '{"kp": 1, "compare": [' + ", ".join(['{"kp": 1}'] * 11) + "]}"),
    ("compare.0.kp", '{"kp": 1, "compare": [{"kp": NaN}]}'),
    ("duration_s", '{"kp": 1, "duration_s": 1000}'),
    (
        "reference.ramp.slope_per_s",
        '{"kp": 1, "reference": {"kind": "ramp", "slope_per_s": 1e300}}',
    ),
    ("colour", '{"kp": 1, "colour": "red"}'),
]


@pytest.mark.parametrize(("field", "text"), PID_BAD, ids=[f for f, _ in PID_BAD])
def test_bad_pid_input_is_422_naming_the_field(labs_api: LabsApi, field: str, text: str) -> None:
    """Non-finite gains, Ts ≤ 0 or fractional, too many designs: 422 with the field."""
    headers = {**labs_api.alice, "Content-Type": "application/json"}
    assert field in error_fields(labs_api.client.post(PID, content=text, headers=headers))


def test_eq6_discrete_design(labs_api: LabsApi) -> None:
    """a, b, β, K, kp of eq. 6 at 10 ms; Φ, Γ, H in the discrete controllable-canonical form."""
    design = _post(labs_api.client, SS, labs_api.alice, gamma=10.0, **PAPER_POLES)
    assert_allclose(design["a"], A_REF, rtol=1e-10)
    assert_allclose(design["b"], B_REF, rtol=1e-6)
    assert_allclose(design["beta"], BETA_REF, rtol=1e-10)
    assert_allclose(design["K"], [K_REF], rtol=1e-9)
    assert_allclose(design["kp"], KP_REF, rtol=1e-9)
    phi = np.vstack([-np.array(A_REF), [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    assert_allclose(design["Phi"], phi, rtol=1e-10)
    assert design["Gamma"] == [[1.0], [0.0], [0.0]]
    assert_allclose(design["H"], [B_REF], rtol=1e-6)
    assert_allclose(design["k_total"], np.add([K_REF], KP_REF * np.array([B_REF])), rtol=1e-6)
    assert_allclose(design["F"], [[-80, -1600, 0], [1, 0, 0], [0, 1, 0]])
    assert_allclose(design["H_continuous"], [[0, 0, 13344]])


@pytest.mark.parametrize(
    ("gamma", "lp", "gain_margin", "aliased"),
    [
        (10.0, [465.01718, 272.08267, 89.15250], 2.97, True),
        (0.84, [19.378444, 12.723911, 4.069018], 2.30, False),
    ],
)
def test_estimator_gains_margins_and_aliasing(
    labs_api: LabsApi,
    gamma: float,
    lp: list[float],
    gain_margin: float,
    aliased: bool,
) -> None:
    """Lp for γ = 10 and γ = 0.84; GM 2.97 → 2.30; γ = 10 passes Nyquist (a warning); the
    linear step's figures are the design's whatever γ (12.14 %, separation)."""
    design = _post(
        labs_api.client, SS, labs_api.alice, gamma=gamma, estimator="prediction", **PAPER_POLES
    )
    assert_allclose(np.ravel(design["L"]), lp, rtol=1e-7)
    assert_allclose(np.ravel(design["Lp"]), lp, rtol=1e-7)
    assert_allclose(design["gain_margin"], gain_margin, atol=5e-3)
    assert_allclose(
        [design["overshoot_pct"], design["rise_s"], design["settling_s"]],
        [12.144, 0.05074, 0.23450],
        rtol=1e-3,
    )
    codes = [w["code"] for w in design["warnings"]]
    assert ("estimator_beyond_nyquist" in codes) is aliased
    desired_s = _complex(design["desired_poles_s"])
    assert_allclose(_complex(design["estimator_poles_s"]), desired_s * gamma, rtol=1e-12)
    assert_allclose(
        _complex(design["estimator_poles_z"]), np.sort_complex(np.exp(desired_s * gamma * 0.01))
    )
    # Separation: the loop's poles are the controller's and the estimator's.
    expected = np.concatenate(
        [_complex(design["desired_poles_z"]), _complex(design["estimator_poles_z"])]
    )
    assert_allclose(_complex(design["closed_loop_poles"]), np.sort_complex(expected), atol=1e-6)
    assert design["stable"] is True


@pytest.mark.parametrize(
    ("estimator", "gm", "pm", "pm_omega"),
    [("prediction", 2.7285, 37.084, 27.562), ("current", 2.7208, 36.728, 27.735)],
)
def test_margins_at_1_ms_with_the_slow_estimator(
    labs_api: LabsApi, estimator: str, gm: float, pm: float, pm_omega: float
) -> None:
    """Ts = 1 ms, γ = 0.84: the compiled loop's PM is 37.08° at 27.6 rad/s (not 1.25° at 95
    rad/s), 36.73° with the current estimator (not 39.2°); no margin warning."""
    body = {**PAPER_POLES, "ts_ms": 1, "gamma": 0.84, "estimator": estimator, "duration_s": 1.0}
    design = _post(labs_api.client, SS, labs_api.alice, **body)
    assert_allclose([design["gain_margin"], design["phase_margin_deg"]], [gm, pm], atol=1e-3)
    assert_allclose(design["pm_omega_rad_s"], pm_omega, atol=1e-3)
    assert not [w for w in design["warnings"] if "margin" in w["code"]]


def test_current_estimator_and_output_feedback_only(labs_api: LabsApi) -> None:
    """Current form: Lp = Φ·Lc; K = 0: no estimator, gain margin 1.075 (it rings)."""
    current = _post(
        labs_api.client, SS, labs_api.alice, gamma=10.0, estimator="current", **PAPER_POLES
    )
    assert current["estimator"] == "current"
    assert_allclose(np.array(current["Phi"]) @ np.array(current["Lc"]), current["Lp"], rtol=1e-9)
    assert current["L"] == current["Lc"]
    only = _post(labs_api.client, SS, labs_api.alice, output_feedback_only=True, **PAPER_POLES)
    assert only["K"] == [[0.0, 0.0, 0.0]] and only["estimator"] == "none" and only["L"] is None
    assert_allclose(only["kp"], KP_REF, rtol=1e-9)
    assert_allclose(only["gain_margin"], 1.075, atol=5e-4)
    assert "small_gain_margin" in [w["code"] for w in only["warnings"]]
    assert only["controller"]["A"] == [] and only["controller"]["D"] == [[only["kp"], -only["kp"]]]


def test_the_step_prediction_reaches_the_reference(labs_api: LabsApi) -> None:
    """Default step of 90°: the compiled loop settles on 90 (unit DC gain of eq. 6)."""
    design = _post(labs_api.client, SS, labs_api.alice, gamma=0.84, **PAPER_POLES)
    prediction = design["prediction"]
    assert prediction["r"][-1] == 90.0
    assert abs(prediction["y_deg"][-1] - 90.0) <= 1.0
    assert max(prediction["y_deg"]) > 90.0  # the dominant pair's overshoot


def test_eq4_continuous_design(labs_api: LabsApi) -> None:
    """ts_ms null: α = [100, 4000, 96000], K = [20, 2400, 0], kp = 7.194245, 12.2 % overshoot;
    margins cut at y with the estimator like the discrete ones (γ = 10: GM 13.58, PM 53.01°)."""
    design = _post(labs_api.client, SS, labs_api.alice, ts_ms=None, gamma=10.0, **PAPER_POLES)
    assert_allclose(design["alpha"], [100.0, 4000.0, 96000.0], rtol=1e-12)
    assert_allclose(
        [design["gain_margin"], design["phase_margin_deg"]], [13.582, 53.012], atol=1e-3
    )
    assert_allclose([design["rise_s"], design["settling_s"]], [0.05005, 0.23429], rtol=1e-3)
    slow = _post(labs_api.client, SS, labs_api.alice, ts_ms=None, gamma=0.84, **PAPER_POLES)
    assert_allclose([slow["gain_margin"], slow["phase_margin_deg"]], [2.8039, 37.007], atol=1e-3)
    assert_allclose(design["K"], [[20.0, 2400.0, 0.0]], atol=1e-9)
    assert_allclose(design["kp"], 7.194245, atol=5e-7)
    assert_allclose(design["overshoot_pct"], 12.2, atol=0.05)
    assert_allclose(design["F"], [[-80, -1600, 0], [1, 0, 0], [0, 1, 0]])
    assert design["G"] == [[1.0], [0.0], [0.0]]
    assert_allclose(design["H"], [[0, 0, 13344]])
    assert design["Phi"] is None and design["beta"] is None and design["controller"] is None
    assert_allclose(_complex(design["closed_loop_poles"]), _complex(design["desired_poles_s"]))
    y = design["prediction"]["y_deg"]
    assert_allclose(max(y), 90.0 * 1.122, rtol=2e-3)


def test_continuous_margins_without_an_estimator(labs_api: LabsApi) -> None:
    """Eq. 4 with K = 0 is kp·G cut at y: GM = kp_crit/kp = 9.5923/7.194245 = 4/3. Without γ
    the state is measured and only the kp path is cut: a stable loop with finite margins."""
    only = _post(
        labs_api.client, SS, labs_api.alice, ts_ms=None, output_feedback_only=True, **PAPER_POLES
    )
    assert_allclose(only["gain_margin"], 4.0 / 3.0, rtol=1e-9)
    assert_allclose(only["gm_omega_rad_s"], 40.0, rtol=1e-9)
    measured = _post(labs_api.client, SS, labs_api.alice, ts_ms=None, **PAPER_POLES)
    assert measured["estimator"] == "none" and measured["stable"] is True
    assert measured["phase_margin_deg"] is not None and measured["phase_margin_deg"] > 0


SS_BAD = [
    ("gamma", {"ts_ms": 500, "gamma": 10.0}),  # acker: unobservable at 500 ms (singular)
    ("gamma", {}),  # state feedback needs an estimator
    ("gamma", {"gamma": 0}),
    ("zeta_cl", {"zeta_cl": 1.5, "gamma": 10.0}),
    ("wn_cl_rad_s", {"wn_cl_rad_s": -1, "gamma": 10.0}),
    ("p", {"p": 0, "gamma": 10.0}),
    ("estimator", {"estimator": "kalman", "gamma": 10.0}),
    ("ts_ms", {"ts_ms": 2.5, "gamma": 10.0}),
]


@pytest.mark.parametrize(("field", "changes"), SS_BAD, ids=[f for f, _ in SS_BAD])
def test_bad_state_space_input_is_422_naming_the_field(
    labs_api: LabsApi, field: str, changes: dict[str, Any]
) -> None:
    """Poles that make acker singular, a missing γ, poles out of range: 422 with the field."""
    reply = labs_api.client.post(SS, json={**PAPER_POLES, **changes}, headers=labs_api.alice)
    assert field in error_fields(reply)


def test_an_unstable_state_space_design_is_predicted(labs_api: LabsApi) -> None:
    """Output feedback with kp above kp_crit (fast poles) is unstable, still predicted, finite."""
    design = _post(
        labs_api.client,
        SS,
        labs_api.alice,
        output_feedback_only=True,
        zeta_cl=0.7,
        wn_cl_rad_s=80.0,
        p=100.0,
    )
    assert design["stable"] is False and design["verdict"].startswith("unstable")
    codes = [w["code"] for w in design["warnings"]]
    assert "unstable" in codes and "margins_unstable_loop" in codes
    assert [design[f] for f in MARGIN_FIELDS] == [None] * len(MARGIN_FIELDS)
    assert [design[f] for f in ("overshoot_pct", "rise_s", "settling_s")] == [None] * 3
    assert len(design["prediction"]["y_deg"]) > 0


def test_readme_design_example_prints_what_it_says(live_server: LiveServer) -> None:
    """The README's second script designs kp = 0.5 at 10 ms and queues it as a pid run."""
    section = README.read_text().split("## Scripting the API", 1)[1]
    code = re.findall(r"```python\n(.*?)```", section, re.S)[1]
    code = code.replace('"http://127.0.0.1:8000"', repr(live_server.base_url))
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, str(README), "exec"), {})  # noqa: S102 - our own README
    promised = re.search(r"\n# (True .*)\n", code)
    assert promised is not None
    assert out.getvalue().split() == promised.group(1).split()


def test_the_verdict_writes_the_slowest_pole_for_people(labs_api: LabsApi) -> None:
    """A real slowest pole reads "-5.183", a complex one "-1.2 ± 3.4j": never "-5.183+0j"."""
    real = _post(labs_api.client, PID, labs_api.alice, kp=0.5, ts_ms=10, plant=PAPER)
    assert real["verdict"].startswith("stable: the slowest closed-loop pole is at s = -5.917 ")
    assert "j" not in real["verdict"]
    pair = _post(labs_api.client, PID, labs_api.alice, kp=0.5, ki=5.0, ts_ms=None, plant=PAPER)
    slowest = complex(*pair["slowest_pole_s"])
    assert abs(slowest.imag) > 0.01
    assert f"s = {slowest.real:.4g} ± {abs(slowest.imag):.4g}j rad/s" in pair["verdict"]
    assert "+0j" not in pair["verdict"] and "(" not in pair["verdict"]


def test_an_unstable_verdict_says_where_kp_would_be_stable(labs_api: LabsApi) -> None:
    """kp = 10 alone: stable only below 9.5923; kp = 0.1 with ki = 5 at 10 ms: too small a kp,
    stable only between 0.28504 and 6.72 (no raw field names in the sentence)."""
    alone = _post(labs_api.client, PID, labs_api.alice, kp=10.0, ts_ms=None, plant=PAPER)
    assert alone["stable"] is False
    assert "(stable only for 0 < kp < 9.5923 at this ki, kd)" in alone["verdict"]
    low = _post(labs_api.client, PID, labs_api.alice, kp=0.1, ki=5.0, ts_ms=10, plant=PAPER)
    assert low["stable"] is False
    assert "(stable only for 0.28504 < kp < 6.72 at this ki, kd)" in low["verdict"]
    assert "kp_critical" not in low["verdict"]


def test_omit_leaves_out_what_a_client_does_not_draw(labs_api: LabsApi) -> None:
    """omit: root locus, Bode and the compared sets' continuous responses come back null (a
    reply under half the full one); the facts, predictions and continuous loop stay."""
    body = {"kp": 0.5, "compare": [{"kp": 0.1}, {"kp": 10.0}], "compare_continuous": True}
    full = labs_api.client.post(PID, json=body, headers=labs_api.alice)
    omit = ["root_locus", "bode", "compare.continuous"]
    lean = labs_api.client.post(PID, json={**body, "omit": omit}, headers=labs_api.alice)
    design = strict_json(lean)
    assert design["root_locus"] is None and design["bode"] is None
    assert [c["continuous"] for c in design["compare"]] == [None, None]
    assert design["continuous"]["prediction"]["model"] == "continuous"
    kept = strict_json(full)
    for key in ("verdict", "kp_critical", "prediction", "gain_margin"):
        assert design[key] == kept[key]
    assert [c["prediction"] for c in design["compare"]] == [
        c["prediction"] for c in kept["compare"]
    ]
    assert len(lean.content) < len(full.content) / 2
    bad = labs_api.client.post(PID, json={**body, "omit": ["margins"]}, headers=labs_api.alice)
    assert error_fields(bad) == ["omit.0"]
