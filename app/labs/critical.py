"""Lab 2 stability: closed-loop poles, verdicts and critical gains of the PID loop.

The characteristic polynomial of unity feedback is den_C·den_G + num_C·num_G, affine in each
gain: P(g) = P0 + g·P1 with the controller's structure held fixed. A root crosses the stability
boundary only where P0 + g·P1 has a root on the imaginary axis (s = jω) or the unit circle
(z = e^(jθ)), i.e. where P0/P1 is real there. Those gains are found exactly as roots of one
polynomial; the status between consecutive candidates is checked at their midpoints, and the
first stable → unstable boundary above 0 is refined by bisection on the pole measure.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace

import numpy as np

from app.labs.analysis import is_stable, stability_measure
from app.labs.errors import LabWarning
from app.labs.pid import Gain, PidGains, PlantMethod, controller_polys, plant_polys
from app.labs.plant import PlantModel
from app.labs.validate import ComplexArray, FloatArray, polyadd, polymul

UNIT_CIRCLE_TOL = 1e-4
IMAG_TOL = 1e-6
BISECTION_STEPS = 200
ROUNDING = 1e-12


@dataclass(frozen=True)
class Stability:
    """Closed-loop poles (s or z), the verdict, the pole measure of ``stability_measure`` and the
    slowest pole as an s-plane value [rad/s] (log(z)/Ts when discrete)."""

    poles: ComplexArray
    stable: bool
    measure: float
    slowest_s: complex


@dataclass(frozen=True)
class CriticalGain:
    """The gain at which the loop first becomes unstable as ``vary`` grows from 0, the
    oscillation frequency there [rad/s], or None with ``reason`` ("stable for every gain",
    "unstable for every gain"). When the loop is unstable for small gains and stable in an
    interval (kp of a PI loop), ``lower`` is that interval's start and ``value`` its end."""

    vary: Gain
    value: float | None
    omega_rad_s: float | None
    reason: str
    warnings: tuple[LabWarning, ...] = ()
    lower: float | None = None


@dataclass(frozen=True)
class _Pencil:
    p0: FloatArray
    p1: FloatArray
    discrete: bool
    ts_s: float

    def poles(self, g: float) -> ComplexArray:
        return np.asarray(np.roots(polyadd(self.p0, g * self.p1)), dtype=np.complex128)

    def measure(self, g: float) -> float:
        return stability_measure(self.poles(g), self.discrete)


def _pencil(
    model: PlantModel, gains: PidGains, vary: Gain, ts_ms: int | None, method: PlantMethod
) -> _Pencil:
    num_g, den_g = plant_polys(model, ts_ms, method)
    base = replace(gains, **{vary: 0.0})
    polys = controller_polys(base, ts_ms, structure=(vary,))
    p0 = polyadd(polymul(polys.den, den_g), polymul(polys.numerator(base), num_g))
    p1 = polymul(polys.parts[vary], num_g)
    return _Pencil(p0, p1, ts_ms is not None, 0.0 if ts_ms is None else ts_ms / 1000.0)


def closed_loop_poles(
    model: PlantModel, gains: PidGains, ts_ms: int | None = None, plant_method: PlantMethod = "zoh"
) -> ComplexArray:
    """Poles of the unity-feedback loop (s-plane, or z-plane when ``ts_ms`` is given)."""
    return _pencil(model, gains, "kp", ts_ms, plant_method).poles(gains.kp)


def stability(
    model: PlantModel, gains: PidGains, ts_ms: int | None = None, plant_method: PlantMethod = "zoh"
) -> Stability:
    """Poles and verdict of the loop; marginal (a pole on the boundary) counts as unstable."""
    poles = closed_loop_poles(model, gains, ts_ms, plant_method)
    discrete = ts_ms is not None
    with np.errstate(divide="ignore"):  # a deadbeat pole z = 0 is s = −inf
        s_poles = np.log(poles) / (ts_ms / 1000.0) if ts_ms is not None else poles
    measure = stability_measure(poles, discrete)
    slowest = complex(s_poles[np.argmax(s_poles.real)])
    return Stability(poles, is_stable(poles, discrete), measure, slowest)


