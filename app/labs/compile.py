"""Every lab design as the universal controller of architecture §2 (``LtiController``).

Every Ts the station computes, with v = [r, y]::

    u_cmd = C·x + D·v,   u = clamp(round(u_cmd), ±u_max),   x ← A·x + B·v + E·u

- Open loop (Lab 1): no state, D = [1, 0].
- Discrete PID (Lab 2) on e = r − y, states only for the parts in use: the Tustin integrator
  x_i⁺ = x_i + e (output ki·Ts·x_i + ki·Ts/2·e) and the filtered derivative x_d⁺ = p·x_d + e
  (output kd·c·(p − 1)·x_d + kd·c·e), p and c as in :mod:`app.labs.pid`. E = 0: like the
  paper's Simulink PID, the integrator has no anti-windup.
- State feedback + prediction estimator (Lab 3): A = Φ − Lp·H, B = [0, Lp], C = −K,
  D = [kp, −kp], E = Γ.
- State feedback + current estimator: the state is x̄ (the prediction), A = Φ − Lp·H,
  B = [0, Lp] (Lp = Φ·Lc), E = Γ, C = −K·(I − Lc·H), D = [kp, −kp − K·Lc].
- Output feedback only (K = 0): no state, D = [kp, −kp].

E = Γ feeds the estimator the saturated, rounded u that the motor actually received.
"""

from __future__ import annotations

import control
import numpy as np

from app.labs import validate
from app.labs.analysis import Margins, margins
from app.labs.errors import LabInputError
from app.labs.estimator import Estimator
from app.labs.pid import PidGains, derivative_filter
from app.labs.plant import DiscretePlant
from app.labs.statespace import DiscreteDesign
from hardware.control.spec import LtiController


def _controller(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, e: np.ndarray
) -> LtiController:
    n = a.shape[0]
    as_float = [np.asarray(m, dtype=np.float64) for m in (a, b, c, d, e)]
    shapes = [(n, n), (n, 2), (1, n), (1, 2), (n, 1)]
    a_, b_, c_, d_, e_ = (m.reshape(s) for m, s in zip(as_float, shapes, strict=True))
    return LtiController(a_, b_, c_, d_, e_, np.zeros(n))


def compile_open_loop() -> LtiController:
    """Lab 1: u = r."""
    return LtiController.open_loop()


def compile_output_feedback(kp: float) -> LtiController:
    """u = kp·(r − y): P control, or Lab 3's output feedback only (K = 0)."""
    gain = validate.finite("kp", kp)
    return _controller(
        np.zeros((0, 0)),
        np.zeros((0, 2)),
        np.zeros((1, 0)),
        np.array([[gain, -gain]]),
        np.zeros((0, 1)),
    )


def compile_pid(gains: PidGains, ts_ms: int) -> LtiController:
    """The Tustin PID of :mod:`app.labs.pid` at ``ts_ms`` (0, 1 or 2 states)."""
    ts_s = validate.ts_ms(ts_ms) / 1000.0
    poles, outputs, direct = [], [], gains.kp
    if gains.ki != 0.0:
        poles.append(1.0)
        outputs.append(gains.ki * ts_s)
        direct += gains.ki * ts_s / 2.0
    if gains.kd != 0.0:
        n = derivative_filter(gains, ts_ms)
        pole = (2.0 - n * ts_s) / (2.0 + n * ts_s)
        gain = gains.kd * 2.0 * n / (2.0 + n * ts_s)
        poles.append(pole)
        outputs.append(gain * (pole - 1.0))
        direct += gain
    order = len(poles)
    b = np.tile([1.0, -1.0], (order, 1))
    return _controller(
        np.diag(poles).reshape(order, order),
        b,
        np.array([outputs]),
        np.array([[direct, -direct]]),
        np.zeros((order, 1)),
    )


def compile_state_feedback(design: DiscreteDesign, estimator: Estimator) -> LtiController:
    """State feedback u = −K·x̂ + kp·(r − y) with ``estimator`` (prediction or current form)."""
    p = design.plant
    if estimator.z_poles.shape != (p.a.shape[0],):
        raise LabInputError("estimator", "does not belong to this design")
    lp, lc, k, kp = estimator.Lp, estimator.Lc, design.K, design.kp
    a = p.Phi - lp @ p.H
    b = np.hstack([np.zeros((3, 1)), lp])
    if estimator.form == "prediction":
        return _controller(a, b, -k, np.array([[kp, -kp]]), p.Gamma)
    c = -k @ (np.eye(3) - lc @ p.H)
    d = np.array([[kp, -kp - float((k @ lc)[0, 0])]])
    return _controller(a, b, c, d, p.Gamma)


def compile_design(design: DiscreteDesign, estimator: Estimator | None) -> LtiController:
    """A Lab 3 design: output feedback when K = 0, otherwise state feedback (estimator needed)."""
    if not np.any(design.K):
        return compile_output_feedback(design.kp)
    if estimator is None:
        raise LabInputError("estimator", "state feedback needs an estimator (only y is measured)")
    return compile_state_feedback(design, estimator)


def feedback_path(controller: LtiController, ts_s: float) -> control.StateSpace:
    """The controller from y to u (r = 0), linear (no rounding or saturation), E folded in."""
    a, b, c, d, e = controller.A, controller.B, controller.C, controller.D, controller.E
    if controller.order == 0:
        return control.ss([], [], [], d[:, 1:], ts_s)
    return control.ss(a + e @ c, b[:, 1:] + e * d[0, 1], c, d[:, 1:], ts_s)


def measurement_loop(controller: LtiController, plant: DiscretePlant) -> control.StateSpace:
    """The loop broken at the measurement y: L(z) = −C_y(z)·G(z), negative feedback."""
    return -feedback_path(controller, plant.ts_s) * plant.state_space()


def loop_margins(controller: LtiController, plant: DiscretePlant) -> Margins:
    """Gain and phase margins of :func:`measurement_loop` (γ = 0.84 at 10 ms: GM 2.30;
    γ = 10: 2.97; K = 0: 1.075)."""
    return margins(measurement_loop(controller, plant))
