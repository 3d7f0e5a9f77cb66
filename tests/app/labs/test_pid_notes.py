"""Lab 2's notes on what the motor shows (``PidDesignOut.notes``) and Ts up to 50 ms: the notes'
figures recomputed on the simulator and with python-control."""

from __future__ import annotations

from typing import Any

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from app.labs.compile import compile_pid
from app.labs.pid import PidGains
from app.labs.pid_notes import ENCODER_RMS_DEG
from hardware.control.references import Ramp
from hardware.control.spec import RunSpec
from hardware.sim.loop import simulate
from hardware.sim.plant import NxtPlant, PlantParams
from tests.app.labs.api import strict_json
from tests.app.labs.conftest import LabsApi

PID = "/api/v1/designs/pid"
SS = "/api/v1/designs/state-space"
PAPER_G = control.tf([8.34 * 1600.0], [1.0, 80.0, 1600.0, 0.0])


def _design(labs_api: LabsApi, path: str = PID, **body: Any) -> dict[str, Any]:
    reply = labs_api.client.post(path, json=body, headers=labs_api.alice)
    design: dict[str, Any] = strict_json(reply)
    return design


def _notes(design: dict[str, Any]) -> dict[str, str]:
    return {n["code"]: n["message"] for n in design["notes"]}


def _kp_critical_zoh(ts_s: float) -> float:
    """The largest stable kp of the zoh plant at ``ts_s``, by bisection on the closed loop's
    poles (independent of app/labs/critical.py)."""
    plant = control.c2d(PAPER_G, ts_s, "zoh")
    lo, hi = 0.0, 20.0
    for _ in range(60):
        mid = (lo + hi) / 2
        stable = max(abs(control.feedback(mid * plant, 1).poles())) < 1.0
        lo, hi = (mid, hi) if stable else (lo, mid)
    return lo


def test_an_unstable_gain_set_carries_the_limit_cycle_note(labs_api: LabsApi) -> None:
    """Fig. 5a at Ts = 10 ms: kp 0.5 is stable but its compared kp 10 is not, and the note names
    it; kp 0.5 alone has no limit-cycle note; continuous kp 10 has it and no encoder note."""
    fig5a = [{"kp": 0.1, "ki": 0, "kd": 0}, {"kp": 10, "ki": 0, "kd": 0}]
    design = _design(labs_api, kp=0.5, ts_ms=10, compare=fig5a, omit=["root_locus", "bode"])
    assert design["stable"] is True
    note = _notes(design)["limit_cycle"]
    assert note.startswith("Unstable (kp 10, ki 0, kd 0): on the motor the power saturates")
    assert "still follows it on average" in note
    assert set(_notes(_design(labs_api, kp=0.5, ts_ms=10))) == {"encoder_masks_ts"}
    continuous = _design(labs_api, kp=10, ts_ms=None)
    assert continuous["stable"] is False
    assert set(_notes(continuous)) == {"limit_cycle"}


def test_an_unstable_loop_on_the_motor_is_a_limit_cycle_that_follows_the_ramp() -> None:
    """What the note says, on the simulated stations: kp 10 at 10 ms on the 90 °/s ramp stays
    within a few degrees of the ramp on average while swinging tens of degrees around it, with
    the power at ±100 a large share of the time; kp 0.5 never saturates."""
    for seed in (1, 5, 9):
        spec = RunSpec(10, 5.0, Ramp(90.0), controller=compile_pid(PidGains(10.0), 10))
        t, r, y, u = simulate(spec, NxtPlant.from_seed(seed)).columns
        error = (r - y)[t > 2.0]
        assert abs(error.mean()) < 5.0
        assert error.max() - error.min() > 20.0
        assert np.mean(np.abs(u) >= 100) > 0.3
        calm = RunSpec(10, 5.0, Ramp(90.0), controller=compile_pid(PidGains(0.5), 10))
        assert np.all(np.abs(simulate(calm, NxtPlant.from_seed(seed)).columns[3]) < 100)


def test_the_encoder_figures_of_the_note_are_the_simulators() -> None:
    """ENCODER_RMS_DEG: the paper's model without friction, through the 1° encoder, against the
    continuous loop (python-control), kp 0.5 on the 90 °/s ramp for 5 s, at each Ts; the change
    from 1 to 20 ms is smaller than the quantisation itself (1/√12 ≈ 0.29°)."""
    loop = control.feedback(0.5 * PAPER_G, 1)
    for ts_ms, stated in ENCODER_RMS_DEG:
        spec = RunSpec(ts_ms, 5.0, Ramp(90.0), controller=compile_pid(PidGains(0.5), ts_ms))
        t, _, y, _ = simulate(spec, NxtPlant(PlantParams.linear())).columns
        _, continuous = control.forced_response(loop, t, 90.0 * t)
        assert_allclose(np.sqrt(np.mean((y - continuous) ** 2)), stated, atol=0.005)
    by_ts = dict(ENCODER_RMS_DEG)
    assert by_ts[20] - by_ts[1] < 1 / np.sqrt(12)


@pytest.mark.parametrize("ts_ms", [1, 5, 10, 20, 50])
def test_every_offered_sample_period_designs_and_predicts(labs_api: LabsApi, ts_ms: int) -> None:
    """Each Ts the pages offer, 50 ms included: the PID's critical kp is the zoh loop's
    (python-control), the prediction is sampled at Ts, and Lab 3's eq. 6 design compiles."""
    design = _design(labs_api, kp=0.5, ts_ms=ts_ms, duration_s=2.0, omit=["root_locus", "bode"])
    assert_allclose(design["kp_critical"], _kp_critical_zoh(ts_ms / 1000), rtol=1e-6)
    assert_allclose(np.diff(design["prediction"]["t_s"]), ts_ms / 1000)
    lab3 = _design(labs_api, SS, zeta_cl=0.5, wn_cl_rad_s=40.0, p=60.0, gamma=10.0, ts_ms=ts_ms)
    assert lab3["ts_ms"] == ts_ms and lab3["controller"]["kind"] == "lti"


def test_at_50_ms_the_sampled_loop_is_visibly_different(labs_api: LabsApi) -> None:
    """kp 5 is stable in continuous time (kp_crit 9.59) and unstable at 50 ms (3.69)."""
    design = _design(labs_api, kp=5.0, ts_ms=50, compare_continuous=True, omit=["root_locus"])
    assert design["stable"] is False and design["continuous"]["stable"] is True
    assert_allclose(design["kp_critical"], 3.6874, atol=5e-5)
    assert_allclose(design["continuous"]["kp_critical"], 9.5923, atol=5e-5)
