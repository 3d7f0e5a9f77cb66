"""A faithful simulated NXT motor: the paper's linear core with friction, backlash and battery.

Linear core (paper eq. 1, nxt-hardware.md §7), drive ``v`` in power units, θ in degrees::

    Θ(s)/V(s) = k/s · ωn² / (s² + 2ζωn s + ωn²)    k = 8.34 °/(s·power unit), ωn = 40 rad/s, ζ = 1

At ζ = 1 this is two equal first-order lags, realised physically as a drive stage and a
mechanical stage with friction acting on the speed as a torque::

    a' = ωn·(v − a)        ω' = ωn·(k·(a − f) − ω)        θ' = ω

``a`` is the drive, ``f`` the friction (hardware/sim/friction.py), both in power units. The
matrix exponential is analytic (e^(−ωn t) and t·e^(−ωn t) terms): any interval at constant input
is integrated exactly in closed form, split only at friction transitions, found by root finding:
the speed reaching zero (the shaft then stops exactly, ω = 0, and sticks unless the drive exceeds
the breakaway level, so friction never creates energy), the drive crossing the breakaway level
while stuck (closed form), and a friction-sector boundary.

Choices: the command is an integer saturated to −100..100 and held for whole milliseconds (the
1 ms firmware tick); the drive is ``u·gain(Vb)`` (hardware/sim/battery.py, k = 8.34 at 7.5 V;
the terminal voltage sags with current and is re-evaluated every 10 ms of plant time). The
encoder sits on an intermediate gear, on the motor side of the final stages, so it does not see
the backlash; one count is one degree at the output by gear ratio. The output shaft follows the
motor-side angle through ±``backlash_deg`` of free play (a play operator). The encoder reports
whole degrees, the floor of the motor-side angle. Unplugged: no drive, and the encoder (wired in
the same cable) freezes. Stall: the shaft is blocked while the drive still builds up.
Everything is deterministic; per-station spread comes from a seed (:func:`spread_params`).
"""

from __future__ import annotations

import enum
import math
import random
from dataclasses import dataclass, field, replace

from hardware.sim.battery import BatteryParams, gain_factor, motor_current_a
from hardware.sim.friction import (
    TIME_TOL_S,
    FrictionMap,
    FrictionParams,
    crossing_time,
    speed_zero_time,
)

POWER_MAX = 100
TICK_S = 0.001
SAG_PERIOD_MS = 10


class Fault(enum.Enum):
    """Faults that can be injected into a plant."""

    NONE = "none"
    """Healthy motor."""
    UNPLUGGED = "unplugged"
    """Cable out: no torque, the encoder count freezes."""
    STALL = "stall"
    """Shaft blocked: no motion, the drive (and the battery current) still builds up."""


@dataclass(frozen=True)
class PlantParams:
    """Gain ``k_deg_s`` [°/(s·power unit)] of the linear core at the nominal 7.5 V, natural
    frequency ``wn_rad_s`` [rad/s] (ζ = 1), half play ``backlash_deg`` [deg], friction, battery,
    and a constant brake ``load`` [power units] acting like extra Coulomb friction.

    The default core gain, 9.64, is calibrated on the paper's own measurement: with the default
    friction the nominal motor gains 417° during the first 20-unit, 2.5-s pulse of Lab 1 (Fig. 3),
    so the student's area method gives the paper's k = 417/(2.5·20) = 8.34. The paper's k is
    the gain *identified at that power*, friction included; the core is steeper by the Coulomb
    level: 9.64·(20 − 2.5)/20 ≈ 8.4. :meth:`linear` is the paper's model itself (k = 8.34).
    """

    k_deg_s: float = 9.64
    wn_rad_s: float = 40.0
    backlash_deg: float = 2.0
    friction: FrictionParams = field(default_factory=FrictionParams)
    battery: BatteryParams = field(default_factory=BatteryParams)
    load: float = 0.0

    @classmethod
    def linear(cls, k_deg_s: float = 8.34, wn_rad_s: float = 40.0) -> PlantParams:
        """The paper's linear model: no friction, no backlash, a stiff 7.5 V battery."""
        return cls(k_deg_s, wn_rad_s, 0.0, FrictionParams.off(), BatteryParams(internal_ohm=0.0))


PAPER_K_DEG_S = 8.34
"""The paper's identified gain [°/(s·power unit)], which the nominal plant reproduces."""


def params_for_model(
    k_deg_s: float, wn_rad_s: float, base: PlantParams | None = None
) -> PlantParams:
    """The faithful plant whose *identified* gain is ``k_deg_s`` (the k a student's fit gives)
    and whose ωn is ``wn_rad_s``: the core gain of ``base`` (default: nominal) scaled by
    ``k_deg_s / 8.34``, friction and battery kept. The paper's model gives ``base`` itself."""
    base = base or PlantParams()
    return replace(base, k_deg_s=base.k_deg_s * (k_deg_s / PAPER_K_DEG_S), wn_rad_s=wn_rad_s)


