"""Calibration and health checks end to end: REST, dispatcher, agent websocket, simulated motor."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import httpx
import pytest

from hardware.sim.plant import Fault, NxtPlant, params_for_model
from hardware.station.agent import StationConfig
from hardware.station.sim_device import SimDevice
from tests.support.api import bearer, wait_for_run
from tests.support.factories import PULSE_RUN, Lab
from tests.support.live import Agents, LiveServer, serve, settings_for, wait_online
from tests.support.patience import patient

PAPER_K = 8.34


@pytest.fixture
def motor() -> SimDevice:
    """S01's simulated motor (nominal plant), unpaced, reachable by the test for faults."""
    return SimDevice(name="S01", realtime=False)


@dataclass
class Setup:
    """The live server, the lab, and S01's current agent (a test may replace it)."""

    server: LiveServer
    lab: Lab
    agents: Agents

    def connect(self, motor: SimDevice) -> None:
        """Start a new agent for S01 on ``motor``."""
        token = self.lab.station_tokens["S01"]
        config = StationConfig(token=token, name="S01", device_factory=lambda: motor)
        self.agents = Agents(self.server.ws_url, [config])


@pytest.fixture
def setup(lab_db: tuple[str, Lab], motor: SimDevice) -> Iterator[Setup]:
    """A live server (health checks on, retried every 0.3 s when faulted) with S01 connected."""
    db_url, lab = lab_db
    settings = settings_for(db_url, health_interval_s=3600, health_retry_s=0.3)
    with serve(settings) as server:
        token = lab.station_tokens["S01"]
        config = StationConfig(token=token, name="S01", device_factory=lambda: motor)
        found = Setup(server, lab, Agents(server.ws_url, [config]))
        try:
            wait_online(server, 1)
            yield found
        finally:
            found.agents.stop()


@pytest.fixture
def station(setup: Setup) -> tuple[LiveServer, Lab]:
    """The live server and the lab of :func:`setup`."""
    return setup.server, setup.lab


def _get(server: LiveServer, headers: dict[str, str], path: str) -> Any:
    reply = httpx.get(f"{server.base_url}/api/v1{path}", headers=headers)
    assert reply.status_code == 200, reply.text
    return reply.json()


def _post(server: LiveServer, headers: dict[str, str], path: str) -> httpx.Response:
    return httpx.post(f"{server.base_url}/api/v1{path}", headers=headers)


def _calibrate(server: LiveServer, teacher: dict[str, str], station_id: int) -> dict[str, Any]:
    reply = _post(server, teacher, f"/stations/{station_id}/calibrate")
    assert reply.status_code == 202, reply.text
    return wait_for_run(server.base_url, teacher, reply.json()["run_id"], {"completed"}, 30)


def _wait_station(
    server: LiveServer,
    headers: dict[str, str],
    station_id: int,
    wanted: Callable[[dict[str, Any]], bool],
    timeout_s: float = 30,
) -> dict[str, Any]:
    deadline = time.monotonic() + patient(timeout_s)
    found = _get(server, headers, f"/stations/{station_id}")
    while not wanted(found) and time.monotonic() < deadline:
        time.sleep(0.05)
        found = _get(server, headers, f"/stations/{station_id}")
    assert wanted(found), f"station never reached the state wanted: {found}"
    station: dict[str, Any] = found
    return station


