"""An exact zero-order-hold plant for ``hardware.sim.loop.simulate``: the model, nothing else.

The state is θ [deg], ω [°/s] and α [°/s²] of paper eq. 1 with the model's input dead zone::

    θ' = ω        ω' = α        α' = k·ωn²·v − ωn²·ω − 2ζωn·α,    v = sign(u)·max(|u| − d, 0)

Every interval of ``n`` ms at a held power is one exact step e^(A·n·1 ms) (cached per ``n``),
so the plant is exact at any sample period and costs a few float operations per step. The
encoder reading is ``floor(θ)``, as on the NXT. No friction, backlash or battery: use
:class:`hardware.sim.plant.NxtPlant` for those.

:meth:`LinearPlant.sampling` is the fused responder that ``hardware.sim.loop.simulate`` takes: the
same step and the same float operations as :meth:`LinearPlant.advance`, in the same order, with
the state in local variables (tests/app/labs/test_linear_fastpath.py compares them byte for byte).
"""

from __future__ import annotations

import math
from collections.abc import Generator, Iterator
from contextlib import contextmanager
from functools import partial

import numpy as np
import scipy.linalg

from app.labs.plant import PlantModel
from hardware.control.runtime_kernels import Respond

Step = tuple[float, ...]  # the 3×4 block [e^(A·t) | ∫e^(A·τ)dτ·B], row-major
Terms = tuple[int, float, float, float]  # applied power u and g0·v, g1·v, g2·v of a step
MAX_CACHED_POWERS = 1024  # per sampling context; a run sees at most 2·u_max + 1 powers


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
        u = self._power = self._applied(u_power)
        if n_ms != self._last_n:
            if n_ms <= 0:
                if n_ms < 0:
                    raise ValueError("n_ms must be >= 0")
                return
            self._last_n, self._last_step = n_ms, self._cached_step(n_ms)
        p0, p1, p2, g0, q0, q1, q2, g1, s0, s1, s2, g2 = self._last_step
        v = self._drive(u)
        th, w, acc = self._th, self._w, self._acc
        self._th = p0 * th + p1 * w + p2 * acc + g0 * v
        self._w = q0 * th + q1 * w + q2 * acc + g1 * v
        self._acc = s0 * th + s1 * w + s2 * acc + g2 * v

    @contextmanager
    def sampling(self, ts_ms: int) -> Iterator[Respond]:
        """``respond(u)``: ``advance(u, ts_ms)``, then the reading ``float(angle_deg)`` [deg].

        Bit for bit the same, with the state in local variables, written back when the context
        exits (also after an exception); do not use the plant otherwise meanwhile. A subclass
        that overrides ``advance`` or ``angle_deg``, and ``ts_ms ≤ 0``, take the plain path
        (so a negative ``ts_ms`` raises ``ValueError`` at the first call, as ``advance`` does).
        """
        cls = type(self)
        own = cls.advance is LinearPlant.advance and cls.angle_deg is LinearPlant.angle_deg
        if ts_ms <= 0 or not own:
            yield partial(self._advance_and_read, ts_ms)
            return
        loop = self._sampled(ts_ms)
        next(loop)
        try:
            yield loop.send
        finally:
            loop.close()

    def _advance_and_read(self, ts_ms: int, u_power: int) -> float:
        self.advance(u_power, ts_ms)
        return float(self.angle_deg)

    def _sampled(self, ts_ms: int) -> Generator[float, int, None]:
        """``advance(u, ts_ms)`` in locals: receives ``u``, yields the reading.

        The input terms ``g·v`` of each power are the products ``advance`` forms, computed once;
        ``floor(th) + 0.0`` is the double ``float(floor(th))`` (an int plus 0.0 converts the int
        the same way and adds nothing: the conversion never gives −0.0).
        """
        step = self._cached_step(ts_ms)
        p0, p1, p2, g0, q0, q1, q2, g1, s0, s1, s2, g2 = step
        th, w, acc, u = self._th, self._w, self._acc, self._power
        cache: dict[int, Terms] = {}
        floor = math.floor
        try:
            u_power = yield 0.0  # taken by the priming next()
            while True:
                try:
                    u, gv0, gv1, gv2 = cache[u_power]
                except KeyError:
                    u = self._applied(u_power)  # as advance: the power is set before v
                    v = self._drive(u)
                    gv0, gv1, gv2 = g0 * v, g1 * v, g2 * v
                    if type(u_power) is int and len(cache) < MAX_CACHED_POWERS:
                        cache[u_power] = (u, gv0, gv1, gv2)
                th, w, acc = (
                    p0 * th + p1 * w + p2 * acc + gv0,
                    q0 * th + q1 * w + q2 * acc + gv1,
                    s0 * th + s1 * w + s2 * acc + gv2,
                )
                u_power = yield floor(th) + 0.0
        finally:
            self._th, self._w, self._acc, self._power = th, w, acc, u
            self._last_n, self._last_step = ts_ms, step

    def _applied(self, u_power: int) -> int:
        """The integer power ``advance`` applies: ``u_power`` saturated to ±``power_max``."""
        u = int(u_power)
        limit = self._power_max
        if limit is not None and not -limit <= u <= limit:
            u = limit if u > 0 else -limit
        return u

    def _drive(self, u: int) -> float:
        """The drive ``v`` [power units] the model sees: ``u`` through the dead zone."""
        if self._deadzone == 0.0:
            return float(u)
        return math.copysign(max(abs(u) - self._deadzone, 0.0), u)

    def _cached_step(self, n_ms: int) -> Step:
        step = self._steps.get(n_ms)
        if step is None:
            step = self._steps[n_ms] = self._exact_step(n_ms)
        return step

    def _exact_step(self, n_ms: int) -> Step:
        m = self.model
        wn = m.wn_rad_s
        block = np.zeros((4, 4))
        block[0, 1] = block[1, 2] = 1.0
        block[2, 1], block[2, 2], block[2, 3] = -(wn**2), -2.0 * m.zeta * wn, m.k * wn**2
        exact = scipy.linalg.expm(block * (n_ms / 1000.0))
        return tuple(float(v) for v in exact[:3, :].ravel())
