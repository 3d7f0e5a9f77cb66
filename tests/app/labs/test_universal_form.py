"""Property: a compiled design run by the station runtime is python-control's linear loop.

The runtime rounds u to an integer and the encoder floors y; everything else is linear. With
a huge u_max, no plant saturation and a large reference, those two quantizations are small
disturbances: |q_u| ≤ 0.5 at the plant input and |q_y| < 1 at the measurement. Over the run
their effect on the angle is at most 0.5·‖S_u‖₁ + 1·‖S_y‖₁, the ℓ1 norms of the closed-loop
pulse responses from those two points to y over the same horizon, and the logged y is one more
floor away. That bound, plus 1e−9 of the signal for rounding, is the tolerance: honest, and
small next to the signal (which the test also checks).
"""

from __future__ import annotations

import control
import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from app.labs.compile import compile_design, compile_pid
from app.labs.critical import stability
from app.labs.estimator import EstimatorForm, design_estimator
from app.labs.linear_plant import LinearPlant
from app.labs.pid import PidGains
from app.labs.plant import PlantModel
from app.labs.statespace import PoleSpec, design_discrete
from hardware.control.references import Step
from hardware.control.spec import Limits, LtiController, RunSpec
from hardware.sim.loop import simulate

PAPER = PlantModel.paper()
DURATION_S = 1.5
UNLIMITED = Limits(u_max=10**9, max_angle_deg=1e15)
SETTINGS = settings(max_examples=60, deadline=None, database=None)


def _l1(system: control.StateSpace, n: int) -> float:
    """Σ|h[k]| of the pulse response over ``n`` samples."""
    pulse = np.zeros(n)
    pulse[0] = 1.0
    return float(np.sum(np.abs(control.forced_response(system, U=pulse).outputs)))


def _plant(ts_s: float) -> control.StateSpace:
    """The motor discretized with python-control, in the paper's continuous realization."""
    f, g, h = PAPER.realization()
    return control.c2d(control.ss(f, g, h, 0), ts_s, "zoh")


def _loops(
    plant: control.StateSpace, controller: control.StateSpace
) -> tuple[control.StateSpace, control.StateSpace, control.StateSpace]:
    """Closed loop of ``plant`` and a controller with inputs (r, y): from r, from a
    disturbance added to u, and from noise added to the measured y; output y in each case."""
    ap, bp, cp = plant.A, plant.B, plant.C
    ac, bc, cc, dc = controller.A, controller.B, controller.C, controller.D
    b_r, b_y, d_r, d_y = bc[:, :1], bc[:, 1:], dc[0, 0], dc[0, 1]
    a = np.block([[ap + bp * d_y @ cp, bp @ cc], [b_y @ cp, ac]])
    c = np.hstack([cp, np.zeros((1, ac.shape[0]))])
    inputs = {
        "r": np.vstack([bp * d_r, b_r]),
        "u": np.vstack([bp, np.zeros_like(b_r)]),
        "y": np.vstack([bp * d_y, b_y]),
    }
    dt = plant.dt
    closed_r, closed_u, closed_y = (control.ss(a, b, c, 0, dt) for b in inputs.values())
    return closed_r, closed_u, closed_y


def _check(
    compiled: LtiController, ts_ms: int, amplitude: float, controller: control.StateSpace
) -> None:
    """Runtime + model plant against python-control's loop, within the quantization bound."""
    spec = RunSpec(ts_ms, DURATION_S, Step(amplitude), compiled, UNLIMITED)
    result = simulate(spec, LinearPlant(PAPER, power_max=None))
    assert result.outcome == "completed"
    t, r, y, _ = result.columns
    closed_r, s_u, s_y = _loops(_plant(ts_ms / 1000.0), controller)
    ideal = control.forced_response(closed_r, U=r).outputs
    n = len(t)
    scale = float(np.max(np.abs(ideal)))
    bound = 1.0 + 0.5 * _l1(s_u, n) + _l1(s_y, n) + 1e-9 * scale
    # Loops that amplify the 1° and 0.5-unit steps this much are not a meaningful check.
    assume(bound < 1e-3 * scale)
    assert float(np.max(np.abs(y - ideal))) <= bound


