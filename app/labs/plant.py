"""The motor model of paper eq. 1, its realizations and its zero-order-hold discretization.

G(s) = k·ωn² / (s·(s² + 2ζωn s + ωn²)), input u in NXT power units, output θ in degrees.

Conventions (control-reference.md, Lab 3): the continuous state is the paper's control-canonical
one (F, G, H below), built explicitly rather than with ``tf2ss`` (which returns another
realization when slycot is installed). The discrete plant is G(z) = (b1 z² + b2 z + b3) /
(z³ + a1 z² + a2 z + a3) with a monic denominator and all three numerator coefficients (python-
control's ``c2d`` drops the leading zero that MATLAB's ``tfdata`` keeps), and its state is the
discrete controllable-canonical state of G(z): first row of Φ = −a, Γ = e1, H = b, J = 0. This is
*not* the state of ``c2d(ss(F, G, H))``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control
import numpy as np
import scipy.linalg

from app.labs import validate
from app.labs.validate import ComplexArray, FloatArray


@dataclass(frozen=True)
class PlantModel:
    """Paper eq. 1 plus an optional input dead zone.

    ``k`` [°/(s·power unit)] > 0, ``zeta`` [-] ≥ 0, ``wn_rad_s`` [rad/s] > 0, ``deadzone``
    [power units] ≥ 0: the motor sees ``sign(u)·max(|u| − deadzone, 0)``. The dead zone is used
    by simulations and fits only; designs use the linear model. Raises ``LabInputError``.
    """

    k: float
    zeta: float
    wn_rad_s: float
    deadzone: float = 0.0

    def __post_init__(self) -> None:
        """Validate and normalize every parameter to a float."""
        object.__setattr__(self, "k", validate.positive("k", self.k))
        object.__setattr__(self, "zeta", validate.non_negative("zeta", self.zeta))
        object.__setattr__(self, "wn_rad_s", validate.positive("wn_rad_s", self.wn_rad_s))
        object.__setattr__(self, "deadzone", validate.non_negative("deadzone", self.deadzone))

    @classmethod
    def paper(cls) -> PlantModel:
        """The paper's motor: k = 8.34, ζ = 1, ωn = 40 rad/s, no dead zone."""
        return cls(8.34, 1.0, 40.0)

    @property
    def numerator(self) -> FloatArray:
        """Numerator of G(s), highest power first: [k·ωn²]."""
        return np.array([self.k * self.wn_rad_s**2])

    @property
    def denominator(self) -> FloatArray:
        """Denominator of G(s), highest power first: [1, 2ζωn, ωn², 0]."""
        wn = self.wn_rad_s
        return np.array([1.0, 2.0 * self.zeta * wn, wn**2, 0.0])

    def transfer_function(self) -> control.TransferFunction:
        """G(s) as a python-control transfer function."""
        return control.tf(self.numerator, self.denominator)

    def realization(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The paper's control-canonical (F, G, H): F 3×3, G 3×1, H 1×3 with y = H·x."""
        wn = self.wn_rad_s
        f = np.array([[-2.0 * self.zeta * wn, -(wn**2), 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        g = np.array([[1.0], [0.0], [0.0]])
        h = np.array([[0.0, 0.0, self.k * wn**2]])
        return f, g, h

    def s_poles(self) -> ComplexArray:
        """The three poles of G(s) [rad/s]: 0 and the roots of s² + 2ζωn s + ωn²."""
        return np.concatenate([[0.0 + 0.0j], np.roots(self.denominator[:3]).astype(complex)])

    def zoh(self, ts_ms: int) -> DiscretePlant:
        """G(z) for the zero-order hold at ``ts_ms`` [ms]; raises ``LabInputError``.

        The poles are mapped exactly (z = e^(s·Ts)); the numerator comes from the first three
        Markov parameters of the exactly discretized realization (F, G, H).
        """
        period_ms = validate.ts_ms(ts_ms)
        ts_s = period_ms / 1000.0
        a = np.real(np.poly(np.exp(self.s_poles() * ts_s)))[1:]
        f, g, h = self.realization()
        block = np.zeros((4, 4))
        block[:3, :3], block[:3, 3:] = f * ts_s, g * ts_s
        step = scipy.linalg.expm(block)
        phi_c, gamma_c = step[:3, :3], step[:3, 3:]
        markov = [float((h @ np.linalg.matrix_power(phi_c, i) @ gamma_c)[0, 0]) for i in range(3)]
        b = np.array(
            [
                markov[0],
                markov[1] + a[0] * markov[0],
                markov[2] + a[0] * markov[1] + a[1] * markov[0],
            ]
        )
        return DiscretePlant(period_ms, a, b)


@dataclass(frozen=True)
class DiscretePlant:
    """G(z) = (b1 z² + b2 z + b3) / (z³ + a1 z² + a2 z + a3) at the sample period ``ts_ms``.

    ``a`` and ``b`` have three entries each; see the module docstring for the conventions.
    """

    ts_ms: int
    a: FloatArray
    b: FloatArray
    Phi: FloatArray = field(init=False, repr=False)
    """Controllable-canonical state matrix (3×3): first row −a, ones on the subdiagonal."""
    Gamma: FloatArray = field(init=False, repr=False)
    """Input matrix e1 (3×1)."""
    H: FloatArray = field(init=False, repr=False)
    """Output matrix b (1×3); J = 0."""

    def __post_init__(self) -> None:
        """Build Φ, Γ and H from ``a`` and ``b``."""
        phi = np.zeros((3, 3))
        phi[0, :] = -self.a
        phi[1, 0] = phi[2, 1] = 1.0
        object.__setattr__(self, "Phi", phi)
        object.__setattr__(self, "Gamma", np.array([[1.0], [0.0], [0.0]]))
        object.__setattr__(self, "H", self.b.reshape(1, 3).copy())

    @property
    def ts_s(self) -> float:
        """Sample period [s]."""
        return self.ts_ms / 1000.0

    @property
    def numerator(self) -> FloatArray:
        """Numerator in z, highest power first, leading zero kept: [0, b1, b2, b3]."""
        return np.concatenate([[0.0], self.b])

    @property
    def denominator(self) -> FloatArray:
        """Monic denominator in z, highest power first: [1, a1, a2, a3]."""
        return np.concatenate([[1.0], self.a])

    def transfer_function(self) -> control.TransferFunction:
        """G(z) as a python-control transfer function with ``dt = Ts``."""
        return control.tf(self.b, self.denominator, self.ts_s)

    def state_space(self) -> control.StateSpace:
        """G(z) in the controllable-canonical form (Φ, Γ, H, 0)."""
        return control.ss(self.Phi, self.Gamma, self.H, np.zeros((1, 1)), self.ts_s)