def test_calibration_stores_the_fitted_baseline(station: tuple[LiveServer, Lab]) -> None:
    """The standard pulse test on the nominal motor fits k ≈ 8.34 with the linear model and
    the core's k ≈ 9.64, ζ ≈ 1, ωn ≈ 40 (within the fit's 95 % interval) with friction (the
    Lab 1 page's default fit, which worksheets compare with); the list shows it."""
    server, lab = station
    teacher = bearer(server.base_url, "instructor", "instructor")
    s01 = lab.station_ids["S01"]
    run = _calibrate(server, teacher, s01)
    assert (run["purpose"], run["station_id"], run["ts_ms"], run["duration_s"]) == (
        "calibration",
        s01,
        10,
        10.0,
    )
    assert run["reference"]["amplitude"] == 20.0
    detail = _get(server, teacher, f"/stations/{s01}")
    baseline = detail["baseline"]
    assert baseline["run_id"] == run["id"]
    assert baseline["k"] == pytest.approx(PAPER_K, rel=0.02)
    assert baseline["wn_rad_s"] == pytest.approx(40.0, rel=0.15)
    assert baseline["residual_rms_deg"] < 2.0
    assert baseline["friction_k"] == pytest.approx(9.64, rel=0.05)
    # the nominal motor's battery sag takes ζ to 1.11 and ωn 10 % high (as on S05)
    assert abs(baseline["friction_zeta"] - 1.0) <= 0.15
    assert baseline["friction_wn_rad_s"] == pytest.approx(40.0, rel=0.15)
    assert 1.0 < baseline["friction_coulomb"] < 4.0
    assert [c["id"] for c in detail["calibrations"]] == [baseline["id"]]
    assert detail["health"]["ok"] is True
    assert (detail["status"], detail["fault_reason"]) == ("idle", None)
    listed = {s["name"]: s for s in _get(server, teacher, "/stations")}
    assert listed["S01"]["baseline"]["k"] == baseline["k"]
    assert listed["S02"]["baseline"] is None
    again = _calibrate(server, teacher, s01)
    history = _get(server, teacher, f"/stations/{s01}")["calibrations"]
    assert [c["run_id"] for c in history] == [again["id"], run["id"]]


def test_a_station_in_maintenance_can_be_calibrated_and_stays_out(
    station: tuple[LiveServer, Lab],
) -> None:
    """An instructor calibrates a repaired station before returning it; students still wait."""
    server, lab = station
    teacher = bearer(server.base_url, "instructor", "instructor")
    s01 = lab.station_ids["S01"]
    reason = {"reason": "motor replaced"}
    httpx.post(f"{server.base_url}/api/v1/stations/{s01}/maintenance", json=reason, headers=teacher)
    _calibrate(server, teacher, s01)
    detail = _get(server, teacher, f"/stations/{s01}")
    assert (detail["status"], detail["status_reason"]) == ("maintenance", "motor replaced")
    assert detail["baseline"]["k"] == pytest.approx(PAPER_K, rel=0.02)


def test_calibrating_an_unplugged_motor_faults_the_station(
    station: tuple[LiveServer, Lab], motor: SimDevice
) -> None:
    """No motion during the pulse test: no baseline, and the station is faulted saying why."""
    server, lab = station
    teacher = bearer(server.base_url, "instructor", "instructor")
    s01 = lab.station_ids["S01"]
    motor.plant.set_fault(Fault.UNPLUGGED)
    _calibrate(server, teacher, s01)
    detail = _get(server, teacher, f"/stations/{s01}")
    assert detail["status"] == "faulted"
    assert detail["status_reason"].startswith("calibration: no motion")
    assert (detail["baseline"], detail["calibrations"]) == (None, [])
    motor.plant.set_fault(Fault.NONE)
    _calibrate(server, teacher, s01)
    assert _get(server, teacher, f"/stations/{s01}")["status"] == "idle"