def spread_params(seed: int, base: PlantParams | None = None) -> PlantParams:
    """Per-station parameters from ``seed``: k ±10 %, ωn ±15 %, friction levels ±20 % and a
    random ripple phase around ``base`` (the nominal plant by default)."""
    base = base or PlantParams()
    rng = random.Random(seed)  # noqa: S311 (a simulation, not cryptography)
    k = base.k_deg_s * rng.uniform(0.9, 1.1)
    wn = base.wn_rad_s * rng.uniform(0.85, 1.15)
    scale = rng.uniform(0.8, 1.2)
    fr = base.friction
    friction = replace(
        fr,
        breakaway=fr.breakaway * scale,
        coulomb=fr.coulomb * scale,
        phase_rad=rng.uniform(0.0, 2.0 * math.pi),
    )
    return replace(base, k_deg_s=k, wn_rad_s=wn, friction=friction)


def _sign(x: float) -> int:
    return (x > 0.0) - (x < 0.0)


class NxtPlant:
    """The simulated motor, advanced by :meth:`step_ms` (1 ms) or :meth:`advance` (n ms)."""

    def __init__(self, params: PlantParams | None = None) -> None:
        """The plant with ``params`` (default: nominal station) at rest; ValueError if invalid."""
        self.params = params or PlantParams()
        self._p, self._k = self.params.wn_rad_s, self.params.k_deg_s
        self._fr = FrictionMap(self.params.friction, self.params.load)
        self._events = self._fr.enabled or self.params.backlash_deg > 0.0
        self._battery = self.params.battery
        self._fault = Fault.NONE
        self.reset()

    @classmethod
    def from_seed(cls, seed: int, base: PlantParams | None = None) -> NxtPlant:
        """A station's plant with the parameter spread drawn from ``seed``."""
        return cls(spread_params(seed, base))

    def reset(self) -> None:
        """Rest at 0°, power 0, count 0 (as starting a program does); keeps fault and battery."""
        self._th = self._w = self._a = self._out = 0.0
        self._dir = self._sector = self._power = self._t_ms = self._enc_offset = 0
        self._frozen: int | None = 0 if self._fault is Fault.UNPLUGGED else None
        self._set_terminal_v(self._battery.open_circuit_v)

    def stop(self) -> None:
        """Set the applied power to 0 without advancing time."""
        self._power = 0

    @property
    def power(self) -> int:
        """The power [−100..100] applied during the last tick (0 after ``reset``/``stop``)."""
        return self._power

    @property
    def true_angle_deg(self) -> float:
        """The motor-side angle [output deg] the encoder measures, before quantization."""
        return self._th

    @property
    def output_angle_deg(self) -> float:
        """The output shaft angle [deg]: the motor-side angle through the backlash."""
        return self._out

    @property
    def speed_deg_s(self) -> float:
        """The shaft speed [°/s] (exactly 0 while stuck)."""
        return self._w

    @property
    def stuck(self) -> bool:
        """True while static friction (or a stall) holds the shaft."""
        return self._w == 0.0 and self._dir == 0

    @property
    def angle_deg(self) -> int:
        """The encoder reading [deg]: whole degrees, floor of the motor-side angle."""
        if self._frozen is not None:
            return self._frozen
        return math.floor(self._th) + self._enc_offset

    @property
    def battery_v(self) -> float:
        """The battery terminal voltage [V] as last evaluated."""
        return self._vb

    @property
    def fault(self) -> Fault:
        """The injected fault (``Fault.NONE`` when healthy)."""
        return self._fault

    def set_fault(self, fault: Fault) -> None:
        """Inject or clear a fault; the encoder resumes from its frozen count when re-plugged."""
        if fault is Fault.UNPLUGGED and self._frozen is None:
            self._frozen = self.angle_deg
        elif fault is not Fault.UNPLUGGED and self._frozen is not None:
            self._enc_offset = self._frozen - math.floor(self._th)
            self._frozen = None
        if fault is Fault.STALL:
            self._w, self._dir = 0.0, 0
        self._fault = fault

    def set_battery(self, open_circuit_v: float) -> None:
        """Swap in a battery of ``open_circuit_v`` [V] (e.g. 6.2 for a low one)."""
        self._battery = replace(self._battery, open_circuit_v=open_circuit_v)
        self._set_terminal_v(self._battery.open_circuit_v)

    def step_ms(self, u_power: int) -> None:
        """Advance 1 ms with the integer power ``u_power`` held (saturated to −100..100)."""
        self.advance(u_power, 1)

    def advance(self, u_power: int, n_ms: int) -> None:
        """Advance ``n_ms`` ms [≥ 0] with ``u_power`` held; identical to ``n_ms`` × step_ms.

        Raises ``ValueError`` for a negative ``n_ms``.
        """
        if n_ms < 0:
            raise ValueError("n_ms must be >= 0")
        u = int(u_power)
        u = POWER_MAX if u > POWER_MAX else -POWER_MAX if u < -POWER_MAX else u
        self._power = u
        if self._battery.internal_ohm > 0.0:
            self._advance_sagging(u, n_ms)
        elif n_ms:
            self._integrate(self._drive_for(u), n_ms * TICK_S)
            self._t_ms += n_ms

    def _advance_sagging(self, u: int, n_ms: int) -> None:
        """Integrate in chunks ending on the 10 ms grid, where the terminal voltage is updated."""
        while n_ms > 0:
            phase = self._t_ms % SAG_PERIOD_MS
            if phase == 0:
                current = motor_current_a(u, self._a, self._w, self._k)
                self._set_terminal_v(self._battery.terminal_v(current))
            chunk = min(n_ms, SAG_PERIOD_MS - phase)
            self._integrate(self._drive_for(u), chunk * TICK_S)
            self._t_ms += chunk
            n_ms -= chunk

    def _drive_for(self, u: int) -> float:  # target drive [nominal power units] at this Vb
        return 0.0 if self._fault is Fault.UNPLUGGED else u * self._gain

    def _set_terminal_v(self, volts: float) -> None:
        self._vb, self._gain = volts, gain_factor(volts)

    def _evolve(self, v: float, f: float, t: float) -> tuple[float, float, float]:
        """Closed-form (θ, ω, a) after ``t`` [s] at constant drive ``v`` and friction ``f``."""
        p, k = self._p, self._k
        decay = math.exp(-p * t)
        rise = -math.expm1(-p * t)
        e0 = self._a - v
        w_ss = k * (v - f)
        w0 = self._w - w_ss
        th = self._th + w_ss * t + w0 * rise / p + k * e0 * (rise - p * t * decay) / p
        return th, w_ss + (w0 + p * k * e0 * t) * decay, v + e0 * decay

    def _integrate(self, v: float, duration_s: float) -> None:
        if not self._events and self._fault is not Fault.STALL:
            self._th, self._w, self._a = self._evolve(v, 0.0, duration_s)
            return
        t = 0.0
        while duration_s - t > TIME_TOL_S:
            t += self._segment(v, duration_s - t)

    def _segment(self, v: float, dt: float) -> float:
        """Advance to the next event or by ``dt`` [s]; returns the time advanced [s]."""
        if self._fault is Fault.STALL:
            self._a = v + (self._a - v) * math.exp(-self._p * dt)
            return dt
        if self._dir == 0:
            if self._fr.enabled:  # stuck: only the drive evolves, until it breaks away
                t = min(dt, self._fr.breakaway_time(self._th, self._a, v, self._p))
                self._a = v + (self._a - v) * math.exp(-self._p * t)
                if t < dt:
                    self._start(self._fr.release(self._th, self._a) or _sign(self._a))
                return t
            self._start(_sign(self._w) or _sign(self._a) or _sign(v))
            if self._dir == 0:
                return dt  # at rest, no drive: nothing moves
        return self._moving(v, dt)

    def _start(self, direction: int) -> None:
        self._dir = direction
        self._sector = self._fr.sector(self._th, direction)

    def _moving(self, v: float, dt: float) -> float:
        """Moving in ``_dir``: integrate to a speed zero, a sector boundary, or ``dt``."""
        s, fr = self._dir, self._fr
        f = s * fr.coulomb(self._sector) if fr.enabled else 0.0
        end = self._evolve(v, f, dt)
        p, k, w_ss = self._p, self._k, self._k * (v - f)
        w0, ke = self._w - w_ss, k * (self._a - v)
        t_rev = speed_zero_time(p, s, w_ss, w0, ke, dt, end[1])
        t_end = dt if t_rev is None else t_rev
        if t_rev is not None:
            end = self._evolve(v, f, t_end)
        if fr.rippled:
            b = fr.boundary(self._sector, s)
            if s * (end[0] - b) >= 0.0:
                t_b = crossing_time(p, s, self._th, w_ss, w0, ke, b, t_end, end[0])
                self._th, self._w, self._a = self._evolve(v, f, t_b)
                self._th, self._sector = b, self._sector + s
                self._update_output()
                return t_b
        self._th, self._w, self._a = end
        self._update_output()
        if t_rev is not None:  # stopped exactly: stick, or move off in the drive's direction
            self._w = 0.0
            fr_dir = self._fr.release(self._th, self._a) if fr.enabled else _sign(self._a)
            self._start(fr_dir)
        return t_end

    def _update_output(self) -> None:
        b, th, out = self.params.backlash_deg, self._th, self._out
        self._out = th - b if out < th - b else th + b if out > th + b else out
