"""A simple simulated NXT motor: the paper's linear model with saturation, dead zone, encoder.

Model (paper eq. 1, nxt-hardware.md §7), input ``v`` in power units, angle θ in degrees::

    Θ(s)/V(s) = k/s · ωn² / (s² + 2ζωn s + ωn²)     k = 8.34 °/(s·power unit), ζ = 1, ωn = 40 rad/s

The integer power command is saturated to −100..100, then passes a dead zone ``d``:
``v = sign(u)·max(|u| − d, 0)``. The linear core is discretized exactly (zero-order hold) at the
firmware tick of 1 ms, once; each tick is then a few float multiplications. The encoder reports
whole degrees, the floor of the true angle. Everything is deterministic.

Stick-slip friction, backlash, battery sag and the like are left to a richer plant.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg

POWER_MAX = 100
TICK_S = 0.001


@dataclass(frozen=True)
class MotorParams:
    """Plant parameters: gain ``k_deg_s`` [°/(s·power unit)], damping ``zeta`` [-],
    natural frequency ``wn_rad_s`` [rad/s], dead zone ``dead_zone`` [power units]."""

    k_deg_s: float = 8.34
    zeta: float = 1.0
    wn_rad_s: float = 40.0
    dead_zone: float = 1.0


def spread_params(seed: int, base: MotorParams | None = None) -> MotorParams:
    """Per-station parameters: k ±10 %, ωn ±15 % around ``base``, reproducible from ``seed``."""
    base = base or MotorParams()
    rng = random.Random(seed)  # noqa: S311 (a simulation, not cryptography)
    return replace(
        base,
        k_deg_s=base.k_deg_s * rng.uniform(0.9, 1.1),
        wn_rad_s=base.wn_rad_s * rng.uniform(0.85, 1.15),
    )


def _zoh(params: MotorParams, dt_s: float) -> tuple[list[list[float]], list[float]]:
    """Exact zero-order-hold (Φ, Γ) of the state [θ deg, ω deg/s, ω' deg/s²] over ``dt_s``."""
    wn, zeta = params.wn_rad_s, params.zeta
    a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -(wn**2), -2.0 * zeta * wn]])
    b = np.array([0.0, 0.0, params.k_deg_s * wn**2])
    augmented = np.zeros((4, 4))
    augmented[:3, :3] = a
    augmented[:3, 3] = b
    block = scipy.linalg.expm(augmented * dt_s)
    return block[:3, :3].tolist(), block[:3, 3].tolist()


class SimMotor:
    """The simulated motor, advanced one 1 ms tick at a time by :meth:`step_ms`."""

    def __init__(self, params: MotorParams | None = None) -> None:
        """Build the plant with ``params`` (the paper's values by default), at rest at 0°."""
        self.params = params or MotorParams()
        self._phi, self._gamma = _zoh(self.params, TICK_S)
        self._x = [0.0, 0.0, 0.0]
        self._power = 0

    def reset(self) -> None:
        """Back to rest at 0° with power 0 (what starting a program on the brick does)."""
        self._x = [0.0, 0.0, 0.0]
        self._power = 0

    def stop(self) -> None:
        """Set the applied power to 0 without advancing time."""
        self._power = 0

    @property
    def power(self) -> int:
        """The power [−100..100] applied during the last tick (0 after ``reset``/``stop``)."""
        return self._power

    @property
    def true_angle_deg(self) -> float:
        """The true shaft angle [deg]."""
        return self._x[0]

    @property
    def speed_deg_s(self) -> float:
        """The true shaft speed [deg/s]."""
        return self._x[1]

    @property
    def angle_deg(self) -> int:
        """The encoder reading [deg]: whole degrees, floor of the true angle."""
        return math.floor(self._x[0])

    def effective_input(self, u_power: int) -> float:
        """The input reaching the linear core for power ``u_power``: saturated, then dead zone."""
        u = max(-POWER_MAX, min(POWER_MAX, u_power))
        magnitude = max(abs(u) - self.params.dead_zone, 0.0)
        return math.copysign(magnitude, u) if magnitude else 0.0

    def step_ms(self, u_power: int) -> None:
        """Advance 1 ms with the integer power ``u_power`` held (saturated to −100..100)."""
        self._power = max(-POWER_MAX, min(POWER_MAX, u_power))
        v = self.effective_input(self._power)
        x0, x1, x2 = self._x
        self._x = [
            row[0] * x0 + row[1] * x1 + row[2] * x2 + g * v
            for row, g in zip(self._phi, self._gamma, strict=True)
        ]