def test_health_check_faults_an_unplugged_motor_and_returns_it_when_fixed(
    station: tuple[LiveServer, Lab], motor: SimDevice
) -> None:
    """The brick answers but the motor is unplugged: faulted with the reason; plugged back in,
    the next periodic check returns the station to service by itself."""
    server, lab = station
    teacher = bearer(server.base_url, "instructor", "instructor")
    alice = bearer(server.base_url, "alice", "pw-alice")
    s01 = lab.station_ids["S01"]
    _calibrate(server, teacher, s01)
    motor.plant.set_fault(Fault.UNPLUGGED)
    queued = _post(server, teacher, f"/stations/{s01}/health-check")
    assert queued.status_code == 202, queued.text
    check = wait_for_run(server.base_url, teacher, queued.json()["run_id"], {"completed"}, 30)
    faulted = _get(server, teacher, f"/stations/{s01}")
    assert faulted["status"] == "faulted"
    assert faulted["status_reason"].startswith("health check: no motion")
    assert faulted["health"]["ok"] is False
    refused = httpx.post(
        f"{server.base_url}/api/v1/runs", json={**PULSE_RUN, "station_id": s01}, headers=alice
    )
    assert refused.status_code == 409 and "faulted: health check" in refused.json()["detail"]
    motor.plant.set_fault(Fault.NONE)
    back = _wait_station(server, teacher, s01, lambda s: s["fault_reason"] is None)
    assert back["health"]["ok"] is True
    assert back["health"]["detail"].startswith("gain ")
    served = httpx.post(
        f"{server.base_url}/api/v1/runs", json={**PULSE_RUN, "station_id": s01}, headers=alice
    ).json()
    wait_for_run(server.base_url, alice, served["id"], {"completed"}, 30)  # back in service
    mine = [r["id"] for r in _get(server, alice, "/runs?limit=500")]
    assert mine == [served["id"]]
    assert httpx.get(f"{server.base_url}/api/v1/runs/{check['id']}", headers=alice).status_code == (
        404
    )
    purposes = {r["purpose"] for r in _get(server, teacher, "/runs?limit=500")}
    assert purposes == {"calibration", "health", "experiment"}
    health_runs = _get(server, teacher, "/runs?purpose=health&limit=500")
    assert len(health_runs) >= 2 and {r["purpose"] for r in health_runs} == {"health"}


def test_health_check_names_the_gain_drift(
    station: tuple[LiveServer, Lab], motor: SimDevice
) -> None:
    """A motor that turns at half its calibrated gain is faulted with both figures."""
    server, lab = station
    teacher = bearer(server.base_url, "instructor", "instructor")
    s01 = lab.station_ids["S01"]
    _calibrate(server, teacher, s01)
    baseline_k = _get(server, teacher, f"/stations/{s01}")["baseline"]["k"]
    motor.plant = NxtPlant(params_for_model(PAPER_K / 2, 40.0))
    queued = _post(server, teacher, f"/stations/{s01}/health-check").json()
    wait_for_run(server.base_url, teacher, queued["run_id"], {"completed"}, 30)
    reason = _get(server, teacher, f"/stations/{s01}")["status_reason"]
    assert reason.startswith("health check: gain 4."), reason
    assert reason.endswith(f"vs baseline {baseline_k:.2f}, beyond 25 %")


def test_health_checks_need_staff_and_a_baseline(station: tuple[LiveServer, Lab]) -> None:
    """Students may not calibrate or check (403); a check without a baseline is 409; 404s."""
    server, lab = station
    teacher = bearer(server.base_url, "instructor", "instructor")
    alice = bearer(server.base_url, "alice", "pw-alice")
    s01 = lab.station_ids["S01"]
    assert _post(server, alice, f"/stations/{s01}/calibrate").status_code == 403
    assert _post(server, alice, f"/stations/{s01}/health-check").status_code == 403
    refused = _post(server, teacher, f"/stations/{s01}/health-check")
    assert (refused.status_code, refused.json()["detail"]) == (
        409,
        "station S01 has no baseline yet: calibrate it first",
    )
    assert _post(server, teacher, "/stations/999/calibrate").status_code == 404


def test_a_station_lost_mid_run_returns_to_service_after_a_passing_check(
    setup: Setup, motor: SimDevice
) -> None:
    """The agent vanishes mid-run: the run is interrupted and the calibrated station faulted;
    once it is back, a health check passes and the station is in service again by itself."""
    server, lab = setup.server, setup.lab
    teacher = bearer(server.base_url, "instructor", "instructor")
    alice = bearer(server.base_url, "alice", "pw-alice")
    s01 = lab.station_ids["S01"]
    _calibrate(server, teacher, s01)
    motor.realtime = True
    body = {**PULSE_RUN, "station_id": s01}
    run = httpx.post(f"{server.base_url}/api/v1/runs", json=body, headers=alice).json()
    wait_for_run(server.base_url, alice, run["id"], {"running"}, 20)
    setup.agents.kill()
    lost = wait_for_run(server.base_url, alice, run["id"], {"interrupted"}, 20)
    assert lost["status_reason"] == "station disconnected during the run"
    faulted = _get(server, teacher, f"/stations/{s01}")
    assert faulted["fault_reason"] == f"lost run {run['id']}: station disconnected during the run"
    motor.realtime = False
    setup.connect(motor)
    back = _wait_station(server, teacher, s01, lambda s: s["status"] == "idle")
    assert back["health"]["ok"] is True and back["fault_reason"] is None
    checks = _get(server, teacher, f"/runs?purpose=health&station_id={s01}")
    assert [r["status"] for r in checks] == ["completed"]


