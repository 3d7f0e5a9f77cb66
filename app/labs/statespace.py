"""Lab 3: state feedback with a feed-forward gain, continuous (paper eq. 4) and discrete (eq. 6).

Control law (both): u = −K·x + kp·(r − y), e = r − y. Desired poles (paper eq. 3): s = −p and
s = −ζ̄ω̄n ± jω̄n√(1 − ζ̄²), i.e. (s + p)(s² + 2ζ̄ω̄n s + ω̄n²) = s³ + α1 s² + α2 s + α3.

Continuous (eq. 4), state of the paper's control-canonical (F, G, H): k1 = α1 − 2ζωn,
k2 = α2 − ωn², k3 = 0, kp = α3/(k·ωn²). For (0.5, 40, 60): K = [20, 2400, 0], kp = 7.194245.

Discrete (eq. 6) holds only under these conventions: (1) the control law above; (2) G(z) with a
monic denominator and a three-term numerator; (3) the state is the controllable-canonical state
of G(z) (Φ first row −a, Γ = e1, H = b), not that of c2d(ss(F, G, H)); (4) the zero-order hold
(J = 0; Tustin gives J ≠ 0 and eq. 6 does not apply). The desired poles map with z = e^(s·Ts)
to z³ + β1 z² + β2 z + β3. Equivalent and shorter: Ktot = acker(Φ, Γ, poles) = K + kp·H,
kp = (1 + Σβ)/Σb, which is what makes the closed-loop DC gain exactly 1.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import control
import numpy as np

from app.labs import validate
from app.labs.errors import LabInputError
from app.labs.plant import DiscretePlant, PlantModel
from app.labs.step_figures import continuous_step_figures
from app.labs.validate import ComplexArray, FloatArray, polymul

SINGULAR_RCOND = 1e-12
MIN_DECAY_RAD_S = 0.01
"""The slowest decay a desired pole may have [rad/s]: a time constant of 100 s, within the
longest run (120 s). A slower pole never settles in any run, and its numbers are meaningless:
ω̄n² and p·ω̄n² underflow, kp goes to 0 and the step response has no end."""


def _check_decay(field: str, rate_rad_s: float, what: str) -> None:
    if rate_rad_s < MIN_DECAY_RAD_S:
        raise LabInputError(
            field,
            f"{what} = {rate_rad_s:.3g} rad/s is too slow: a pole must decay at least at "
            f"{MIN_DECAY_RAD_S} rad/s (a time constant of 100 s, within the longest run)",
        )


@dataclass(frozen=True)
class PoleSpec:
    """Paper eq. 3: dominant pair (ζ̄ [-] in (0, 1], ω̄n [rad/s]) and a real pole at −p [rad/s];
    both must decay at least at ``MIN_DECAY_RAD_S`` (p ≥ it, ζ̄·ω̄n ≥ it)."""

    zeta_bar: float
    wn_bar_rad_s: float
    p_rad_s: float

    def __post_init__(self) -> None:
        """Validate; raises ``LabInputError`` naming the field."""
        zeta = validate.positive("zeta_bar", self.zeta_bar)
        if zeta > 1.0:
            raise LabInputError("zeta_bar", "must be at most 1 (a complex or double pole pair)")
        object.__setattr__(self, "zeta_bar", zeta)
        object.__setattr__(
            self, "wn_bar_rad_s", validate.positive("wn_bar_rad_s", self.wn_bar_rad_s)
        )
        object.__setattr__(self, "p_rad_s", validate.positive("p_rad_s", self.p_rad_s))
        _check_decay("wn_bar_rad_s", self.wn_bar_rad_s, "ω̄n")
        _check_decay("p_rad_s", self.p_rad_s, "p")
        _check_decay("zeta_bar", zeta * self.wn_bar_rad_s, "the pair's decay rate ζ̄·ω̄n")

    def polynomial(self) -> FloatArray:
        """[1, α1, α2, α3] of (s + p)(s² + 2ζ̄ω̄n s + ω̄n²)."""
        wn = self.wn_bar_rad_s
        return polymul([1.0, self.p_rad_s], [1.0, 2.0 * self.zeta_bar * wn, wn**2])

    def s_poles(self) -> ComplexArray:
        """The three desired poles [rad/s]: −p first, then the pair (positive imaginary first)."""
        z, wn = self.zeta_bar, self.wn_bar_rad_s
        im = wn * np.sqrt(1.0 - z**2)
        return np.array([-self.p_rad_s, -z * wn + 1j * im, -z * wn - 1j * im])


@dataclass(frozen=True)
class ContinuousDesign:
    """Eq. 4: α, K (1×3), kp, the closed-loop poles and the step overshoot [%]."""

    alpha: FloatArray
    K: FloatArray
    kp: float
    poles: ComplexArray
    overshoot_pct: float


@dataclass(frozen=True)
class DiscreteDesign:
    """Eq. 6 at ``plant.ts_ms``: β, K (1×3), kp, Ktot = K + kp·H, z- and s-poles."""

    plant: DiscretePlant
    poles: PoleSpec
    beta: FloatArray
    K: FloatArray
    kp: float
    z_poles: ComplexArray

    @property
    def k_total(self) -> FloatArray:
        """K + kp·H: the gain on the state when u = −Ktot·x + kp·r."""
        return self.K + self.kp * self.plant.H

    def closed_loop(self) -> control.StateSpace:
        """r → y with the true state fed back: (Φ − Γ·Ktot, Γ·kp, H, 0)."""
        p = self.plant
        a = p.Phi - p.Gamma @ self.k_total
        return control.ss(a, p.Gamma * self.kp, p.H, np.zeros((1, 1)), p.ts_s)

    def output_feedback_only(self) -> DiscreteDesign:
        """The paper's third experiment: K = 0, the same kp (u = kp·e)."""
        return DiscreteDesign(
            self.plant, self.poles, self.beta, np.zeros((1, 3)), self.kp, self.z_poles
        )


