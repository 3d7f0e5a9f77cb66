"""Loop analysis shared by Labs 2 and 3: stability, margins, root locus and Bode data.

Margins are those of a loop L with negative unity feedback, read off its frequency response
(:mod:`app.labs.frequency`: a state-space evaluation on a dense grid, each crossing refined),
never from polynomial roots, which fail when discrete poles crowd near z = 1 (Ts = 1 ms). They
describe a stable closed loop only: for an unstable one every margin is NaN and
``Margins.stable`` is False. The gain margin is the factor by which the gain may *grow* before
the loop goes unstable; a loop that also goes unstable when its gain shrinks (a PI loop with a
small kp) has that factor in ``lower_gain_margin``. The phase margin is the one of the gain
crossover nearest to instability (the smallest |PM|).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from app.labs.frequency import LoopSystem, gain_crossovers, grid, phase_crossovers
from app.labs.validate import ComplexArray, FloatArray

BODE_POINTS = 400
MARGINAL = 1e-9


@dataclass(frozen=True)
class Margins:
    """Gain margin (a ratio > 1; inf if no phase crossover limits it) at ``gm_omega_rad_s``,
    phase margin [deg] at ``pm_omega_rad_s`` (inf if |L| never crosses 1); NaN frequencies if
    none. ``lower_gain_margin`` (< 1, NaN if none): the loop is also unstable below that factor.
    An unstable closed loop (``stable`` False) has no margins: everything NaN."""

    gain_margin: float
    gm_omega_rad_s: float
    phase_margin_deg: float
    pm_omega_rad_s: float
    stable: bool = True
    lower_gain_margin: float = math.nan
    lower_gm_omega_rad_s: float = math.nan

    @property
    def gain_margin_db(self) -> float:
        """The gain margin in dB."""
        return 20.0 * math.log10(self.gain_margin) if self.gain_margin > 0 else -math.inf


@dataclass(frozen=True)
class RootLocus:
    """Closed-loop poles ``loci[i, j]`` of 1 + g·L for ``gains[i]``; open-loop poles, zeros."""

    gains: FloatArray
    loci: ComplexArray
    poles: ComplexArray
    zeros: ComplexArray


@dataclass(frozen=True)
class Bode:
    """|L| [-] and unwrapped phase [deg] at ``omega_rad_s`` (up to π/Ts for a discrete L)."""

    omega_rad_s: FloatArray
    magnitude: FloatArray
    phase_deg: FloatArray


def is_discrete(system: control.LTI) -> bool:
    """True for a sampled-data system (``dt`` set and not 0)."""
    return bool(system.isdtime(strict=True))


def stability_measure(poles: ComplexArray, discrete: bool) -> float:
    """max Re(s) [rad/s] for continuous poles, max |z| − 1 for discrete ones: < 0 is stable."""
    if poles.size == 0:
        return -math.inf
    return float(np.max(np.abs(poles)) - 1.0) if discrete else float(np.max(poles.real))


def is_stable(poles: ComplexArray, discrete: bool) -> bool:
    """Strictly stable, counting poles within rounding of the boundary (``MARGINAL``, relative
    to the poles' size in the s-plane) as marginal, hence not stable."""
    scale = 1.0 if discrete or poles.size == 0 else max(1.0, float(np.max(np.abs(poles))))
    return stability_measure(poles, discrete) < -MARGINAL * scale


UNSTABLE = Margins(math.nan, math.nan, math.nan, math.nan, stable=False)


def margins(loop: control.LTI, *, stable: bool | None = None) -> Margins:
    """Gain and phase margins of the SISO ``loop`` (continuous or discrete), or
    :data:`UNSTABLE` when its closed loop is not stable (``stable``: the caller's verdict, else
    the closed-loop poles of the loop's own realization decide). Raises ``ValueError`` for an
    ill-posed loop (1 + L(∞) = 0)."""
    system = LoopSystem.of(loop)
    if stable is None:
        stable = is_stable(system.closed_loop_poles(), bool(system.dt))
    if not stable:
        return UNSTABLE
    omega = grid(system)
    values = system.response(omega)
    upper, lower = _gain_margins(system, phase_crossovers(system, omega, values))
    pm, pm_omega = _phase_margin(system, gain_crossovers(system, omega, values))
    return Margins(*upper, pm, pm_omega, True, *lower)


def _gain_margins(
    system: LoopSystem, crossings: list[float]
) -> tuple[tuple[float, float], tuple[float, float]]:
    """((GM, ω) above 1, (GM, ω) below 1) nearest to 1 among the phase crossovers."""
    factors = [(1.0 / abs(system.at(w)), w) for w in crossings]
    above = [f for f in factors if f[0] > 1.0]
    below = [f for f in factors if 0.0 < f[0] < 1.0]
    upper = min(above) if above else (math.inf, math.nan)
    lower = max(below) if below else (math.nan, math.nan)
    return upper, lower


def _phase_margin(system: LoopSystem, crossings: list[float]) -> tuple[float, float]:
    """(PM [deg], ω) of the gain crossover with the smallest |PM|; (inf, NaN) if none."""
    found = []
    for w in crossings:
        pm = 180.0 + math.degrees(np.angle(system.at(w)))
        found.append(((pm + 180.0) % 360.0 - 180.0, w))
    if not found:
        return math.inf, math.nan
    return min(found, key=lambda f: abs(f[0]))


def root_locus(loop: control.LTI, gains: FloatArray | None = None) -> RootLocus:
    """Root-locus data of 1 + g·L(s or z) = 0, gains chosen by python-control if not given."""
    data = control.root_locus_map(loop, gains)
    return RootLocus(
        np.asarray(data.gains, dtype=np.float64),
        np.asarray(data.loci, dtype=np.complex128),
        np.asarray(data.poles, dtype=np.complex128),
        np.asarray(data.zeros, dtype=np.complex128),
    )


def bode(loop: control.LTI, omega_rad_s: FloatArray | None = None) -> Bode:
    """Frequency response of ``loop`` on ``omega_rad_s`` or a log grid from python-control's
    default range (kept below Nyquist for a discrete loop)."""
    if omega_rad_s is None:
        response = control.frequency_response(loop)
        lo, hi = float(response.omega[0]), float(response.omega[-1])
        omega_rad_s = np.logspace(math.log10(lo), math.log10(hi), BODE_POINTS)
    response = control.frequency_response(loop, omega_rad_s)
    phase = np.unwrap(np.asarray(response.phase, dtype=np.float64))
    return Bode(
        np.asarray(response.omega, dtype=np.float64),
        np.asarray(response.magnitude, dtype=np.float64),
        np.degrees(phase),
    )
