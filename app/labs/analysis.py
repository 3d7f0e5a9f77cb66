"""Loop analysis shared by Labs 2 and 3: stability, margins, root locus and Bode data.

Margins are those of a loop transfer function L with negative unity feedback. For discrete
loops ``stability_margins`` is called with ``method='poly'``: the default silently falls back
to a frequency grid and reports a phase margin of inf. Crossings at ω ≈ 0 where |L| is infinite
(the integrator of the motor) are not margins and are dropped (``epsw``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from app.labs.validate import ComplexArray, FloatArray

STATIC_OMEGA = 1e-6  # rad/s; crossings below are the integrator's, not margins
BODE_POINTS = 400
MARGINAL = 1e-9


@dataclass(frozen=True)
class Margins:
    """Gain margin (a ratio; inf if the phase never crosses −180°) at ``gm_omega_rad_s``, phase
    margin [deg] at ``pm_omega_rad_s`` (inf if |L| never crosses 1); NaN frequencies if none."""

    gain_margin: float
    gm_omega_rad_s: float
    phase_margin_deg: float
    pm_omega_rad_s: float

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


def margins(loop: control.LTI) -> Margins:
    """Gain and phase margins of the SISO loop ``loop`` (continuous or discrete)."""
    method = "poly" if is_discrete(loop) else "best"
    gm, pm, _sm, wg, wp, _ws = control.stability_margins(loop, method=method, epsw=STATIC_OMEGA)
    return Margins(float(gm), float(wg), float(pm), float(wp))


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
