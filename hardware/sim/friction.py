"""Stick-slip friction of the NXT gear train, as power-unit equivalents of torque.

Friction is expressed in NXT power units at the nominal battery: a Coulomb level ``c`` lowers
the steady speed from ``k·v`` to ``k·(v − c)``, and a stuck motor breaks away once its drive
exceeds the static level ``s``. Both levels are piecewise constant in the motor angle, which is
what lets the plant integrate the linear core exactly between friction transitions.

Why the levels depend on the angle: with the paper's critically damped core (ζ = 1) and constant
levels, a motor that has broken away under a non-decreasing drive never stops again (the speed
response to the drop from ``s`` to ``c`` has no overshoot to take it back through zero), so
static > Coulomb alone gives one lurch, not the low-power shudder the paper reports. Real gear
trains add a position-dependent resistance (gear eccentricity, tooth mesh) that scales both
levels. It is one sinusoidal ripple over ``period_deg`` (default 48°, one turn of an
intermediate gear), constant over sectors of ``sector_deg`` (3°):
``c(θ) = coulomb·(1 + ripple·sin(2πθ/period + phase))``, ``s(θ) = c(θ)·breakaway/coulomb``.
With the defaults the Coulomb level spans 1.5–3.5 units around a mean of 2.5 and the breakaway
level 4.2–9.8 units (nxt-hardware.md §7: breakaway 5–12). The doc's "about 5 units" of Coulomb
friction is halved on purpose: with 5 units no core gain reproduces both the paper's Lab 1
measurement (417° per 20-unit pulse) and a motor whose gain holds at higher powers, which the
paper's linear designs rely on (see PlantParams in plant.py). At low power the speed then
ripples with the angle, and a slow position loop, whose power creeps up while the shaft is
stuck, sticks and slips.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

TIME_TOL_S = 1e-13


@dataclass(frozen=True)
class FrictionParams:
    """Friction levels [power units], ripple [-] and its geometry [deg, rad].

    ``breakaway``/``coulomb``: mean static and Coulomb levels; ``ripple``: relative amplitude of
    the angle-dependent part (0 = uniform, must be < 1); ``period_deg``: ripple period in output
    degrees; ``sector_deg``: width of the constant-level sectors; ``phase_rad``: ripple phase.
    """

    breakaway: float = 7.0
    coulomb: float = 2.5
    ripple: float = 0.4
    period_deg: float = 48.0
    sector_deg: float = 3.0
    phase_rad: float = 0.0

    @classmethod
    def off(cls) -> FrictionParams:
        """No friction at all: the plant is the paper's linear model."""
        return cls(breakaway=0.0, coulomb=0.0, ripple=0.0)

    @property
    def enabled(self) -> bool:
        """True when any friction level is non-zero."""
        return self.breakaway > 0.0 or self.coulomb > 0.0