def acker(a: FloatArray, b: FloatArray, poles: Sequence[complex] | ComplexArray) -> FloatArray:
    """Ackermann's formula: the 1×n gain K with eig(a − b·K) = ``poles``.

    Raises ``LabInputError`` (field ``poles``) when (a, b) is not controllable (a singular or
    numerically singular controllability matrix) or the pole count is not n.
    """
    n = a.shape[0]
    if len(poles) != n:
        raise LabInputError("poles", f"must be {n} poles, got {len(poles)}")
    ctrb = np.asarray(control.ctrb(a, b), dtype=np.float64)
    if np.linalg.cond(ctrb) > 1.0 / SINGULAR_RCOND:
        raise LabInputError(
            "poles",
            "cannot be placed: the system is not controllable (singular controllability matrix)",
        )
    return np.asarray(control.acker(a, b, poles), dtype=np.float64).reshape(1, n)


def design_continuous(model: PlantModel, poles: PoleSpec) -> ContinuousDesign:
    """Eq. 4 for ``model`` and the desired ``poles``."""
    alpha = poles.polynomial()
    wn = model.wn_rad_s
    k = np.array([[alpha[1] - 2.0 * model.zeta * wn, alpha[2] - wn**2, 0.0]])
    kp = float(alpha[3] / (model.k * wn**2))
    f, g, h = model.realization()
    overshoot = step_overshoot_pct(f - g @ (k + kp * h), g * kp, h)
    return ContinuousDesign(alpha[1:], k, kp, poles.s_poles(), overshoot)


def continuous_measurement_loop(
    model: PlantModel, k: FloatArray, kp: float, observer: FloatArray | None
) -> control.StateSpace:
    """Eq. 4's loop cut at the measurement y, as the discrete loop is (``measurement_loop`` of
    :mod:`app.labs.compile`): L(s) = −C_y(s)·G(s), C_y from y to u with r = 0.

    With an estimator of gain ``observer`` (3×1): x̂' = F·x̂ + G·u + L·(y − H·x̂),
    u = −K·x̂ − kp·y. Without one (None) the state is measured and its feedback stays closed:
    L(s) = kp·H·(sI − F + G·K)⁻¹·G.
    """
    f, g, h = model.realization()
    plant = control.ss(f, g, h, np.zeros((1, 1)))
    if observer is None:
        return kp * control.ss(f - g @ k, g, h, np.zeros((1, 1)))
    controller = control.ss(f - g @ k - observer @ h, observer - g * kp, -k, [[-kp]])
    return -controller * plant


def step_overshoot_pct(a: FloatArray, b: FloatArray, c: FloatArray) -> float:
    """Step overshoot [%] of the stable continuous (a, b, c) relative to its final value, exact
    (:func:`app.labs.step_figures.continuous_step_figures`); NaN if it is not stable."""
    figures = continuous_step_figures(a, b, c)
    return math.nan if figures is None else figures.overshoot_pct


def design_discrete(model: PlantModel, poles: PoleSpec, ts_ms: int) -> DiscreteDesign:
    """Eq. 6 at ``ts_ms`` [ms]: solve the 4×4 system of the paper for (K, kp).

    Raises ``LabInputError`` (field ``ts_ms``) when the system is singular (Σb = 0).
    """
    plant = model.zoh(ts_ms)
    z_poles = np.exp(poles.s_poles() * plant.ts_s)
    beta = np.real(np.poly(z_poles))[1:]
    a, b = plant.a, plant.b
    matrix = np.zeros((4, 4))
    matrix[:3, :3] = np.eye(3)
    matrix[:3, 3] = b
    matrix[3, :3] = 1.0
    rhs = np.concatenate([beta - a, [-np.sum(a) - 1.0]])
    if abs(np.linalg.det(matrix)) < SINGULAR_RCOND * max(1.0, float(np.max(np.abs(b)))):
        raise LabInputError("ts_ms", "eq. 6 is singular at this sample period (Σb = 0)")
    solution = np.linalg.solve(matrix, rhs)
    return DiscreteDesign(
        plant, poles, beta, solution[:3].reshape(1, 3), float(solution[3]), z_poles
    )