@SETTINGS
@given(
    kp=st.floats(0.05, 4.0),
    ki=st.floats(0.0, 4.0),
    kd=st.floats(0.0, 0.03),
    filter_rad_s=st.one_of(st.none(), st.floats(20.0, 150.0)),
    ts_ms=st.sampled_from([5, 10, 20]),
    amplitude=st.floats(2e5, 2e6) | st.floats(-2e6, -2e5),
)
def test_compiled_pid_runs_like_the_linear_loop(
    kp: float,
    ki: float,
    kd: float,
    filter_rad_s: float | None,
    ts_ms: int,
    amplitude: float,
) -> None:
    """Any stable PID: runtime + model plant = feedback(c2d(C, tustin)·c2d(G, zoh))."""
    gains = PidGains(kp, ki, kd, filter_rad_s)
    assume(stability(PAPER, gains, ts_ms).measure < -0.005)
    ts_s = ts_ms / 1000.0
    n = filter_rad_s or 1.0 / ts_s
    c_s = control.tf([kp, ki], [1.0, 0.0]) + control.tf([kd * n, 0.0], [1.0, n])
    c_z = control.ss(control.c2d(c_s, ts_s, "tustin"))
    # acting on e = r − y: inputs (r, y) with the second column negated
    controller = control.ss(
        c_z.A, np.hstack([c_z.B, -c_z.B]), c_z.C, np.hstack([c_z.D, -c_z.D]), ts_s
    )
    _check(compile_pid(gains, ts_ms), ts_ms, amplitude, controller)


def _textbook_controller(
    phi: np.ndarray,
    gam: np.ndarray,
    h: np.ndarray,
    k: np.ndarray,
    kp: float,
    gain: np.ndarray,
    form: EstimatorForm,
    ts_s: float,
) -> control.StateSpace:
    """Inputs (r, y) → u of u = −K·x̂ + kp·(r − y), the estimator written out by hand."""
    if form == "prediction":
        # x̂⁺ = Φx̂ + Γu + Lp(y − Hx̂), u = −Kx̂ + kp·r − kp·y
        a = phi - gam @ k - gain @ h
        b_r, b_y = gam * kp, gain - gam * kp
        c, d_r, d_y = -k, kp, -kp
    else:
        # x̂ = x̄ + Lc(y − Hx̄), u = −Kx̂ + kp(r − y), x̄⁺ = Φx̂ + Γu
        m = np.eye(3) - gain @ h
        a = phi @ m - gam @ k @ m
        klc = float((k @ gain)[0, 0])
        b_r, b_y = gam * kp, phi @ gain - gam * (klc + kp)
        c, d_r, d_y = -k @ m, kp, -kp - klc
    return control.ss(a, np.hstack([b_r, b_y]), c, [[d_r, d_y]], ts_s)


@SETTINGS
@given(
    zeta_bar=st.floats(0.3, 1.0),
    wn_bar=st.floats(15.0, 60.0),
    p=st.floats(15.0, 120.0),
    gamma=st.floats(0.7, 6.0),
    form=st.sampled_from(["prediction", "current"]),
    ts_ms=st.sampled_from([5, 10, 20]),
    amplitude=st.floats(2e5, 2e6),
)
def test_compiled_state_feedback_runs_like_the_linear_loop(
    zeta_bar: float,
    wn_bar: float,
    p: float,
    gamma: float,
    form: EstimatorForm,
    ts_ms: int,
    amplitude: float,
) -> None:
    """Any pole placement with either estimator: runtime + model plant = the textbook loop."""
    design = design_discrete(PAPER, PoleSpec(zeta_bar, wn_bar, p), ts_ms)
    estimator = design_estimator(design, gamma=gamma, form=form)
    plant, ts_s = design.plant, ts_ms / 1000.0
    controller = _textbook_controller(
        plant.Phi, plant.Gamma, plant.H, design.K, design.kp, estimator.L, form, ts_s
    )
    _check(compile_design(design, estimator), ts_ms, amplitude, controller)
