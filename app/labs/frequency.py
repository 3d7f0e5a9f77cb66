"""Frequency response of a SISO loop from its state space, and the loop's crossings.

L(jω) (continuous) or L(e^(jωTs)) (discrete) is evaluated as C·(zI − A)⁻¹·B + D by solving
one small linear system per frequency on the balanced realization, never from polynomial
coefficients or roots: a discrete loop at Ts = 1 ms has its poles crowded near z = 1, where the
roots of the crossing polynomials lose most of their digits (a phase margin of 1.25° for a
loop whose margin is 37°) while a linear solve keeps them.

Crossings are bracketed on a dense log grid (``POINTS_PER_DECADE``, denser around lightly
damped poles) from ``LOW_FACTOR`` below the slowest pole to ``HIGH_FACTOR`` above the fastest
(continuous) or to Nyquist (discrete), then refined with ``brentq``: the gain crossover on
log|L|, the phase crossover (L real and negative) on Im L/|L|. Nyquist itself, where L is
real, and ω = 0 when L(0) is finite are phase crossovers when L is negative there.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg
from scipy.optimize import brentq

from app.labs import validate
from app.labs.validate import ComplexArray, FloatArray

POINTS_PER_DECADE = 200
LOW_FACTOR = 1e-3
HIGH_FACTOR = 1e3
STATIC_OMEGA = 1e-6  # rad/s; a loop with no pole away from the origin still gets a grid
LIGHT_DAMPING = 0.3  # poles this lightly damped get extra points around their frequency
LOCAL_POINTS = 101
SINGULAR_RCOND = 1e-13
RESOLUTION = 1e-5  # |z − 1| (or |s| per fastest pole) below which a pole is an integrator
MIN_FACTOR = 1e-6  # a phase crossover where |L| > 1e6 is rounding next to an integrator
ROOT_TOL = 1e-6  # |Im L|/|L| at a true phase crossover (not a pole passed by)


@dataclass(frozen=True)
class LoopSystem:
    """A SISO loop L as (A, B, C, D) with ``dt`` [s] (0: continuous), balanced."""

    a: FloatArray
    b: FloatArray
    c: FloatArray
    d: float
    dt: float

    @classmethod
    def of(cls, loop: control.LTI) -> LoopSystem:
        """The balanced state space of ``loop`` (a transfer function or a state space)."""
        sys = loop if isinstance(loop, control.StateSpace) else control.ss(loop)
        if sys.ninputs != 1 or sys.noutputs != 1:
            raise ValueError("the loop must have one input and one output")
        a, b, c = (np.asarray(m, dtype=np.float64) for m in (sys.A, sys.B, sys.C))
        if a.shape[0]:
            _, (scale, perm) = scipy.linalg.matrix_balance(a, permute=True, separate=True)
            t = np.eye(a.shape[0])[:, perm] * scale
            a, b, c = np.linalg.solve(t, a @ t), np.linalg.solve(t, b), c @ t
        dt = float(sys.dt) if sys.isdtime(strict=True) else 0.0
        return cls(a, b, c, float(np.asarray(sys.D).ravel()[0]), dt)

    @property
    def nyquist_rad_s(self) -> float:
        """π/Ts for a discrete loop, inf for a continuous one."""
        return math.pi / self.dt if self.dt else math.inf

    def point(self, omega_rad_s: FloatArray) -> ComplexArray:
        """The complex frequency of each ω: e^(jωTs) or jω."""
        w = np.asarray(omega_rad_s, dtype=np.float64)
        return np.asarray(np.exp(1j * w * self.dt) if self.dt else 1j * w, dtype=np.complex128)

    def response(self, omega_rad_s: FloatArray) -> ComplexArray:
        """L at every ω [rad/s] (one linear solve each; infinite on a pole)."""
        z = self.point(omega_rad_s)
        n = self.a.shape[0]
        if n == 0:
            return np.full(z.shape, self.d, dtype=np.complex128)
        systems = z[:, None, None] * np.eye(n) - self.a[None, :, :]
        try:
            x = np.linalg.solve(systems, np.broadcast_to(self.b, (z.size, n, 1)))
        except np.linalg.LinAlgError:  # a point on a pole: evaluate one by one
            return np.array([self.at(float(w)) for w in omega_rad_s], dtype=np.complex128)
        return np.asarray((self.c @ x)[:, 0, 0] + self.d, dtype=np.complex128)

    def at(self, omega_rad_s: float) -> complex:
        """L at one ω [rad/s] (infinite on a pole)."""
        n = self.a.shape[0]
        if n == 0:
            return complex(self.d)
        z = complex(self.point(np.array([omega_rad_s]))[0])
        try:
            x = np.linalg.solve(z * np.eye(n) - self.a, self.b)
        except np.linalg.LinAlgError:
            return complex(math.inf, 0.0)
        return complex((self.c @ x)[0, 0] + self.d)

    def static_gain(self) -> float | None:
        """L at ω = 0 when it is finite (no pole at s = 0 or z = 1), else None."""
        n = self.a.shape[0]
        if n == 0:
            return self.d
        m = (np.eye(n) if self.dt else np.zeros((n, n))) - self.a
        if np.linalg.cond(m) > 1.0 / SINGULAR_RCOND:
            return None
        return float((self.c @ np.linalg.solve(m, self.b))[0, 0] + self.d)

    def closed_loop_poles(self) -> ComplexArray:
        """Poles of L/(1 + L), negative unity feedback; ``ValueError`` if 1 + D = 0."""
        if abs(1.0 + self.d) < SINGULAR_RCOND:
            raise ValueError("1 + L(∞) = 0: the feedback loop is ill-posed")
        a_cl = self.a - self.b @ self.c / (1.0 + self.d)
        return np.asarray(np.linalg.eigvals(a_cl), dtype=np.complex128)

    def pole_frequencies(self) -> tuple[FloatArray, FloatArray]:
        """(natural frequency [rad/s], damping) of the open- and closed-loop poles, leaving out
        those that are an integrator split by rounding (within ``RESOLUTION`` of s = 0, z = 1)."""
        poles = np.concatenate([np.linalg.eigvals(self.a), self.closed_loop_poles()])
        s = np.log(poles[poles != 0] + 0j) / self.dt if self.dt else poles
        wn = np.abs(s)
        scale = 1.0 / self.dt if self.dt else float(np.max(wn, initial=0.0))
        keep = wn > max(STATIC_OMEGA, RESOLUTION * scale)
        damping = -s.real[keep] / wn[keep]
        return validate.floats(wn[keep]), validate.floats(damping)


def grid(loop: LoopSystem) -> FloatArray:
    """The search grid [rad/s]: log-spaced from ``LOW_FACTOR`` times the slowest pole, denser
    around lightly damped poles, ending at Nyquist (discrete) or ``HIGH_FACTOR`` times the
    fastest pole (continuous)."""
    wn, damping = loop.pole_frequencies()
    slow = float(np.min(wn)) if wn.size else 1.0
    fast = float(np.max(wn)) if wn.size else 1.0
    lo = max(slow * LOW_FACTOR, STATIC_OMEGA)
    hi = loop.nyquist_rad_s if loop.dt else fast * HIGH_FACTOR
    decades = max(math.log10(hi / lo), 1.0)
    parts = [np.logspace(math.log10(lo), math.log10(hi), int(decades * POINTS_PER_DECADE) + 1)]
    for w, z in zip(wn, damping, strict=True):
        if abs(z) < LIGHT_DAMPING:
            width = 4.0 * abs(z) * w + 1e-3 * w
            parts.append(np.linspace(w - width, w + width, LOCAL_POINTS))
    omega = np.unique(np.concatenate(parts))
    return omega[(omega >= lo) & (omega <= hi)]


def gain_crossovers(loop: LoopSystem, omega: FloatArray, values: ComplexArray) -> list[float]:
    """Every ω [rad/s] where |L| crosses 1, refined."""
    log_mag = np.log(np.abs(values))
    return _refined(lambda w: math.log(abs(loop.at(w))), omega, log_mag)


def phase_crossovers(loop: LoopSystem, omega: FloatArray, values: ComplexArray) -> list[float]:
    """Every ω [rad/s] where L is real and negative (phase −180° mod 360°), refined; Nyquist
    when L(−1) < 0, and 0 when L(0) is finite and negative."""

    def normalized_imag(w: float) -> float:
        value = loop.at(w)
        return value.imag / abs(value) if math.isfinite(abs(value)) else 0.0

    inner = omega.size - 1 if loop.dt else omega.size  # L is real at Nyquist: handled below
    found = _refined(normalized_imag, omega[:inner], values.imag[:inner] / np.abs(values[:inner]))
    crossings = [w for w in found if _negative_real(loop.at(w))]
    if loop.dt and _negative_real(loop.at(loop.nyquist_rad_s)):
        crossings.append(loop.nyquist_rad_s)
    static = loop.static_gain()
    if static is not None and static < 0.0:
        crossings.insert(0, 0.0)
    return crossings


def _negative_real(value: complex) -> bool:
    """L is (to rounding) on the negative real axis, within the resolved range of |L|."""
    size = abs(value)
    return value.real < 0.0 and abs(value.imag) < ROOT_TOL * size and size < 1.0 / MIN_FACTOR


def _refined(f: Callable[[float], float], omega: FloatArray, values: FloatArray) -> list[float]:
    """Roots of ``f`` bracketed by the sign changes of ``values`` (f on ``omega``)."""
    finite = np.isfinite(values)
    signs = np.sign(values)
    roots = [float(w) for w in omega[signs == 0.0]]
    change = np.flatnonzero((signs[:-1] * signs[1:] < 0) & finite[:-1] & finite[1:])
    for i in change:
        roots.append(float(brentq(f, omega[i], omega[i + 1], xtol=1e-12, rtol=1e-13)))
    return sorted(roots)