def test_the_history_lists_every_verdict_newest_first_and_plots_the_fit(
    station: tuple[LiveServer, Lab], motor: SimDevice
) -> None:
    """Calibration, a passing and a failing check: the history names each verdict, newest
    first and paged; the fit endpoint gives the run against the fitted model's response."""
    server, lab = station
    teacher = bearer(server.base_url, "instructor", "instructor")
    s01 = lab.station_ids["S01"]
    calibrated = _calibrate(server, teacher, s01)
    passed = _post(server, teacher, f"/stations/{s01}/health-check").json()["run_id"]
    wait_for_run(server.base_url, teacher, passed, {"completed"}, 30)
    motor.plant.set_fault(Fault.UNPLUGGED)
    failed = _post(server, teacher, f"/stations/{s01}/health-check").json()["run_id"]
    wait_for_run(server.base_url, teacher, failed, {"completed"}, 30)
    motor.plant.set_fault(Fault.NONE)
    checks = _get(server, teacher, f"/stations/{s01}/checks")
    assert [(c["run_id"], c["purpose"], c["ok"]) for c in checks[:3]] == [
        (failed, "health", False),
        (passed, "health", True),
        (calibrated["id"], "calibration", True),
    ]
    assert checks[0]["detail"].startswith("health check: no motion")
    assert checks[2]["detail"].startswith("calibrated: k = 8.")
    assert "; with friction (the Lab 1 fit): k = 9." in checks[2]["detail"]
    assert _get(server, teacher, f"/stations/{s01}/checks?limit=1&offset=1") == [checks[1]]
    [calibration] = _get(server, teacher, f"/stations/{s01}/calibrations")
    assert calibration["run_id"] == calibrated["id"]
    fit = _get(server, teacher, f"/stations/{s01}/calibrations/{calibration['id']}/fit")
    assert (fit["run_id"], len(fit["t_s"])) == (calibrated["id"], 500)
    assert max(fit["u"]) == 20.0 and fit["t_s"][-1] > 9.9
    misfit = [m - f for m, f in zip(fit["measured_deg"], fit["fitted_deg"], strict=True)]
    rms = (sum(d * d for d in misfit) / len(misfit)) ** 0.5
    assert rms == pytest.approx(calibration["residual_rms_deg"], abs=0.5)
    assert max(fit["measured_deg"]) - min(fit["measured_deg"]) > 100


def test_the_history_is_for_staff_and_names_a_missing_calibration(
    station: tuple[LiveServer, Lab],
) -> None:
    """Students get 403 for the verdicts and the fit; a calibration of no station is 404."""
    server, lab = station
    teacher = bearer(server.base_url, "instructor", "instructor")
    alice = bearer(server.base_url, "alice", "pw-alice")
    s01 = lab.station_ids["S01"]
    base = f"{server.base_url}/api/v1/stations/{s01}"
    assert httpx.get(f"{base}/checks", headers=alice).status_code == 403
    assert httpx.get(f"{base}/calibrations/1/fit", headers=alice).status_code == 403
    missing = httpx.get(f"{base}/calibrations/4242/fit", headers=teacher)
    assert missing.status_code == 404
    assert "no calibration 4242" in missing.json()["detail"]
    assert (
        httpx.get(f"{server.base_url}/api/v1/stations/4242/checks", headers=teacher).status_code
        == 404
    )
