"""An exact zero-order-hold plant for ``hardware.sim.loop.simulate``: the model, nothing else.

The state is θ [deg], ω [°/s] and α [°/s²] of paper eq. 1 with the model's input dead zone::

    θ' = ω        ω' = α        α' = k·ωn²·v − ωn²·ω − 2ζωn·α,    v = sign(u)·max(|u| − d, 0)

Every interval of ``n`` ms at a held power is one exact step e^(A·n·1 ms) (cached per ``n``),
so the plant is exact at any sample period and costs a few float operations per step. The
encoder reading is ``floor(θ)``, as on the NXT. No friction, backlash or battery: use
:class:`hardware.sim.plant.NxtPlant` for those.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from app.labs.plant import PlantModel

Step = tuple[float, ...]  # the 3×4 block [e^(A·t) | ∫e^(A·τ)dτ·B], row-major


class LinearPlant:
    """The model ``model`` as a :class:`hardware.sim.loop.Plant`, at rest at 0°.

    ``power_max`` saturates the applied power like the NXT firmware (100); ``None`` disables the
    saturation (for comparisons with a linear loop).
    """

    def __init__(self, model: PlantModel, power_max: int | None = 100) -> None:
        """Prepare the plant for ``model``; nothing is precomputed until ``advance``."""
        self.model = model
        self._power_max = power_max
        self._steps: dict[int, Step] = {}
        self._last_n: int = -1  # no step cached yet
        self._last_step: Step = (0.0,) * 12
        self._deadzone = model.deadzone
        self._th = self._w = self._acc = 0.0
        self._power = 0

    @property
    def angle_deg(self) -> int:
        """The encoder reading [deg]: whole degrees, the floor of θ."""
        return math.floor(self._th)

    @property
    def true_angle_deg(self) -> float:
        """θ [deg] before quantization."""
        return self._th

    @property
    def power(self) -> int:
        """The power applied during the last interval (0 after ``reset``/``stop``)."""
        return self._power

    def reset(self) -> None:
        """Back to rest at 0°, power 0."""
        self._th = self._w = self._acc = 0.0
        self._power = 0

    def stop(self) -> None:
        """Power 0 without advancing time."""
        self._power = 0

    def advance(self, u_power: int, n_ms: int) -> None:
        """Integrate ``n_ms`` ms [≥ 0] exactly with ``u_power`` held; ValueError if negative."""
        u = int(u_power)
        limit = self._power_max
        if limit is not None and not -limit <= u <= limit:
            u = limit if u > 0 else -limit
        self._power = u
        if n_ms != self._last_n:
            if n_ms <= 0:
                if n_ms < 0:
                    raise ValueError("n_ms must be >= 0")
                return
            step = self._steps.get(n_ms)
            if step is None:
                step = self._steps[n_ms] = self._exact_step(n_ms)
            self._last_n, self._last_step = n_ms, step
        p0, p1, p2, g0, q0, q1, q2, g1, s0, s1, s2, g2 = self._last_step
        v = float(u) if self._deadzone == 0.0 else self._drive(u)
        th, w, acc = self._th, self._w, self._acc
        self._th = p0 * th + p1 * w + p2 * acc + g0 * v
        self._w = q0 * th + q1 * w + q2 * acc + g1 * v
        self._acc = s0 * th + s1 * w + s2 * acc + g2 * v

    def _drive(self, u: int) -> float:
        return math.copysign(max(abs(u) - self._deadzone, 0.0), u)

    def _exact_step(self, n_ms: int) -> Step:
        m = self.model
        wn = m.wn_rad_s
        block = np.zeros((4, 4))
        block[0, 1] = block[1, 2] = 1.0
        block[2, 1], block[2, 2], block[2, 3] = -(wn**2), -2.0 * m.zeta * wn, m.k * wn**2
        exact = scipy.linalg.expm(block * (n_ms / 1000.0))
        return tuple(float(v) for v in exact[:3, :].ravel())