def _boundary_gains(pencil: _Pencil) -> list[float]:
    """Every real g > 0 at which P0 + g·P1 has a root on the stability boundary."""
    p0, p1 = pencil.p0, pencil.p1
    m = max(len(p0), len(p1))
    p0, p1 = np.pad(p0, (m - len(p0), 0)), np.pad(p1, (m - len(p1), 0))
    if pencil.discrete:
        # On |z| = 1, P(1/z)·z^(m−1) is conj(P(z)): Im(P0·conj P1) = 0 ⇔ Q(z) = 0.
        q = np.polysub(polymul(p0, p1[::-1]), polymul(p1, p0[::-1]))
        roots = np.roots(np.trim_zeros(q, "f")) if np.any(q) else np.array([1.0 + 0j])
        points = roots[np.abs(np.abs(roots) - 1.0) < UNIT_CIRCLE_TOL]
        points = np.concatenate([points / np.abs(points), [1.0, -1.0]])
    else:
        powers = (1j) ** np.arange(m - 1, -1, -1)
        q = np.imag(np.polymul(p0 * powers, np.conj(p1 * powers)))
        roots = np.roots(np.trim_zeros(q, "f")) if np.any(q) else np.array([0.0 + 0j])
        omegas = np.abs(roots[np.abs(roots.imag) <= IMAG_TOL * np.maximum(1.0, np.abs(roots))])
        points = np.concatenate([1j * omegas.real, [0.0]])
    gains = []
    scale0, scale1 = float(np.sum(np.abs(p0))), float(np.sum(np.abs(p1)))
    for point in points:
        at0, at1 = np.polyval(p0, point), np.polyval(p1, point)
        # A zero of P1 (no finite gain) or a root of P0 (on the boundary at g = 0, like the
        # motor's integrator) gives rounding-level or huge spurious candidates.
        if abs(at1) <= ROUNDING * scale1 or abs(at0) <= ROUNDING * scale0:
            continue
        g = -at0 / at1
        if g.real > 0.0 and abs(g.imag) <= 1e-6 * abs(g):
            gains.append(float(g.real))
    return sorted(set(gains))


def critical_gain(
    model: PlantModel,
    *,
    vary: Gain = "kp",
    gains: PidGains | None = None,
    ts_ms: int | None = None,
    plant_method: PlantMethod = "zoh",
) -> CriticalGain:
    """The smallest ``vary`` > 0 at which the loop (other gains from ``gains``) turns unstable.

    Continuous kp_crit of the paper's motor: 9.5923 at 40 rad/s; zoh at 10 ms: 6.9640. At
    kp = 0.5 the critical ki is 9.4788 (continuous) and 8.5265 (zoh plant, Tustin PI, 10 ms).
    """
    pencil = _pencil(model, gains or PidGains(0.0), vary, ts_ms, plant_method)
    warnings = _method_advice(plant_method, ts_ms)
    edges = _boundary_gains(pencil)
    bounds = [0.0, *edges, 2.0 * edges[-1] if edges else 1.0]
    stable_g: float | None = None
    lower: float | None = None
    unstable_g: float | None = None
    for lo, hi in itertools.pairwise(bounds):
        probe = (lo + hi) / 2
        if pencil.measure(probe) >= 0.0:
            if stable_g is None:
                unstable_g = probe
                continue
            value = _bisect(pencil, stable_g, probe)
            reason = (
                "" if lower is None else f"stable only for {vary} in ({lower:.5g}, {value:.5g})"
            )
            return CriticalGain(vary, value, _omega(pencil, value), reason, warnings, lower)
        if stable_g is None and unstable_g is not None:
            lower = _bisect(pencil, probe, unstable_g)
        stable_g = probe
    if stable_g is None:
        return CriticalGain(vary, None, None, "unstable for every gain", warnings)
    if lower is not None:
        reason = f"stable for every {vary} above {lower:.5g}"
        return CriticalGain(vary, None, None, reason, warnings, lower)
    return CriticalGain(vary, None, None, "stable for every gain", warnings)


def _bisect(pencil: _Pencil, stable_g: float, unstable_g: float) -> float:
    """The boundary between a stable and an unstable gain, to the last bit."""
    lo, hi = stable_g, unstable_g
    for _ in range(BISECTION_STEPS):
        mid = (lo + hi) / 2
        if mid in (lo, hi):
            break
        if pencil.measure(mid) < 0.0:
            lo = mid
        else:
            hi = mid
    return (lo + hi) / 2


def _omega(pencil: _Pencil, g: float) -> float:
    poles = pencil.poles(g)
    if pencil.discrete:
        critical = poles[np.argmax(np.abs(poles))]
        return abs(math.atan2(critical.imag, critical.real)) / pencil.ts_s
    return float(abs(poles[np.argmax(poles.real)].imag))


def _method_advice(plant_method: PlantMethod, ts_ms: int | None) -> tuple[LabWarning, ...]:
    if ts_ms is None or plant_method == "zoh":
        return ()
    return (
        LabWarning(
            "tustin_plant",
            "A Tustin plant keeps the continuous critical gain at every Ts and hides the effect "
            "of sampling; discretize the plant with the zero-order hold.",
        ),
    )