class FrictionMap:
    """Friction levels [power units] per sector of the motor angle, plus a constant load."""

    def __init__(self, params: FrictionParams, load: float = 0.0) -> None:
        """Tabulate one ripple period of ``params``; ``load`` [power units] adds to both levels.

        Raises ``ValueError`` for negative levels, ``breakaway < coulomb`` or ``ripple ≥ 1``.
        """
        if min(params.coulomb, params.breakaway, load) < 0.0 or params.ripple < 0.0:
            raise ValueError("friction levels, ripple and load must be non-negative")
        if params.breakaway < params.coulomb or params.ripple >= 1.0:
            raise ValueError("need breakaway >= coulomb and ripple < 1")
        self.enabled = params.enabled or load > 0.0
        self.sector_deg = params.sector_deg
        n = max(1, round(params.period_deg / params.sector_deg))
        ratio = params.breakaway / params.coulomb if params.coulomb > 0.0 else 1.0
        self._coulomb: list[float] = []
        self._static: list[float] = []
        for j in range(n):
            angle = 2.0 * math.pi * (j + 0.5) / n + params.phase_rad
            level = params.coulomb * (1.0 + params.ripple * math.sin(angle))
            self._coulomb.append(level + load)
            static = level * ratio if params.coulomb > 0.0 else params.breakaway
            self._static.append(static + load)
        self.rippled = n > 1 and params.ripple > 0.0 and params.coulomb > 0.0

    def sector(self, angle_deg: float, direction: int) -> int:
        """Index of the sector the motor is in (or, on a boundary, enters moving ``direction``)."""
        h = self.sector_deg
        if direction < 0:
            return math.ceil(angle_deg / h) - 1
        return math.floor(angle_deg / h)

    def coulomb(self, sector: int) -> float:
        """Coulomb level [power units] of ``sector``."""
        return self._coulomb[sector % len(self._coulomb)]

    def static(self, sector: int) -> float:
        """Breakaway level [power units] of ``sector``."""
        return self._static[sector % len(self._static)]

    def release(self, angle_deg: float, drive: float) -> int:
        """Direction (±1) in which a stopped motor at ``angle_deg`` moves off under ``drive``
        [power units], or 0 when static friction holds it."""
        if drive > self.static(self.sector(angle_deg, 1)):
            return 1
        if drive < -self.static(self.sector(angle_deg, -1)):
            return -1
        return 0

    def breakaway_time(self, angle_deg: float, a0: float, v: float, p: float) -> float:
        """Time [s] until the drive ``a(t) = v + (a0 − v)·e^(−p·t)`` of a motor stuck at
        ``angle_deg`` reaches the breakaway level (math.inf if never; ``p`` in 1/s)."""
        hi, lo = self.static(self.sector(angle_deg, 1)), -self.static(self.sector(angle_deg, -1))
        if a0 > hi or a0 < lo:
            return 0.0
        level = hi if v > hi else lo if v < lo else None
        if level is None:
            return math.inf
        return math.log((a0 - v) / (level - v)) / p

    def boundary(self, sector: int, direction: int) -> float:
        """The angle [deg] at which a motor moving ``direction`` (±1) leaves ``sector``."""
        return (sector + 1) * self.sector_deg if direction > 0 else sector * self.sector_deg


# Between transitions the plant follows (plant.py), with E = e^(−p·t), p = ωn [1/s]:
#   ω(t) = w_ss + (w0 + p·ke·t)·E,   θ(t) = θ0 + w_ss·t + (w0·(1 − E) + ke·(1 − E − p·t·E))/p
# where w_ss [°/s] is the steady speed, w0 = ω(0) − w_ss and ke = k·(a(0) − v) [°/s].


def speed_zero_time(
    p: float, s: int, w_ss: float, w0: float, ke: float, dt: float, w_end: float
) -> float | None:
    """First time [s] in (0, ``dt``] at which the speed, moving in direction ``s`` (±1), crosses
    zero; None if it does not. ``w_end`` [°/s] is the speed at ``dt``. Accurate to 1e−13 s."""
    c = p * ke
    if s * w_end < 0.0:
        hi = dt
    elif c == 0.0:
        return None
    else:
        hi = 1.0 / p - w0 / c  # the speed has at most this one extremum
        if not 0.0 < hi < dt or s * (w_ss + (w0 + c * hi) * math.exp(-p * hi)) >= 0.0:
            return None
    lo = 0.0
    while hi - lo > TIME_TOL_S:  # bisection: the bracket may hold an inflection
        mid = 0.5 * (lo + hi)
        if s * (w_ss + (w0 + c * mid) * math.exp(-p * mid)) < 0.0:
            hi = mid
        else:
            lo = mid
    return hi


def crossing_time(
    p: float,
    s: int,
    th0: float,
    w_ss: float,
    w0: float,
    ke: float,
    b: float,
    t_end: float,
    th_end: float,
) -> float:
    """Time [s] in [0, ``t_end``] at which θ, monotone in direction ``s`` there, reaches ``b``
    [deg]; ``th_end`` [deg] is θ at ``t_end``. Safeguarded Newton, accurate to 1e−13 s."""
    lo, hi = 0.0, t_end
    t = t_end * (b - th0) / (th_end - th0) if th_end != th0 else t_end
    for _ in range(50):
        decay, rise = math.exp(-p * t), -math.expm1(-p * t)
        h = s * (th0 + w_ss * t + (w0 * rise + ke * (rise - p * t * decay)) / p - b)
        w = s * (w_ss + (w0 + p * ke * t) * decay)
        lo, hi = (t, hi) if h < 0.0 else (lo, t)
        t_new = t - h / w if w > 0.0 else -1.0
        if not lo <= t_new <= hi:
            t_new = 0.5 * (lo + hi)
        if abs(t_new - t) < TIME_TOL_S or hi - lo < TIME_TOL_S:
            return t_new
        t = t_new
    return hi
